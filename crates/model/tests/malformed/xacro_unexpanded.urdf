<?xml version="1.0"?>
<!-- malformed on purpose: a .xacro saved as .urdf without running xacro -->
<robot name="bad" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:property name="d1" value="0.333"/>
  <link name="base"/>
  <joint name="j1" type="revolute">
    <origin xyz="0 0 ${d1}"/>
    <parent link="base"/><child link="a"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="10" velocity="1"/>
  </joint>
  <link name="a"><inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
</robot>
