<?xml version="1.0"?>
<!--
  planar2: a two-link planar arm moving in the vertical x-z plane, the textbook
  "planar elbow manipulator" (Spong, Hutchinson & Vidyasagar, Robot Modeling and
  Control, 2006, sec. 7.4.1), whose closed-form M(q), C(q,qd)qd and g(q) the
  tests compare against.

  Where the numbers come from (this project's own choice, not a vendor file):
  * links are uniform aluminium box beams 50 x 50 mm, lengths l1 = 0.5 m and
    l2 = 0.4 m, masses m1 = 2.0 kg and m2 = 1.2 kg (beam plus a share of the
    actuator), so the centres of mass sit at lc1 = 0.25 m, lc2 = 0.2 m;
  * inertias about the centre of mass are those of a uniform box,
    I = m (a^2 + b^2) / 12: I1 = 2.0 (0.5^2 + 0.05^2) / 12 = 0.0420833333,
    I2 = 1.2 (0.4^2 + 0.05^2) / 12 = 0.01625 about the joint axis;
  * limits are typical of small geared servo joints: 50 N m / 25 N m peak,
    3 rad/s and 4 rad/s; viscous damping 0.05 N m s/rad.
  Angles: both axes are -y, so q = 0 is the arm stretched along +x and positive
  q lifts the arm towards +z (gravity is -9.81 along z).
-->
<robot name="planar2">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.15"/>
      <mass value="5.0"/>
      <inertia ixx="0.04" ixy="0" ixz="0" iyy="0.04" iyz="0" izz="0.02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15"/>
      <geometry><box size="0.12 0.12 0.3"/></geometry>
    </visual>
  </link>

  <joint name="shoulder" type="revolute">
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="upper_link"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159265" upper="3.14159265" effort="50" velocity="3.0"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <link name="upper_link">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.000833333333" ixy="0" ixz="0" iyy="0.0420833333" iyz="0" izz="0.0420833333"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.25 0 0"/>
      <geometry><box size="0.5 0.05 0.05"/></geometry>
    </collision>
  </link>

  <joint name="elbow" type="revolute">
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <parent link="upper_link"/>
    <child link="fore_link"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.8" upper="2.8" effort="25" velocity="4.0"/>
    <dynamics damping="0.05" friction="0.0"/>
  </joint>

  <link name="fore_link">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.01625" iyz="0" izz="0.01625"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0 0"/>
      <geometry><box size="0.4 0.05 0.05"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.2 0 0"/>
      <geometry><box size="0.4 0.05 0.05"/></geometry>
    </collision>
  </link>

  <joint name="tool" type="fixed">
    <origin xyz="0.4 0 0"/>
    <parent link="fore_link"/>
    <child link="tool_link"/>
  </joint>
  <link name="tool_link"/>
</robot>
