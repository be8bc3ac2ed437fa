<!-- Example user obstacles for the obstacles option of `panodp scene` (the command is in docs/SCENES.md).
     Coordinates are in the arena frame (origin = arena centre, z up, metres); the scene rotates them by its yaw option.
     Allowed geoms: sphere, capsule, ellipsoid, box, on the worldbody, on static bodies or on mocap bodies.
     Planes are ignored (the scene has its own floor); joints are refused. -->
<mujoco model="example_obstacles">
  <worldbody>
    <!-- A gate: two posts and a beam, 4 m east of the centre. -->
    <geom name="gate_post_s" type="capsule" fromto="4 -1.5 0  4 -1.5 4" size="0.1" rgba="0.8 0.3 0.2 1"/>
    <geom name="gate_post_n" type="capsule" fromto="4 1.5 0  4 1.5 4" size="0.1" rgba="0.8 0.3 0.2 1"/>
    <geom name="gate_beam" type="box" pos="4 0 4.1" size="0.1 1.7 0.1" rgba="0.8 0.3 0.2 1"/>
    <!-- A thin wall segment, rotated 30 degrees about z. -->
    <geom name="wall" type="box" pos="-3 4 1.5" size="2 0.05 1.5" euler="0 0 30" rgba="0.5 0.5 0.7 1"
          group="0"/>
    <!-- A flat ellipsoid and a ball on a (static) body. -->
    <geom name="blimp" type="ellipsoid" pos="-4 -4 3" size="1.5 0.6 0.6" rgba="0.9 0.8 0.2 1"/>
    <body name="tree" pos="0 -7 0">
      <geom name="trunk" type="capsule" fromto="0 0 0  0 0 3" size="0.15" rgba="0.45 0.3 0.15 1"/>
      <geom name="crown" type="sphere" pos="0 0 3.5" size="1.0" rgba="0.2 0.6 0.2 1"/>
    </body>
    <!-- A mocap body is imported as a (static) mocap obstacle. -->
    <body name="buoy" pos="6 6 2" mocap="true">
      <geom name="buoy" type="sphere" size="0.5" rgba="0.9 0.5 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
