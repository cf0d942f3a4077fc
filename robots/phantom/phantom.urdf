<?xml version="1.0"?>
<!--
  PHANToM Premium 1.5 haptic arm, as used in the experiment of Dehghan, Danesh &
  Sheikholeslam (2015), Section 4: joint 3 locked at 0, the two actuated joints are
  theta1 (turret, about the vertical) and theta2 (upper arm, elevation).

  World frame = the device frame of Cavusoglu, Feygin & Tendick (2002): x right,
  y up, z toward the user, origin at the tool point for q = 0.  The turret axis is the
  vertical line x = 0, z = -l1; the shoulder (theta2 and theta3 axes) is at
  (0, l2, -l1).  At q = 0 the upper arm points toward the user (+z) and the forearm
  hangs straight down (-y) to the tool.

  The closed parallelogram (upper arm be, forearm a, crank df, rod c) is written as an
  open tree of revolute joints; robot.toml's [coupling] maps (theta1, theta2) to them:
    theta1 = theta1, theta2 = theta2,
    elbow  = theta3 - theta2 = -theta2   (forearm a, relative to the upper arm),
    theta3 = 0                           (crank/drum df, locked),
    rod    = theta2 - theta3 = theta2    (rod c, relative to the crank).
  All these joints turn about -x, so a positive theta2 raises the arm
  (y_tool = l1 sin theta2), and about +y for theta1 (x_tool = l1 sin theta1 cos theta2).

  Lengths (m): l1 = 0.215, l2 = 0.170, l3 = 0.0325, l5 = -0.0368, l6 = 0.0527
  (Cavusoglu et al. 2002).  Masses (kg): the CAD-based set of mahilab/Phantom
  PhantomModel.hpp (ma = 0.02622, mc = 0.026146, mbe = 0.26784, mdf = 0.21542; turret
  0.36159), with the inertia tensors of Cavusoglu et al. 2002.  See robot.toml for
  every number's source.  URDF inertias are about the centre of mass:
    a, c: Cavusoglu's values are already about the centre;
    be:   pivot values minus mbe l5^2 on xx and yy (lever along z), COM at z = l5;
    df:   pivot values minus mdf l6^2 on xx and zz (lever along y), COM at y = -l6.
  Visual geometry is primitives only and carries no mass; parts of the parallelogram
  are drawn offset along x (the joint axes), which changes nothing in the kinematics.
