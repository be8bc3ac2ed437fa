<!-- A complete hand-written scene (docs/SCENES.md): two drones swap sides past a pole, a thin stalk, a box and a
     moving ball. Use it with `panodp render --scene assets/example_scene.xml` or `panodp depth --scene ...`.
     Rules: drones are bodies drone_0 .. drone_{N-1} at their start positions, each with three slide joints
     drone_i_x/y/z (world axes), one sphere drone_i_proxy in group 1 (its size is the drone radius, its mass the
     drone mass) and three filterexact actuators drone_i_ax/ay/az (dynprm = 1/lag rate, gainprm = mass).
     Goals: numeric "goals", 3 numbers per drone. Obstacles: group 0, types plane / sphere / capsule / ellipsoid /
     box. Moving obstacles: mocap bodies (one geom each) + numeric "mocap_motion", 5 numbers per mocap body
     (amp_x amp_y amp_z freq_hz phase_rad): pos(t) = pos + amp sin(2 pi f t + phase). Visual-only geoms: group 2. -->
<mujoco model="example_scene">
  <compiler angle="radian"/>
  <!-- ctrl_dt / n_substeps = (1/15) / 4 s; collisions are metrics, not physics. -->
  <option timestep="0.0166667">
    <flag constraint="disable" contact="disable"/>
  </option>
  <asset>
    <!-- mjx.ray needs at least one material in the model. -->
    <material name="drone_mat" rgba="0.2 0.45 0.9 1"/>
  </asset>
  <worldbody>
    <light name="sun" pos="0 0 60" dir="0 0 -1" type="directional"/>
    <geom name="floor" type="plane" size="0 0 0.1" rgba="0.85 0.85 0.82 1"/>
    <geom name="pole" type="capsule" fromto="0 0.8 0  0 0.8 4" size="0.25" rgba="0.55 0.55 0.6 1"/>
    <geom name="stalk" type="capsule" fromto="-2 -1.2 0  -1.6 -1.1 5" size="0.02" rgba="0.45 0.6 0.25 1"/>
    <geom name="crate" type="box" pos="2.5 -1.5 1" size="0.5 0.5 1" euler="0 0 0.4" rgba="0.6 0.45 0.3 1"/>
    <body name="ball" pos="3 1.5 2.5" mocap="true">
      <geom name="ball" type="sphere" size="0.4" rgba="0.9 0.5 0.2 1"/>
    </body>
    <body name="drone_0" pos="-6 -0.5 2">
      <joint name="drone_0_x" type="slide" axis="1 0 0" damping="0.375"/>
      <joint name="drone_0_y" type="slide" axis="0 1 0" damping="0.375"/>
      <joint name="drone_0_z" type="slide" axis="0 0 1" damping="0.375"/>
      <geom name="drone_0_proxy" type="sphere" size="0.15" mass="1" group="1" contype="0" conaffinity="0"
            material="drone_mat"/>
    </body>
    <body name="drone_1" pos="6 0.5 2">
      <joint name="drone_1_x" type="slide" axis="1 0 0" damping="0.375"/>
      <joint name="drone_1_y" type="slide" axis="0 1 0" damping="0.375"/>
      <joint name="drone_1_z" type="slide" axis="0 0 1" damping="0.375"/>
      <geom name="drone_1_proxy" type="sphere" size="0.15" mass="1" group="1" contype="0" conaffinity="0"
            material="drone_mat"/>
    </body>
  </worldbody>
  <actuator>
    <general name="drone_0_ax" joint="drone_0_x" dyntype="filterexact" dynprm="0.0833333" gainprm="1"/>
    <general name="drone_0_ay" joint="drone_0_y" dyntype="filterexact" dynprm="0.0833333" gainprm="1"/>
    <general name="drone_0_az" joint="drone_0_z" dyntype="filterexact" dynprm="0.0833333" gainprm="1"/>
    <general name="drone_1_ax" joint="drone_1_x" dyntype="filterexact" dynprm="0.0833333" gainprm="1"/>
    <general name="drone_1_ay" joint="drone_1_y" dyntype="filterexact" dynprm="0.0833333" gainprm="1"/>
    <general name="drone_1_az" joint="drone_1_z" dyntype="filterexact" dynprm="0.0833333" gainprm="1"/>
  </actuator>
  <custom>
    <numeric name="goals" size="6" data="6 -0.5 2  -6 0.5 2"/>
    <numeric name="mocap_motion" size="5" data="0 1.5 0  0.1 0"/>
  </custom>
</mujoco>
