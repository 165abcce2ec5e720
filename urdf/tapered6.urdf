<?xml version="1.0" encoding="utf-8"?>
<robot name="tapered6">
  <link name="link_1">
    <inertial>
      <origin xyz="0.05 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.15" />
      <inertia ixx="0.0006" ixy="0.0" ixz="0.0" iyy="0.0006" iyz="0.0" izz="0.0006" />
    </inertial>
    <visual name="link_1_visual">
      <geometry>
        <box size="0.1 0.03 0.03" />
      </geometry>
      <origin xyz="0.05 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.06 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.2" />
      <inertia ixx="0.0009" ixy="0.0" ixz="0.0" iyy="0.0009" iyz="0.0" izz="0.0009" />
    </inertial>
    <visual name="link_2_visual">
      <geometry>
        <box size="0.12 0.03 0.03" />
      </geometry>
      <origin xyz="0.06 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.3" />
      <inertia ixx="0.0016" ixy="0.0" ixz="0.0" iyy="0.0016" iyz="0.0" izz="0.0016" />
    </inertial>
    <visual name="link_3_visual">
      <geometry>
        <box size="0.14 0.03 0.03" />
      </geometry>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.3" />
      <inertia ixx="0.0016" ixy="0.0" ixz="0.0" iyy="0.0016" iyz="0.0" izz="0.0016" />
    </inertial>
    <visual name="link_4_visual">
      <geometry>
        <box size="0.14 0.03 0.03" />
      </geometry>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.3" />
      <inertia ixx="0.0016" ixy="0.0" ixz="0.0" iyy="0.0016" iyz="0.0" izz="0.0016" />
    </inertial>
    <visual name="link_5_visual">
      <geometry>
        <box size="0.14 0.03 0.03" />
      </geometry>
      <origin xyz="0.07 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0.08 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.45" />
      <inertia ixx="0.0025" ixy="0.0" ixz="0.0" iyy="0.0025" iyz="0.0" izz="0.0025" />
    </inertial>
    <visual name="link_6_visual">
      <geometry>
        <box size="0.16 0.03 0.03" />
      </geometry>
      <origin xyz="0.08 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="head">
        <color rgba="0.85 0.35 0.1 1.0" />
      </material>
    </visual>
  </link>
  <joint name="joint_1" type="continuous">
    <parent link="link_1" />
    <child link="link_2" />
    <origin xyz="0.1 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_2" type="continuous">
    <parent link="link_2" />
    <child link="link_3" />
    <origin xyz="0.12 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_3" type="continuous">
    <parent link="link_3" />
    <child link="link_4" />
    <origin xyz="0.14 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_4" type="continuous">
    <parent link="link_4" />
    <child link="link_5" />
    <origin xyz="0.14 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_5" type="continuous">
    <parent link="link_5" />
    <child link="link_6" />
    <origin xyz="0.14 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <viscous_friction link="link_1" c_t="0.6" c_n="6.0" />
  <viscous_friction link="link_2" c_t="0.8" c_n="8.0" />
  <viscous_friction link="link_3" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_4" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_5" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_6" c_t="1.2" c_n="12.0" />
</robot>
