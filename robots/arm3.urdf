<?xml version="1.0"?>
<!--
  arm3: a three-joint anthropomorphic arm (base yaw, shoulder pitch, elbow
  pitch), the smallest spatial arm whose gravity and Coriolis couplings are all
  present.

  Where the numbers come from (this project's own estimates, not a vendor file):
  * proportions of a small 3-5 kg-payload arm: shoulder 0.27 m above the floor,
    upper arm 0.35 m, forearm 0.30 m, a 0.6 kg wrist/tool block at the end
    (reach about 0.72 m);
  * link masses are aluminium shells plus a geared actuator of 1-1.5 kg each;
    inertias are those of uniform solid cylinders about their centre of mass,
    Ixx = Iyy = m (3 r^2 + l^2) / 12, Izz = m r^2 / 2 (radii 0.06, 0.045,
    0.04 m), and of a uniform 80 mm cube for the tool, I = m a^2 / 6;
  * limits: +-170 deg at the base as usual for such arms, +-115 deg shoulder,
    +-145 deg elbow; peak torques 60 / 80 / 30 N m against a worst-case gravity
    torque of about 14 N m at the shoulder; speeds 2.0-2.5 rad/s;
    viscous damping 0.2 / 0.2 / 0.1 N m s/rad. Coulomb friction is left at zero
    here; scenarios add it through the parameter schedule.
-->
<robot name="arm3">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.07" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="1.390000e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.390000e-02" iyz="0.000000e+00" izz="1.280000e-02"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.075"/>
      <geometry><cylinder radius="0.08" length="0.15"/></geometry>
    </visual>
  </link>

  <joint name="base_yaw" type="revolute">
    <origin xyz="0 0 0.15" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="turret"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="60" velocity="2.0"/>
    <dynamics damping="0.2" friction="0.0"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="5.250000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="5.250000e-03" iyz="0.000000e+00" izz="4.500000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.06"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
    </visual>
  </link>

  <joint name="shoulder_pitch" type="revolute">
    <origin xyz="0 0 0.12" rpy="0 0 0"/>
    <parent link="turret"/>
    <child link="upper_arm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="80" velocity="2.0"/>
    <dynamics damping="0.2" friction="0.0"/>
  </joint>

  <link name="upper_arm">
    <inertial>
      <origin xyz="0 0 0.175" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="2.357208e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.357208e-02" iyz="0.000000e+00" izz="2.227500e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.175"/>
      <geometry><cylinder radius="0.045" length="0.35"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.175"/>
      <geometry><cylinder radius="0.045" length="0.35"/></geometry>
    </collision>
  </link>

  <joint name="elbow_pitch" type="revolute">
    <origin xyz="0 0 0.35" rpy="0 0 0"/>
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.53" upper="2.53" effort="30" velocity="2.5"/>
    <dynamics damping="0.1" friction="0.0"/>
  </joint>

  <link name="forearm">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="1.027000e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.027000e-02" iyz="0.000000e+00" izz="1.040000e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.04" length="0.30"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0 0.15"/>
      <geometry><cylinder radius="0.04" length="0.30"/></geometry>
    </collision>
  </link>

  <joint name="wrist_mount" type="fixed">
    <origin xyz="0 0 0.30" rpy="0 0 0"/>
    <parent link="forearm"/>
    <child link="tool"/>
  </joint>

  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.6"/>
      <inertia ixx="6.400000e-04" ixy="0.000000e+00" ixz="0.000000e+00" iyy="6.400000e-04" iyz="0.000000e+00" izz="6.400000e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><box size="0.08 0.08 0.08"/></geometry>
    </visual>
  </link>
</robot>
