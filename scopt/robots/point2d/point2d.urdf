<?xml version="1.0"?>
<!-- Point robot in the plane used in the scopt lessons: two prismatic joints,
     x then y, each limited to [-2, 2] m at 1.0 m/s.  The moving link "point"
     carries a sphere of radius 0.01 m as its collision shape. -->
<robot name="point2d">
  <link name="base"/>

  <joint name="x" type="prismatic">
    <parent link="base"/>
    <child link="slider_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.0" effort="10.0"/>
  </joint>

  <link name="slider_x"/>

  <joint name="y" type="prismatic">
    <parent link="slider_x"/>
    <child link="point"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" velocity="1.0" effort="10.0"/>
  </joint>

  <link name="point">
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.01"/>
      </geometry>
    </collision>
  </link>
</robot>
