<?xml version="1.0" encoding="utf-8"?>
<!-- =================================================================================== -->
<!-- Vendor-style test file written for feasible-model's tests (not a vendor file).      -->
<!-- A 7-dof arm with the frame layout of the published modified-DH table of the Franka  -->
<!-- Emika Panda (a, d, alpha) and its published joint limits, with this project's own   -->
<!-- plausible masses and inertias (full tensors, rotated inertial frames), a fixed       -->
<!-- flange and hand (rotated -45 deg), two prismatic fingers (the second a mimic of the  -->
<!-- first), package:// meshes that are not on disk, and the extra elements vendor files  -->
<!-- carry (transmissions, gazebo tags, safety controllers, calibration).                -->
<!-- =================================================================================== -->
<robot name="panda_like" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <material name="white"><color rgba="1 1 1 1"/></material>
  <material name="dark"><color rgba="0.2 0.2 0.2 1"/></material>
  <link name="world"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/>
    <child link="panda_link0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="panda_link0">
    <inertial>
      <origin xyz="-0.025 0 0.06" rpy="0 0 0"/>
      <mass value="3.06"/>
      <inertia ixx="9.019933e-03" ixy="0.000000e+00" ixz="1.986693e-04" iyy="1.200000e-02" iyz="0.000000e+00" izz="1.098007e-02"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link0.dae"/></geometry>
      <material name="white"/>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link0.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint1" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8971999999999998" soft_upper_limit="2.8971999999999998"/>
    <origin rpy="0 0 0" xyz="0 0 0.333"/>
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-2.8973" upper="2.8973" velocity="2.175"/>
    <dynamics damping="0.003" friction="0.01"/>
  </joint>
  <link name="panda_link1">
    <inertial>
      <origin xyz="0 -0.03 -0.07" rpy="0 0 0"/>
      <mass value="2.92"/>
      <inertia ixx="1.991713e-02" ixy="4.088244e-04" ixz="-1.973475e-04" iyy="1.798321e-02" iyz="9.735459e-04" izz="8.099667e-03"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link1.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link1.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint2" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-1.7627" soft_upper_limit="1.7627"/>
    <origin rpy="-1.5707963267948966 0 0" xyz="0 0 0"/>
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-1.7628" upper="1.7628" velocity="2.175"/>
    <dynamics damping="0.006" friction="0.02"/>
  </joint>
  <link name="panda_link2">
    <inertial>
      <origin xyz="0 -0.07 0.03" rpy="0.2 0 0"/>
      <mass value="2.74"/>
      <inertia ixx="2.182534e-02" ixy="0.000000e+00" ixz="-5.646425e-04" iyy="1.000000e-02" iyz="0.000000e+00" izz="2.017466e-02"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link2.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link2.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint3" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8971999999999998" soft_upper_limit="2.8971999999999998"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0 -0.316 0"/>
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-2.8973" upper="2.8973" velocity="2.175"/>
    <dynamics damping="0.009" friction="0.03"/>
  </joint>
  <link name="panda_link3">
    <inertial>
      <origin xyz="0.04 0.03 -0.06" rpy="0 0 0"/>
      <mass value="2.38"/>
      <inertia ixx="1.293259e-02" ixy="-1.166309e-04" ixz="6.718185e-04" iyy="1.176318e-02" iyz="1.162419e-03" izz="6.304224e-03"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link3.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link3.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint4" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-3.0717" soft_upper_limit="-0.0699"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0.0825 0 0"/>
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <axis xyz="0 0 1"/>
    <limit effort="87" lower="-3.0718" upper="-0.0698" velocity="2.175"/>
    <dynamics damping="0.012" friction="0.04"/>
  </joint>
  <link name="panda_link4">
    <inertial>
      <origin xyz="-0.05 0.1 0.03" rpy="0 0 0.3"/>
      <mass value="2.43"/>
      <inertia ixx="1.493847e-02" ixy="2.510746e-03" ixz="0.000000e+00" iyy="1.006153e-02" iyz="0.000000e+00" izz="1.500000e-02"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link4.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link4.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint5" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8971999999999998" soft_upper_limit="2.8971999999999998"/>
    <origin rpy="-1.5707963267948966 0 0" xyz="-0.0825 0.384 0"/>
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-2.8973" upper="2.8973" velocity="2.61"/>
    <dynamics damping="0.015" friction="0.05"/>
  </joint>
  <link name="panda_link5">
    <inertial>
      <origin xyz="-0.01 0.04 -0.11" rpy="0 0 0"/>
      <mass value="3.5"/>
      <inertia ixx="3.496476e-02" ixy="-3.512436e-04" ixz="3.540335e-04" iyy="3.149928e-02" iyz="3.528526e-03" izz="8.535962e-03"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link5.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link5.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint6" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-0.017400000000000002" soft_upper_limit="3.7523999999999997"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-0.0175" upper="3.7525" velocity="2.61"/>
    <dynamics damping="0.018" friction="0.06"/>
  </joint>
  <link name="panda_link6">
    <inertial>
      <origin xyz="0.06 -0.01 0.01" rpy="0 0.1 0"/>
      <mass value="1.47"/>
      <inertia ixx="4.137162e-03" ixy="-1.869073e-04" ixz="5.812093e-04" iyy="5.981247e-03" iyz="5.831545e-05" izz="6.881591e-03"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link6.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link6.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint7" type="revolute">
    <safety_controller k_position="100.0" k_velocity="40.0" soft_lower_limit="-2.8971999999999998" soft_upper_limit="2.8971999999999998"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0.088 0 0"/>
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <axis xyz="0 0 1"/>
    <limit effort="12" lower="-2.8973" upper="2.8973" velocity="2.61"/>
    <dynamics damping="0.021" friction="0.07"/>
  </joint>
  <link name="panda_link7">
    <inertial>
      <origin xyz="0.01 0.01 0.08" rpy="0 0 0"/>
      <mass value="0.45"/>
      <inertia ixx="1.200000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.082534e-03" iyz="5.646425e-05" izz="9.174664e-04"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/link7.dae"/></geometry>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/link7.stl"/></geometry>
    </collision>
  </link>
  <joint name="panda_joint8" type="fixed">
    <origin rpy="0 0 0" xyz="0 0 0.107"/>
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <axis xyz="0 0 0"/>
  </joint>
  <link name="panda_link8"/>
  <joint name="panda_hand_joint" type="fixed">
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
    <origin rpy="0 0 -0.785398163397" xyz="0 0 0"/>
  </joint>
  <link name="panda_hand">
    <inertial>
      <origin xyz="-0.01 0 0.03" rpy="0 0 0.1"/>
      <mass value="0.73"/>
      <inertia ixx="2.500000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="5.039967e-04" iyz="-7.986673e-05" izz="2.096003e-03"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/hand.dae"/></geometry>
      <material name="dark"/>
    </visual>
    <collision>
      <geometry><mesh filename="package://panda_like_description/meshes/collision/hand.stl" scale="0.001 0.001 0.001"/></geometry>
    </collision>
  </link>
  <link name="panda_leftfinger">
    <inertial>
      <origin xyz="0 0.01 0.02" rpy="0 0 0"/>
      <mass value="0.015"/>
      <inertia ixx="2.400000e-06" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.200000e-06" iyz="0.000000e+00" izz="9.000000e-07"/>
    </inertial>
    <visual>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/finger.dae"/></geometry>
    </visual>
  </link>
  <link name="panda_rightfinger">
    <inertial>
      <origin xyz="0 -0.01 0.02" rpy="0 0 3.14159"/>
      <mass value="0.015"/>
      <inertia ixx="2.400000e-06" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.200000e-06" iyz="0.000000e+00" izz="9.000000e-07"/>
    </inertial>
    <visual>
      <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
      <geometry><mesh filename="package://panda_like_description/meshes/visual/finger.dae"/></geometry>
    </visual>
  </link>
  <joint name="panda_finger_joint1" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_leftfinger"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/>
    <axis xyz="0 1 0"/>
    <limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>
    <dynamics damping="0.3"/>
  </joint>
  <joint name="panda_finger_joint2" type="prismatic">
    <parent link="panda_hand"/>
    <child link="panda_rightfinger"/>
    <origin rpy="0 0 0" xyz="0 0 0.0584"/>
    <axis xyz="0 -1 0"/>
    <limit effort="20" lower="0.0" upper="0.04" velocity="0.2"/>
    <mimic joint="panda_finger_joint1"/>
    <dynamics damping="0.3"/>
  </joint>
  <transmission name="panda_tran1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="panda_joint1"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="panda_motor1"><mechanicalReduction>1</mechanicalReduction></actuator>
  </transmission>
  <gazebo reference="panda_link1"><selfCollide>false</selfCollide></gazebo>
</robot>
