<?xml version="1.0" encoding="utf-8"?>
<robot name="transeth2008">
  <link name="link_1">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_1_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_2_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_3_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_4_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_5_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_6_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_7">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_7_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_8">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_8_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_9">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_9_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_10">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_10_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="body">
        <color rgba="0.15 0.55 0.25 1.0" />
      </material>
    </visual>
  </link>
  <link name="link_11">
    <inertial>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <mass value="0.682" />
      <inertia ixx="0.0013" ixy="0.0" ixz="0.0" iyy="0.0013" iyz="0.0" izz="0.0013" />
    </inertial>
    <visual name="link_11_visual">
      <geometry>
        <box size="0.122 0.0366 0.0366" />
      </geometry>
      <origin xyz="0.061 0.0 0.0" rpy="0.0 -0.0 0.0" />
      <material name="head">
        <color rgba="0.85 0.35 0.1 1.0" />
      </material>
    </visual>
  </link>
  <joint name="joint_1" type="continuous">
    <parent link="link_1" />
    <child link="link_2" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_2" type="continuous">
    <parent link="link_2" />
    <child link="link_3" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_3" type="continuous">
    <parent link="link_3" />
    <child link="link_4" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_4" type="continuous">
    <parent link="link_4" />
    <child link="link_5" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_5" type="continuous">
    <parent link="link_5" />
    <child link="link_6" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_6" type="continuous">
    <parent link="link_6" />
    <child link="link_7" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_7" type="continuous">
    <parent link="link_7" />
    <child link="link_8" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_8" type="continuous">
    <parent link="link_8" />
    <child link="link_9" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_9" type="continuous">
    <parent link="link_9" />
    <child link="link_10" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <joint name="joint_10" type="continuous">
    <parent link="link_10" />
    <child link="link_11" />
    <origin xyz="0.122 0.0 0.0" rpy="0.0 -0.0 0.0" />
    <axis xyz="0.0 0.0 1.0" />
  </joint>
  <viscous_friction link="link_1" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_2" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_3" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_4" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_5" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_6" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_7" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_8" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_9" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_10" c_t="1.0" c_n="10.0" />
  <viscous_friction link="link_11" c_t="1.0" c_n="10.0" />
</robot>
