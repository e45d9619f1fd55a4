<?xml version="1.0"?>
<!-- Vendor-style test file written for feasible-model's tests (not a vendor file): a  -->
<!-- mobile manipulator as a kinematic tree. Its base is fixed to the world for the     -->
<!-- dynamics (wheels spin freely as continuous joints); a prismatic torso lift carries -->
<!-- a pan-tilt head (one branch) and a 5-joint arm with oblique, non-unit axes (another -->
<!-- branch) ending in a two-finger revolute gripper whose right finger mimics the left  -->
<!-- with multiplier -1 and an offset. Masses and inertias are this project's own        -->
<!-- plausible values (a 25 kg base, 8 kg torso, 1-3 kg arm links), several with rotated -->
<!-- inertial frames and full tensors; meshes are package:// paths that are not on disk. -->
<robot name="mobile_like">
  <link name="base_footprint"/>
  <joint name="base_footprint_joint" type="fixed">
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <parent link="base_footprint"/>
    <child link="base_link"/>
  </joint>
  <link name="base_link">
    <inertial>
      <origin xyz="-0.02 0 0.1" rpy="0 0 0"/>
      <mass value="25"/>
      <inertia ixx="6.510417e-01" ixy="0.000000e+00" ixz="0.000000e+00" iyy="8.802083e-01" iyz="0.000000e+00" izz="1.270833e+00"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/base.dae" scale="1 1 1"/></geometry></visual>
    <collision><geometry><box size="0.6 0.5 0.25"/></geometry></collision>
  </link>
  <joint name="l_wheel_joint" type="continuous">
    <origin xyz="0 0.25 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="base_link"/>
    <child link="l_wheel_link"/>
    <axis xyz="0 0 1"/>
    <limit effort="40" velocity="20"/>
    <dynamics damping="0.2" friction="0.5"/>
  </joint>
  <link name="l_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="4.062500e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="4.062500e-03" iyz="0.000000e+00" izz="7.500000e-03"/>
    </inertial>
    <collision><geometry><cylinder radius="0.1" length="0.05"/></geometry></collision>
  </link>
  <joint name="r_wheel_joint" type="continuous">
    <origin xyz="0 -0.25 0" rpy="1.5707963267948966 0 0"/>
    <parent link="base_link"/>
    <child link="r_wheel_link"/>
    <axis xyz="0 0 -1"/>
    <limit effort="40" velocity="20"/>
    <dynamics damping="0.2" friction="0.5"/>
  </joint>
  <link name="r_wheel_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="4.062500e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="4.062500e-03" iyz="0.000000e+00" izz="7.500000e-03"/>
    </inertial>
    <collision><geometry><cylinder radius="0.1" length="0.05"/></geometry></collision>
  </link>
  <joint name="caster_joint" type="fixed">
    <origin xyz="-0.25 0 -0.05" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="caster_link"/>
  </joint>
  <link name="caster_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="1.000000e-04" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.000000e-04" iyz="0.000000e+00" izz="1.000000e-04"/>
    </inertial>
    <collision><geometry><sphere radius="0.05"/></geometry></collision>
  </link>
  <joint name="torso_lift_joint" type="prismatic">
    <origin xyz="-0.08 0 0.38" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="torso_lift_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.35" effort="600" velocity="0.1"/>
    <dynamics damping="100.0"/>
  </joint>
  <link name="torso_lift_link">
    <inertial>
      <origin xyz="-0.01 0 -0.1" rpy="0 0 0"/>
      <mass value="8"/>
      <inertia ixx="2.999167e-01" ixy="1.663890e-03" ixz="0.000000e+00" iyy="2.667499e-01" iyz="0.000000e+00" izz="8.666667e-02"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/torso.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="head_pan_joint" type="revolute">
    <origin xyz="0.05 0 0.6" rpy="0 0 0"/>
    <parent link="torso_lift_link"/>
    <child link="head_pan_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57" upper="1.57" effort="10" velocity="3.0"/>
  </joint>
  <link name="head_pan_link">
    <inertial>
      <origin xyz="0.01 0 0.03" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="1.740000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="9.066667e-04" iyz="0.000000e+00" izz="2.166667e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/head_pan.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="head_tilt_joint" type="revolute">
    <origin xyz="0.1 0 0.06" rpy="0 0 0"/>
    <parent link="head_pan_link"/>
    <child link="head_tilt_link"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.76" upper="1.45" effort="10" velocity="3.0"/>
  </joint>
  <link name="head_tilt_link">
    <inertial>
      <origin xyz="0.03 0 0.02" rpy="0 0.2 0"/>
      <mass value="1.2"/>
      <inertia ixx="7.250000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.692325e-03" iyz="-5.215070e-04" izz="6.837675e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/head_tilt.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="head_camera_joint" type="fixed">
    <origin xyz="0.06 0 0.03" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
    <parent link="head_tilt_link"/>
    <child link="head_camera_link"/>
  </joint>
  <link name="head_camera_link"/>
  <joint name="shoulder_pan_joint" type="revolute">
    <origin xyz="0.12 0 0.35" rpy="0 0 0"/>
    <parent link="torso_lift_link"/>
    <child link="shoulder_pan_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.6" upper="1.6" effort="33" velocity="1.25"/>
    <dynamics damping="1.0"/>
  </joint>
  <link name="shoulder_pan_link">
    <inertial>
      <origin xyz="0.09 0 0" rpy="0 1.5708 0"/>
      <mass value="2.5"/>
      <inertia ixx="1.058333e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.058333e-02" iyz="0.000000e+00" izz="4.500000e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/shoulder_pan.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <origin xyz="0.117 0 0.06" rpy="0 0 0"/>
    <parent link="shoulder_pan_link"/>
    <child link="shoulder_lift_link"/>
    <axis xyz="0 2 0"/>
    <limit lower="-1.22" upper="1.52" effort="131" velocity="1.45"/>
    <dynamics damping="1.0"/>
  </joint>
  <link name="shoulder_lift_link">
    <inertial>
      <origin xyz="0.14 0.01 0" rpy="0 1.5708 0"/>
      <mass value="2.8"/>
      <inertia ixx="1.710333e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.707320e-02" iyz="6.021619e-04" izz="5.070133e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/shoulder_lift.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="upperarm_roll_joint" type="continuous">
    <origin xyz="0.219 0 0" rpy="0 0 0"/>
    <parent link="shoulder_lift_link"/>
    <child link="upperarm_roll_link"/>
    <axis xyz="1 0 0"/>
    <limit effort="76" velocity="1.57"/>
    <dynamics damping="5.0"/>
  </joint>
  <link name="upperarm_roll_link">
    <inertial>
      <origin xyz="0.12 0 0.01" rpy="0 1.5708 0"/>
      <mass value="2.3"/>
      <inertia ixx="9.406042e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="9.406042e-03" iyz="0.000000e+00" izz="3.478750e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/upperarm_roll.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="elbow_flex_joint" type="revolute">
    <origin xyz="0.133 0 0" rpy="0 0 0"/>
    <parent link="upperarm_roll_link"/>
    <child link="elbow_flex_link"/>
    <axis xyz="0 3 4"/>
    <limit lower="-2.25" upper="2.25" effort="66" velocity="1.52"/>
    <dynamics damping="1.0"/>
  </joint>
  <link name="elbow_flex_link">
    <inertial>
      <origin xyz="0.13 0 0" rpy="0 1.5708 0"/>
      <mass value="2"/>
      <inertia ixx="9.316667e-03" ixy="6.599098e-20" ixz="0.000000e+00" iyy="9.316667e-03" iyz="0.000000e+00" izz="2.500000e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/elbow_flex.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="wrist_flex_joint" type="revolute">
    <origin xyz="0.197 0 0" rpy="0 0 0"/>
    <parent link="elbow_flex_link"/>
    <child link="wrist_flex_link"/>
    <axis xyz="0.1 1 0"/>
    <limit lower="-2.18" upper="2.18" effort="17" velocity="2.26"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="wrist_flex_link">
    <inertial>
      <origin xyz="0.06 0 0" rpy="0 1.5708 0"/>
      <mass value="1.1"/>
      <inertia ixx="1.876875e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.876875e-03" iyz="0.000000e+00" izz="1.113750e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/wrist_flex.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="gripper_axis" type="fixed">
    <origin xyz="0.166 0 0" rpy="0 0 0.1"/>
    <parent link="wrist_flex_link"/>
    <child link="gripper_link"/>
  </joint>
  <link name="gripper_link">
    <inertial>
      <origin xyz="-0.02 0 0" rpy="0 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="1.350000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="7.500000e-04" iyz="0.000000e+00" izz="1.560000e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/gripper.dae" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="l_finger_joint" type="revolute">
    <origin xyz="0.03 0.02 0" rpy="0 0 0"/>
    <parent link="gripper_link"/>
    <child link="l_finger_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.55" effort="5" velocity="1.0"/>
    <dynamics damping="0.05" friction="0.02"/>
  </joint>
  <link name="l_finger_link">
    <inertial>
      <origin xyz="0.03 0.005 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="4.166667e-06" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.666667e-05" iyz="0.000000e+00" izz="2.550000e-05"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/finger.stl" scale="1 1 1"/></geometry></visual>
  </link>
  <joint name="r_finger_joint" type="revolute">
    <origin xyz="0.03 -0.02 0" rpy="0 0 0"/>
    <parent link="gripper_link"/>
    <child link="r_finger_link"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.55" upper="0.0" effort="5" velocity="1.0"/>
    <dynamics damping="0.05" friction="0.02"/>
    <mimic joint="l_finger_joint" multiplier="-1.0" offset="0.02"/>
  </joint>
  <link name="r_finger_link">
    <inertial>
      <origin xyz="0.03 -0.005 0" rpy="0 0 0"/>
      <mass value="0.08"/>
      <inertia ixx="4.166667e-06" ixy="0.000000e+00" ixz="0.000000e+00" iyy="2.666667e-05" iyz="0.000000e+00" izz="2.550000e-05"/>
    </inertial>
    <visual><geometry><mesh filename="package://mobile_like_description/meshes/finger.stl" scale="1 1 1"/></geometry></visual>
  </link>
</robot>
