<?xml version="1.0"?>
<!--
  UR5e arm for handover_drake, written for this project.

  Frame and joint names follow ROS ur_description (base_link, base, tool0,
  shoulder_pan_joint ... wrist_3_joint) and its joint origins; the kinematics
  are exactly the published UR5e DH table (d1 0.1625, a2 -0.425, a3 -0.3922,
  d4 0.1333, d5 0.0997, d6 0.0996), expressed in the `base` frame as UR's
  controller does (`base` is `base_link` turned by pi about z).
  Masses are UR's published link masses; inertias are solid-cylinder
  approximations about UR's published centres of mass. Limits: position
  +-2 pi (elbow +-pi), velocity pi rad/s, effort 150 Nm (shoulder, elbow) and
  28 Nm (wrists). Each actuator carries a reflected rotor inertia of
  0.1 kg m^2 (rotor inertia times gear ratio squared), which real harmonic
  drives have and which keeps an explicit joint PD at 1 ms stable.
  Collision geometry is capsules; visuals are simple cylinders. The links of
  the arm do not collide with each other (filter group `ur5e_arm`).
-->
<robot name="ur5e" xmlns:drake="http://drake.mit.edu">
  <material name="ur_grey"><color rgba="0.72 0.74 0.76 1"/></material>
  <material name="ur_blue"><color rgba="0.35 0.55 0.75 1"/></material>
  <material name="ur_black"><color rgba="0.12 0.12 0.12 1"/></material>

  <link name="base_link"/>
  <link name="base_link_inertia">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0089583" ixy="0" ixz="0" iyy="0.0089583" iyz="0" izz="0.01125"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.09"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <geometry><cylinder radius="0.075" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.761"/>
      <inertia ixx="0.010437" ixy="0" ixz="0" iyy="0.010437" iyz="0" izz="0.0067698"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.13"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><capsule radius="0.06" length="0.01"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1625" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0 0.138" rpy="0 0 0"/>
      <mass value="8.058"/>
      <inertia ixx="0.011749" ixy="0" ixz="0" iyy="0.12716" iyz="0" izz="0.12716"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.138" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.054" length="0.425"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.425 0 0.075" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.13"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="-0.2125 0 0.138" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.056" length="0.425"/></geometry>
    </collision>
  </link>
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.2422 0 0.0265" rpy="0 0 0"/>
      <mass value="2.846"/>
      <inertia ixx="0.0028816" ixy="0" ixz="0" iyy="0.037885" iyz="0" izz="0.037885"/>
    </inertial>
    <visual>
      <origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.042" length="0.3922"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="-0.3922 0 0.07" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.125"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="-0.1961 0 0.007" rpy="0 1.5707963267948966 0"/>
      <geometry><capsule radius="0.045" length="0.3922"/></geometry>
    </collision>
  </link>
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="150.0" velocity="3.141592653589793"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.37"/>
      <inertia ixx="0.002192" ixy="0" ixz="0" iyy="0.001096" iyz="0" izz="0.002192"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.1"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 -0.05 0" rpy="1.5707963267948966 0 0"/>
      <geometry><capsule radius="0.042" length="0.06"/></geometry>
    </collision>
  </link>
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.3922 0 0.1333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00208" ixy="0" ixz="0" iyy="0.00104" iyz="0" izz="0.00208"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.042" length="0.09"/></geometry>
      <material name="ur_grey"/>
    </visual>
    <visual>
      <origin xyz="0 0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.09"/></geometry>
      <material name="ur_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0.045 0" rpy="1.5707963267948966 0 0"/>
      <geometry><capsule radius="0.04" length="0.05"/></geometry>
    </collision>
  </link>
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.0997 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.00018991" ixy="0" ixz="0" iyy="0.00018991" iyz="0" izz="0.00025664"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0375" length="0.04"/></geometry>
      <material name="ur_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><capsule radius="0.0375" length="0.01"/></geometry>
    </collision>
  </link>
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0996 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <dynamics damping="0" friction="0"/>
  </joint>

  <link name="base"/>
  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>
  <link name="flange"/>
  <joint name="wrist_3-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>
  <link name="tool0"/>
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
  </joint>

  <transmission name="shoulder_pan_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_pan_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="shoulder_pan_motor"><drake:rotor_inertia value="0.1"/><drake:gear_ratio value="1.0"/></actuator>
  </transmission>
  <transmission name="shoulder_lift_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="shoulder_lift_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="shoulder_lift_motor"><drake:rotor_inertia value="0.1"/><drake:gear_ratio value="1.0"/></actuator>
  </transmission>
  <transmission name="elbow_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="elbow_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="elbow_motor"><drake:rotor_inertia value="0.1"/><drake:gear_ratio value="1.0"/></actuator>
  </transmission>
  <transmission name="wrist_1_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_1_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="wrist_1_motor"><drake:rotor_inertia value="0.1"/><drake:gear_ratio value="1.0"/></actuator>
  </transmission>
  <transmission name="wrist_2_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_2_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="wrist_2_motor"><drake:rotor_inertia value="0.1"/><drake:gear_ratio value="1.0"/></actuator>
  </transmission>
  <transmission name="wrist_3_trans">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="wrist_3_joint"><hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface></joint>
    <actuator name="wrist_3_motor"><drake:rotor_inertia value="0.1"/><drake:gear_ratio value="1.0"/></actuator>
  </transmission>

  <drake:collision_filter_group name="ur5e_arm">
    <drake:member link="base_link_inertia"/>
    <drake:member link="shoulder_link"/>
    <drake:member link="upper_arm_link"/>
    <drake:member link="forearm_link"/>
    <drake:member link="wrist_1_link"/>
    <drake:member link="wrist_2_link"/>
    <drake:member link="wrist_3_link"/>
    <drake:ignored_collision_filter_group name="ur5e_arm"/>
  </drake:collision_filter_group>
</robot>
