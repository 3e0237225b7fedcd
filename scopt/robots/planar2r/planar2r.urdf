<?xml version="1.0"?>
<!-- Planar 2-DOF revolute arm used in the scopt lessons.
     Moves in the z = 0 plane: both joints rotate about z, both links are 0.7 m long
     along their local x axis.  URDF has no capsule primitive, so each link's collision
     shape is a cylinder of radius 0.02 m lying along the link's x axis (the cylinder
     axis is local z, turned onto x by pitch = pi/2).  The tool frame sits at the tip
     (x = 0.7 m on link2) and carries a 0.01 m sphere. -->
<robot name="planar2r">
  <link name="base"/>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="2.0" effort="10.0"/>
  </joint>

  <link name="link1">
    <collision>
      <origin xyz="0.35 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.7"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="2.0" effort="10.0"/>
  </joint>

  <link name="link2">
    <collision>
      <origin xyz="0.35 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.7"/>
      </geometry>
    </collision>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.7 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.01"/>
      </geometry>
    </collision>
  </link>
</robot>
