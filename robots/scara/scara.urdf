<?xml version="1.0"?>
<!--
  The two-link SCARA of Dehghan, Danesh & Sheikholeslam (2015), Section 5, eq. (35):
  two revolute joints about vertical (z) axes, l1 = l2 = 1 m, point masses
  m1 = 2.3 kg and m2 = 0.8 kg at the distal ends of the links, motion in the
  horizontal x-y plane (gravity along -z does no work).  The inertial elements
  are exact point masses (zero rotational inertia about the centre of mass);
  the visual geometry is primitives only and carries no mass.
-->
<robot name="scara">
  <material name="base_grey"><color rgba="0.35 0.37 0.40 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="tool_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 -0.15"/>
      <geometry><cylinder radius="0.12" length="0.3"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="q1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="10"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="1 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0.03"/>
      <geometry><box size="1.0 0.08 0.05"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><cylinder radius="0.07" length="0.09"/></geometry>
      <material name="joint_dark"/>
    </visual>
    <visual>
      <origin xyz="1 0 0.03"/>
      <geometry><sphere radius="0.075"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="q2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="500" velocity="10"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="1 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0.09"/>
      <geometry><box size="1.0 0.06 0.04"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.07"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><cylinder radius="0.03" length="0.14"/></geometry>
      <material name="tool_red"/>
    </visual>
  </link>
</robot>