-->
<robot name="phantom_premium_1_5">
  <material name="base_grey"><color rgba="0.30 0.31 0.33 1"/></material>
  <material name="turret_dark"><color rgba="0.15 0.15 0.17 1"/></material>
  <material name="arm_silver"><color rgba="0.78 0.79 0.81 1"/></material>
  <material name="drum_gold"><color rgba="0.80 0.62 0.25 1"/></material>
  <material name="rod_blue"><color rgba="0.25 0.45 0.75 1"/></material>
  <material name="stylus_cream"><color rgba="0.92 0.90 0.82 1"/></material>
  <material name="tool_red"><color rgba="0.85 0.15 0.15 1"/></material>

  <!-- Fixed base: its frame is the device (world) frame. -->
  <link name="base">
    <visual>
      <origin xyz="0 -0.14 -0.27"/>
      <geometry><box size="0.22 0.04 0.20"/></geometry>
      <material name="base_grey"/>
    </visual>
    <visual>
      <origin xyz="0 -0.06 -0.215"/>
      <geometry><cylinder radius="0.03" length="0.12"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <!-- theta1: turret about the vertical, frame at the shoulder (0, l2, -l1). -->
  <joint name="theta1" type="revolute">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0.17 -0.215" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="1.44" velocity="10"/>
  </joint>

  <link name="turret">
    <!-- Ibase_yy = 11.87e-4 (Cavusoglu).  Mass 0.36159 kg (mahilab "g" body) on the
         theta1 axis, and ixx = izz = Iyy/2 (a disc, no source): none of these three
         enter the dynamics, since the turret only turns about its own vertical axis. -->
    <inertial>
      <origin xyz="0 -0.12 0"/>
      <mass value="0.36159"/>
      <inertia ixx="5.935e-4" ixy="0" ixz="0" iyy="11.87e-4" iyz="0" izz="5.935e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.155 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.06" length="0.03"/></geometry>
      <material name="turret_dark"/>
    </visual>
    <visual>
      <origin xyz="0 -0.07 -0.055"/>
      <geometry><box size="0.11 0.14 0.025"/></geometry>
      <material name="turret_dark"/>
    </visual>
    <visual>
      <origin xyz="0.05 -0.03 -0.08" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.018" length="0.05"/></geometry>
      <material name="turret_dark"/>
    </visual>
    <visual>
      <origin xyz="-0.05 -0.03 -0.08" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.018" length="0.05"/></geometry>
      <material name="turret_dark"/>
    </visual>
  </link>

  <!-- theta2: upper arm + counterweight drum (body "be"), lever along +z. -->
  <joint name="theta2" type="revolute">
    <parent link="turret"/>
    <child link="upper_arm_be"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.9599" upper="1.1345" effort="1.44" velocity="10"/>
  </joint>

  <link name="upper_arm_be">
    <!-- mbe = 0.26784 (CAD), COM at z = l5 = -0.0368; pivot inertia 11.09e-4,
         10.06e-4, 0.591e-4 minus mbe l5^2 = 3.627196416e-4 on xx and yy. -->
    <inertial>
      <origin xyz="0 0 -0.0368"/>
      <mass value="0.26784"/>
      <inertia ixx="7.462803584e-4" ixy="0" ixz="0" iyy="6.432803584e-4" iyz="0"
               izz="0.591e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.1075"/>
      <geometry><cylinder radius="0.006" length="0.215"/></geometry>
      <material name="arm_silver"/>
    </visual>
    <visual>
      <origin xyz="0.028 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.05" length="0.006"/></geometry>
      <material name="drum_gold"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.0368" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.022" length="0.04"/></geometry>
      <material name="drum_gold"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.012" length="0.05"/></geometry>
      <material name="turret_dark"/>
    </visual>
  </link>

  <!-- elbow (passive): forearm "a", relative angle theta3 - theta2 = -theta2. -->
  <joint name="elbow" type="revolute">
    <parent link="upper_arm_be"/>
    <child link="forearm_a"/>
    <origin xyz="0 0 0.215" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-1.1345" upper="0.9599" effort="0" velocity="10"/>
  </joint>

  <link name="forearm_a">
    <!-- ma = 0.02622 (CAD); Cavusoglu's inertia about the centre; COM on the forearm
         axis, l2/2 below the elbow (a vertical offset: no effect with theta3 = 0). -->
    <inertial>
      <origin xyz="0 -0.085 0"/>
      <mass value="0.02622"/>
      <inertia ixx="0.4864e-4" ixy="0" ixz="0" iyy="0.001843e-4" iyz="0" izz="0.4864e-4"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.06875 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.005" length="0.2025"/></geometry>
      <material name="arm_silver"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.009" length="0.03"/></geometry>
      <material name="turret_dark"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="forearm_a"/>
    <child link="tool"/>
    <origin xyz="0 -0.17 0" rpy="0 0 0"/>
  </joint>

  <!-- Tool point (gimbal centre) and stylus, massless. -->
  <link name="tool">
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="0.009"/></geometry>
      <material name="tool_red"/>
    </visual>
    <visual>
      <origin xyz="0 -0.03 0.052" rpy="0.5236 0 0"/>
      <geometry><cylinder radius="0.005" length="0.12"/></geometry>
      <material name="stylus_cream"/>
    </visual>
  </link>

  <!-- theta3 (locked at 0): crank + joint-3 drum (body "df"), lever along y. -->
  <joint name="theta3" type="revolute">
    <parent link="turret"/>
    <child link="crank_df"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0" effort="1.44" velocity="10"/>
  </joint>

  <link name="crank_df">
    <!-- mdf = 0.21542 (CAD), COM at y = -l6 = -0.0527; pivot inertia 7.11e-4,
         0.629e-4, 6.246e-4 minus mdf l6^2 = 5.982838118e-4 on xx and zz. -->
    <inertial>
      <origin xyz="0 -0.0527 0"/>
      <mass value="0.21542"/>
      <inertia ixx="1.127161882e-4" ixy="0" ixz="0" iyy="0.629e-4" iyz="0"
               izz="0.263161882e-4"/>
    </inertial>
    <visual>
      <origin xyz="-0.018 0.01625 0"/>
      <geometry><box size="0.006 0.0445 0.01"/></geometry>
      <material name="rod_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.03 -0.0527 0" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.025" length="0.012"/></geometry>
      <material name="drum_gold"/>
    </visual>
    <visual>
      <origin xyz="-0.03 -0.026 0"/>
      <geometry><box size="0.012 0.052 0.012"/></geometry>
      <material name="drum_gold"/>
    </visual>
  </link>

  <!-- rod (passive): parallelogram rod "c" from the crank tip (0, l3, 0) to the top of
       the forearm, parallel to the upper arm; relative angle theta2 - theta3 = theta2. -->
  <joint name="rod" type="revolute">
    <parent link="crank_df"/>
    <child link="rod_c"/>
    <origin xyz="0 0.0325 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.9599" upper="1.1345" effort="0" velocity="10"/>
  </joint>

  <link name="rod_c">
    <!-- mc = 0.026146 (CAD), COM at mid-length l1/2; Cavusoglu's inertia about the centre. -->
    <inertial>
      <origin xyz="0 0 0.1075"/>
      <mass value="0.026146"/>
      <inertia ixx="0.959e-4" ixy="0" ixz="0" iyy="0.959e-4" iyz="0" izz="0.0051e-4"/>
    </inertial>
    <visual>
      <origin xyz="-0.018 0 0.1075"/>
      <geometry><cylinder radius="0.004" length="0.215"/></geometry>
      <material name="rod_blue"/>
    </visual>
    <visual>
      <origin xyz="-0.009 0 0.215" rpy="0 1.5708 0"/>
      <geometry><cylinder radius="0.004" length="0.022"/></geometry>
      <material name="rod_blue"/>
    </visual>
  </link>
</robot>
