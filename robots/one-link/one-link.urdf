<?xml version="1.0"?>
<!--
  A one-link arm turning about a vertical (z) axis in the horizontal x-y plane: the
  bridge lesson's one degree of freedom (lessons/00-virtual-spring).  The link lies
  along x at q = 0 and carries a point mass m = 1 kg at its tip, the tool, at radius
  r = 0.5 m (zero rotational inertia about the mass's centre; the visual geometry is
  primitives only and carries no mass).  So

      I = m r² = 0.25 kg·m²,   p_y = r sin q,   J = ∂p_y/∂q = r cos q,
      m_task = (J I⁻¹ Jᵀ)⁻¹ = I / (r² cos² q) = m / cos² q  (= m at q = 0),

  i.e. near q = 0 the tool is a mass of 1 kg on the line y (the task axis).  Gravity
  along −z does no work.
-->
<robot name="one-link">
  <material name="base_grey"><color rgba="0.35 0.37 0.40 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="tool_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 -0.1"/>
      <geometry><cylinder radius="0.08" length="0.2"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="q1" type="revolute">
    <parent link="base"/>
    <child link="link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="100" velocity="10"/>
  </joint>

  <link name="link">
    <inertial>
      <origin xyz="0.5 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.25 0 0.03"/>
      <geometry><box size="0.5 0.05 0.04"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.03"/>
      <geometry><cylinder radius="0.05" length="0.07"/></geometry>
      <material name="joint_dark"/>
    </visual>
    <visual>
      <origin xyz="0.5 0 0.03"/>
      <geometry><sphere radius="0.05"/></geometry>
      <material name="link_blue"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link"/>
    <child link="tool"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <visual>
      <origin xyz="0 0 0.04"/>
      <geometry><cylinder radius="0.02" length="0.12"/></geometry>
      <material name="tool_red"/>
    </visual>
  </link>
</robot>
