<?xml version="1.0"?>
<!--
  arm7: a 7-joint S-R-S (spherical shoulder, revolute elbow, spherical wrist)
  arm with a two-finger parallel gripper. The fingers are prismatic;
  finger_right is a mimic of finger_left, so the gripper adds one coordinate,
  and Robot::lock(&[("finger_left", w)]) (CLI: lock finger_left=W) makes the
  arm a plain 7-joint robot.

  Where the numbers come from (this project's own estimates, not a vendor file):
  * kinematics of a 7 kg-payload-class collaborative arm with about 0.8 m reach:
    shoulder 0.34 m above the base, upper arm 0.40 m, forearm 0.39 m, flange
    0.126 m past the wrist, alternating z / y axes, zero lateral offsets;
  * link masses from aluminium shells plus actuators (3.5 kg at the shoulder
    down to 0.5 kg at the flange, 16.8 kg in all); inertias of uniform solid
    cylinders about their centre of mass, Ixx = Iyy = m (3 r^2 + l^2) / 12,
    Izz = m r^2 / 2 (radii 70 mm at the shoulder to 40 mm at the flange); hand
    and fingers as uniform boxes, I = m (b^2 + c^2) / 12;
  * torque and speed limits of the order published for arms of this class:
    176 / 176 / 110 / 110 / 110 / 40 / 40 N m and 1.7-3.1 rad/s; position
    limits +-170 deg on the roll joints, +-120 deg on the pitch joints;
  * gripper: 0-40 mm per finger, 70 N, 0.2 m/s, typical of electric parallel
    grippers; viscous damping 0.5 N m s/rad at the shoulder to 0.1 at the wrist.
  Coulomb friction is left at zero; scenarios add it through Parameters.
-->
<robot name="arm7">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.06" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="1.560000e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.560000e-02" iyz="0.000000e+00" izz="1.620000e-02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075"/>
      <geometry><cylinder radius="0.09" length="0.15"/></geometry>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.71"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="1.595417e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.595417e-02" iyz="0.000000e+00" izz="8.575000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <parent link="link1"/>
    <child link="link2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.71"/>
    <dynamics damping="0.5" friction="0.0"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="1.595417e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.595417e-02" iyz="0.000000e+00" izz="8.575000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.07" length="0.2"/></geometry>
    </collision>
  </link>

  <joint name="joint3" type="revolute">
    <origin xyz="0 0 0.21" rpy="0 0 0"/>
    <parent link="link2"/>
    <child link="link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="1.75"/>
    <dynamics damping="0.4" friction="0.0"/>
  </joint>

  <link name="link3">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.8"/>
      <inertia ixx="1.185333e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.185333e-02" iyz="0.000000e+00" izz="5.040000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </collision>
  </link>

  <joint name="joint4" type="revolute">
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <parent link="link3"/>
    <child link="link4"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="110" velocity="2.27"/>
    <dynamics damping="0.4" friction="0.0"/>
  </joint>

  <link name="link4">
    <inertial>
      <origin xyz="0 0 0.1" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="1.058333e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.058333e-02" iyz="0.000000e+00" izz="4.500000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.1"/>
      <geometry><cylinder radius="0.06" length="0.2"/></geometry>
    </collision>
  </link>

  <joint name="joint5" type="revolute">
    <origin xyz="0 0 0.2" rpy="0 0 0"/>
    <parent link="link4"/>
    <child link="link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="2.44"/>
    <dynamics damping="0.3" friction="0.0"/>
  </joint>

  <link name="link5">
    <inertial>
      <origin xyz="0 0 0.09" rpy="0 0 0"/>
      <mass value="2"/>
      <inertia ixx="7.529167e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="7.529167e-03" iyz="0.000000e+00" izz="3.025000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.09"/>
      <geometry><cylinder radius="0.055" length="0.19"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.09"/>
      <geometry><cylinder radius="0.055" length="0.19"/></geometry>
    </collision>
  </link>

  <joint name="joint6" type="revolute">
    <origin xyz="0 0 0.19" rpy="0 0 0"/>
    <parent link="link5"/>
    <child link="link6"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="40" velocity="3.14"/>
    <dynamics damping="0.2" friction="0.0"/>
  </joint>

  <link name="link6">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="1.750000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.750000e-03" iyz="0.000000e+00" izz="1.500000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.04"/>
      <geometry><cylinder radius="0.05" length="0.1"/></geometry>
    </collision>
  </link>

  <joint name="joint7" type="revolute">
    <origin xyz="0 0 0.081" rpy="0 0 0"/>
    <parent link="link6"/>
    <child link="link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.054" upper="3.054" effort="40" velocity="3.14"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>

  <link name="link7">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="2.843750e-04" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.843750e-04" iyz="0.000000e+00" izz="4.000000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.02"/>
      <geometry><cylinder radius="0.04" length="0.045"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.02"/>
      <geometry><cylinder radius="0.04" length="0.045"/></geometry>
    </collision>
  </link>

  <joint name="flange_to_hand" type="fixed">
    <origin xyz="0 0 0.045" rpy="0 0 -0.785398163"/>
    <parent link="link7"/>
    <child link="hand"/>
  </joint>

  <link name="hand">
    <inertial>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <mass value="0.7"/>
      <inertia ixx="2.543333e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="4.200000e-04" iyz="0.000000e+00" izz="2.543333e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><box size="0.06 0.2 0.06"/></geometry>
    </visual>
  </link>

  <joint name="finger_left" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="finger_left_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
    <dynamics damping="1.0" friction="0.0"/>
  </joint>

  <link name="finger_left_link">
    <inertial>
      <origin xyz="0 0.01 0.025" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.208333e-05" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.208333e-05" iyz="0.000000e+00" izz="3.333333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 0.01 0.025"/>
      <geometry><box size="0.02 0.02 0.05"/></geometry>
    </visual>
  </link>

  <joint name="finger_right" type="prismatic">
    <origin xyz="0 0 0.0584" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="finger_right_link"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="0.04" effort="70" velocity="0.2"/>
    <dynamics damping="1.0" friction="0.0"/>
    <mimic joint="finger_left" multiplier="1.0" offset="0.0"/>
  </joint>

  <link name="finger_right_link">
    <inertial>
      <origin xyz="0 -0.01 0.025" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="1.208333e-05" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.208333e-05" iyz="0.000000e+00" izz="3.333333e-06"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.01 0.025"/>
      <geometry><box size="0.02 0.02 0.05"/></geometry>
    </visual>
  </link>

  <joint name="tcp" type="fixed">
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
    <parent link="hand"/>
    <child link="tcp_link"/>
  </joint>
  <link name="tcp_link"/>
</robot>
