<?xml version="1.0"?>
<!-- Vendor-style test file written for feasible-model's tests (not a vendor file):    -->
<!-- a 6-dof arm laid out like the published UR5e-type DH table (d1 0.1625, a2 -0.425,  -->
<!-- a3 -0.3922, d4 0.1333, d5 0.0997, d6 0.0996), with this project's own masses and    -->
<!-- inertias. Exercises: a rotated fixed base_link_inertia frame, continuous wrist     -->
<!-- joints, non-unit axes (normalised by the loader), inertial frames rotated by       -->
<!-- rpy="0 1.5708 0" as such files do for cylindrical links, tool0/flange frames, and   -->
<!-- package:// meshes that do not exist.                                               -->
<robot name="ur_like">
  <link name="base_link"/>
  <link name="base_link_inertia">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4"/>
      <inertia ixx="1.042500e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.042500e-02" iyz="0.000000e+00" izz="1.125000e-02"/>
    </inertial>
    <visual>
      <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
      <geometry><mesh filename="package://ur_like_description/meshes/visual/base.dae"/></geometry>
    </visual>
  </link>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin rpy="0 0 3.141592653589793" xyz="0 0 0"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 -0.0026 0" rpy="1.5708 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="1.026750e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.026750e-02" iyz="0.000000e+00" izz="6.660000e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://ur_like_description/meshes/visual/shoulder.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://ur_like_description/meshes/collision/shoulder.stl"/></geometry></collision>
  </link>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5708 0"/>
      <mass value="8.4"/>
      <inertia ixx="1.339975e-01" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.339975e-01" iyz="0.000000e+00" izz="1.512000e-02"/>
    </inertial>
    <visual><geometry><mesh filename="package://ur_like_description/meshes/visual/upperarm.dae"/></geometry></visual>
  </link>
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.196 0 0.007" rpy="0 1.5708 0"/>
      <mass value="2.3"/>
      <inertia ixx="3.061664e-02" ixy="0.000000e+00" ixz="0.000000e+00" iyy="3.061664e-02" iyz="0.000000e+00" izz="2.328750e-03"/>
    </inertial>
    <visual><geometry><mesh filename="package://ur_like_description/meshes/visual/forearm.dae"/></geometry></visual>
  </link>
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.0035 0" rpy="1.5708 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="1.920000e-03" ixy="1.379186e-21" ixz="0.000000e+00" iyy="1.920000e-03" iyz="0.000000e+00" izz="9.600000e-04"/>
    </inertial>
    <visual><geometry><mesh filename="package://ur_like_description/meshes/visual/wrist1.dae"/></geometry></visual>
  </link>
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.0035 0" rpy="-1.5708 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="1.920000e-03" ixy="0.000000e+00" ixz="0.000000e+00" iyy="1.920000e-03" iyz="0.000000e+00" izz="9.600000e-04"/>
    </inertial>
    <visual><geometry><mesh filename="package://ur_like_description/meshes/visual/wrist2.dae"/></geometry></visual>
  </link>
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.023" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="1.305291e-04" ixy="-4.532342e-07" ixz="4.494657e-06" iyy="1.305336e-04" iyz="-4.517224e-06" izz="1.748748e-04"/>
    </inertial>
    <visual><geometry><mesh filename="package://ur_like_description/meshes/visual/wrist3.dae"/></geometry></visual>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin rpy="0 0 0" xyz="0 0 0.1625"/>
    <axis xyz="0 0 1"/>
    <limit effort="150.0" lower="-6.283185307179586" upper="6.283185307179586" velocity="3.14"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin rpy="1.570796327 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 2"/>
    <limit effort="150.0" lower="-6.283185307179586" upper="6.283185307179586" velocity="3.14"/>
    <dynamics damping="0.5" friction="1.0"/>
  </joint>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin rpy="0 0 0" xyz="-0.425 0 0"/>
    <axis xyz="0 0 0.5"/>
    <limit effort="150.0" lower="-3.141592653589793" upper="3.141592653589793" velocity="3.14"/>
    <dynamics damping="0.4" friction="0.8"/>
  </joint>
  <joint name="wrist_1_joint" type="continuous">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin rpy="0 0 0" xyz="-0.3922 0 0.1333"/>
    <axis xyz="0 0 1"/>
    <limit effort="28.0" velocity="6.28"/>
    <dynamics damping="0.1" friction="0.3"/>
  </joint>
  <joint name="wrist_2_joint" type="continuous">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin rpy="1.570796327 0 0" xyz="0 -0.0997 -2.0448e-11"/>
    <axis xyz="0 0 -3"/>
    <limit effort="28.0" velocity="6.28"/>
    <dynamics damping="0.1" friction="0.3"/>
  </joint>
  <joint name="wrist_3_joint" type="continuous">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin rpy="1.570796326589793 3.141592653589793 3.141592653589793" xyz="0 0.0996 -2.0448e-11"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="flange"/>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin rpy="0 -1.5707963267948966 -1.5707963267948966" xyz="0 0 0"/>
  </joint>
  <link name="tool0"/>
  <joint name="flange-tool0" type="fixed">
    <origin rpy="1.5707963267948966 0 1.5707963267948966" xyz="0 0 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
</robot>
