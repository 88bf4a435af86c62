<?xml version="1.0"?>
<!-- The four-finger hand of D. Harmati's thesis, Section 4.1.
     Palm frame = world frame; finger i has its base at t_i with rotation R_i (about z).
     Each finger: joint 1 yaw about base z, joint 2 pitch about +y at the base (angle from
     vertical), joint 3 pitch about -y at the end of link 1; unit links; fingertip frame
     f<i>_tip at the end of link 2. In the base frame the fingertip is at
     (rho cos q1, rho sin q1, h), rho = sin q2 + sin(q2 - q3), h = cos q2 + cos(q2 - q3).
     Joint limits keep every finger in the "elbow down" branch (0 < q3 < pi). The thesis
     gives no limits; joint 2 may swing its link past straight down (up to 3.9 rad) so that
     a finger reaches contacts near its own base (needed past about 50 degrees of
     rotation about (1, 1, 1)); collisions are checked by coal, not by the limits.
     Collision shapes cover the whole finger: capsules of radius 0.02 [m] (the cylinders
     named *_capsule are turned into coal capsules by the collision_checking tags), link 2's
     up to 5 mm before the fingertip frame, and a fingertip sphere of radius 0.03 centred on
     the tip frame that encloses the capsule's end (contacts are those of a 3 cm sphere).
     Limits for a hand of this size (1 m links, a 1 kg object): 150 N m per joint, 2 rad/s;
     no inertias (the links' own weight is not modelled). -->
<robot name="fingerplan_hand">
  <link name="palm"/>
  <joint name="f1_base_fixed" type="fixed">
    <parent link="palm"/><child link="f1_base"/>
    <origin xyz="1 1 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <link name="f1_base">
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <joint name="f1_j1" type="revolute">
    <parent link="f1_base"/><child link="f1_yaw"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.7853981634" upper="2.3561944902" effort="150" velocity="2"/>
  </joint>
  <link name="f1_yaw"/>
  <joint name="f1_j2" type="revolute">
    <parent link="f1_yaw"/><child link="f1_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="3.9" effort="150" velocity="2"/>
  </joint>
  <link name="f1_link1">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f1_link1_capsule"><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></collision>
    <collision_checking><capsule name="f1_link1_capsule"/></collision_checking>
  </link>
  <joint name="f1_j3" type="revolute">
    <parent link="f1_link1"/><child link="f1_link2"/>
    <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.01" upper="3.1315926536" effort="150" velocity="2"/>
  </joint>
  <link name="f1_link2">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f1_link2_capsule"><origin xyz="0 0 0.4975"/><geometry><cylinder radius="0.02" length="0.995"/></geometry></collision>
    <collision_checking><capsule name="f1_link2_capsule"/></collision_checking>
  </link>
  <joint name="f1_tip_fixed" type="fixed">
    <parent link="f1_link2"/><child link="f1_tip"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <link name="f1_tip">
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision name="f1_tip_sphere"><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="f2_base_fixed" type="fixed">
    <parent link="palm"/><child link="f2_base"/>
    <origin xyz="1 -1 0" rpy="0 0 1.5707963267948966"/>
  </joint>
  <link name="f2_base">
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <joint name="f2_j1" type="revolute">
    <parent link="f2_base"/><child link="f2_yaw"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.7853981634" upper="2.3561944902" effort="150" velocity="2"/>
  </joint>
  <link name="f2_yaw"/>
  <joint name="f2_j2" type="revolute">
    <parent link="f2_yaw"/><child link="f2_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="3.9" effort="150" velocity="2"/>
  </joint>
  <link name="f2_link1">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f2_link1_capsule"><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></collision>
    <collision_checking><capsule name="f2_link1_capsule"/></collision_checking>
  </link>
  <joint name="f2_j3" type="revolute">
    <parent link="f2_link1"/><child link="f2_link2"/>
    <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.01" upper="3.1315926536" effort="150" velocity="2"/>
  </joint>
  <link name="f2_link2">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f2_link2_capsule"><origin xyz="0 0 0.4975"/><geometry><cylinder radius="0.02" length="0.995"/></geometry></collision>
    <collision_checking><capsule name="f2_link2_capsule"/></collision_checking>
  </link>
  <joint name="f2_tip_fixed" type="fixed">
    <parent link="f2_link2"/><child link="f2_tip"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <link name="f2_tip">
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision name="f2_tip_sphere"><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="f3_base_fixed" type="fixed">
    <parent link="palm"/><child link="f3_base"/>
    <origin xyz="-1 1 0" rpy="0 0 -1.5707963267948966"/>
  </joint>
  <link name="f3_base">
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <joint name="f3_j1" type="revolute">
    <parent link="f3_base"/><child link="f3_yaw"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.7853981634" upper="2.3561944902" effort="150" velocity="2"/>
  </joint>
  <link name="f3_yaw"/>
  <joint name="f3_j2" type="revolute">
    <parent link="f3_yaw"/><child link="f3_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="3.9" effort="150" velocity="2"/>
  </joint>
  <link name="f3_link1">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f3_link1_capsule"><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></collision>
    <collision_checking><capsule name="f3_link1_capsule"/></collision_checking>
  </link>
  <joint name="f3_j3" type="revolute">
    <parent link="f3_link1"/><child link="f3_link2"/>
    <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.01" upper="3.1315926536" effort="150" velocity="2"/>
  </joint>
  <link name="f3_link2">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f3_link2_capsule"><origin xyz="0 0 0.4975"/><geometry><cylinder radius="0.02" length="0.995"/></geometry></collision>
    <collision_checking><capsule name="f3_link2_capsule"/></collision_checking>
  </link>
  <joint name="f3_tip_fixed" type="fixed">
    <parent link="f3_link2"/><child link="f3_tip"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <link name="f3_tip">
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision name="f3_tip_sphere"><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="f4_base_fixed" type="fixed">
    <parent link="palm"/><child link="f4_base"/>
    <origin xyz="-1 -1 0" rpy="0 0 0"/>
  </joint>
  <link name="f4_base">
    <visual><geometry><sphere radius="0.06"/></geometry></visual>
  </link>
  <joint name="f4_j1" type="revolute">
    <parent link="f4_base"/><child link="f4_yaw"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.7853981634" upper="2.3561944902" effort="150" velocity="2"/>
  </joint>
  <link name="f4_yaw"/>
  <joint name="f4_j2" type="revolute">
    <parent link="f4_yaw"/><child link="f4_link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.3" upper="3.9" effort="150" velocity="2"/>
  </joint>
  <link name="f4_link1">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f4_link1_capsule"><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></collision>
    <collision_checking><capsule name="f4_link1_capsule"/></collision_checking>
  </link>
  <joint name="f4_j3" type="revolute">
    <parent link="f4_link1"/><child link="f4_link2"/>
    <origin xyz="0 0 1" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.01" upper="3.1315926536" effort="150" velocity="2"/>
  </joint>
  <link name="f4_link2">
    <visual><origin xyz="0 0 0.5"/><geometry><cylinder radius="0.02" length="1.0"/></geometry></visual>
    <collision name="f4_link2_capsule"><origin xyz="0 0 0.4975"/><geometry><cylinder radius="0.02" length="0.995"/></geometry></collision>
    <collision_checking><capsule name="f4_link2_capsule"/></collision_checking>
  </link>
  <joint name="f4_tip_fixed" type="fixed">
    <parent link="f4_link2"/><child link="f4_tip"/>
    <origin xyz="0 0 1" rpy="0 0 0"/>
  </joint>
  <link name="f4_tip">
    <visual><geometry><sphere radius="0.03"/></geometry></visual>
    <collision name="f4_tip_sphere"><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
</robot>
