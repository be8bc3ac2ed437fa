<!-- Quadrotor visual model of panodp_mjx/sim/quadrotor.py (geom group 2, contype = conaffinity = 0,
     zero mass), on a mocap body with its collision-proxy sphere (group 1). Regenerate with
     `python -m panodp_mjx.sim.quadrotor --out assets/quadrotor.xml`. -->
<mujoco model="quadrotor_visual">
  <compiler angle="radian"/>

  <statistic extent="0.6" center="0 0 0.5"/>

  <worldbody>
    <geom name="floor" size="2 2 0.1" type="plane" rgba="0.85 0.85 0.82 1"/>
    <light name="sun" pos="0 0 3" diffuse="0.8 0.8 0.8"/>
    <body name="quadrotor" pos="0 0 0.5" mocap="true">
      <geom name="quadrotor_proxy" size="0.15" contype="0" conaffinity="0" group="1" rgba="0.2 0.45 0.9 0.15"/>
      <geom name="quadrotor_vis_hub" size="0.039 0.0255 0.0105" type="box" contype="0" conaffinity="0" group="2" rgba="0.2 0.45 0.9 1" density="0"/>
      <geom name="quadrotor_vis_canopy" size="0.03 0.018 0.0105" pos="-0.003 0 0.0105" type="ellipsoid" contype="0" conaffinity="0" group="2" rgba="0.15 0.15 0.17 1" density="0"/>
      <geom name="quadrotor_vis_arm0" size="0.093 0.00525 0.00375" quat="0.92388 0 0 0.382683" type="box" contype="0" conaffinity="0" group="2" rgba="0.2 0.45 0.9 1" density="0"/>
      <geom name="quadrotor_vis_arm1" size="0.093 0.00525 0.00375" quat="0.92388 0 0 -0.382683" type="box" contype="0" conaffinity="0" group="2" rgba="0.2 0.45 0.9 1" density="0"/>
      <geom name="quadrotor_vis_motor0" size="0.0105 0.0075" pos="0.0657609 0.0657609 0.0045" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.15 0.15 0.17 1" density="0"/>
      <geom name="quadrotor_vis_rotor0" size="0.045 0.0012" pos="0.0657609 0.0657609 0.01275" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.98 0.55 0.12 0.6" density="0"/>
      <geom name="quadrotor_vis_motor1" size="0.0105 0.0075" pos="0.0657609 -0.0657609 0.0045" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.15 0.15 0.17 1" density="0"/>
      <geom name="quadrotor_vis_rotor1" size="0.045 0.0012" pos="0.0657609 -0.0657609 0.01275" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.98 0.55 0.12 0.6" density="0"/>
      <geom name="quadrotor_vis_motor2" size="0.0105 0.0075" pos="-0.0657609 -0.0657609 0.0045" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.15 0.15 0.17 1" density="0"/>
      <geom name="quadrotor_vis_rotor2" size="0.045 0.0012" pos="-0.0657609 -0.0657609 0.01275" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.85 0.85 0.85 0.45" density="0"/>
      <geom name="quadrotor_vis_motor3" size="0.0105 0.0075" pos="-0.0657609 0.0657609 0.0045" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.15 0.15 0.17 1" density="0"/>
      <geom name="quadrotor_vis_rotor3" size="0.045 0.0012" pos="-0.0657609 0.0657609 0.01275" type="cylinder" contype="0" conaffinity="0" group="2" rgba="0.85 0.85 0.85 0.45" density="0"/>
      <geom name="quadrotor_vis_nose" size="0.0105" pos="0.04425 0 0.0015" contype="0" conaffinity="0" group="2" rgba="0.95 0.1 0.1 1" density="0"/>
      <geom name="quadrotor_vis_cam0" size="0.00525 0.009 0.00675" pos="0.045 0 0" type="box" contype="0" conaffinity="0" group="2" rgba="0.1 0.1 0.1 1" density="0"/>
      <geom name="quadrotor_vis_frustum0" size="0.036 0.012 0.009" pos="0.081 0 0" type="ellipsoid" contype="0" conaffinity="0" group="2" rgba="0.3 0.9 1 0.22" density="0"/>
      <geom name="quadrotor_vis_cam1" size="0.00525 0.009 0.00675" pos="0 0.045 0" quat="0.707107 0 0 0.707107" type="box" contype="0" conaffinity="0" group="2" rgba="0.1 0.1 0.1 1" density="0"/>
      <geom name="quadrotor_vis_frustum1" size="0.036 0.012 0.009" pos="0 0.081 0" quat="0.707107 0 0 0.707107" type="ellipsoid" contype="0" conaffinity="0" group="2" rgba="0.3 0.9 1 0.22" density="0"/>
      <geom name="quadrotor_vis_cam2" size="0.00525 0.009 0.00675" pos="-0.045 0 0" quat="0 0 0 1" type="box" contype="0" conaffinity="0" group="2" rgba="0.1 0.1 0.1 1" density="0"/>
      <geom name="quadrotor_vis_frustum2" size="0.036 0.012 0.009" pos="-0.081 0 0" quat="0 0 0 1" type="ellipsoid" contype="0" conaffinity="0" group="2" rgba="0.3 0.9 1 0.22" density="0"/>
      <geom name="quadrotor_vis_cam3" size="0.00525 0.009 0.00675" pos="0 -0.045 0" quat="-0.707107 0 0 0.707107" type="box" contype="0" conaffinity="0" group="2" rgba="0.1 0.1 0.1 1" density="0"/>
      <geom name="quadrotor_vis_frustum3" size="0.036 0.012 0.009" pos="0 -0.081 0" quat="-0.707107 0 0 0.707107" type="ellipsoid" contype="0" conaffinity="0" group="2" rgba="0.3 0.9 1 0.22" density="0"/>
    </body>
  </worldbody>
</mujoco>
