<?xml version="1.0"?>
<!--
  The paper's planar two-link arm (Section 4, eqs. (54)-(58)): two revolute joints about
  parallel z axes, l1 = l2 = 1 m, moving in the world x-y plane, tip frame "tip".

  Inertial parameters reproduce P = [2.90 0.76 0.87 3.04 0.87] exactly (docs/model.md):
    link 1: m1 = 2.60 kg, lc1 = 0.5 m, I1zz = 0.51 kg m^2 (about its centre of mass)
    link 2: m2 = 1.74 kg, lc2 = 0.5 m, I2zz = 0.325 kg m^2
    p1 = m1 lc1^2 + I1 + m2 l1^2 = 0.65 + 0.51 + 1.74 = 2.90
    p2 = m2 lc2^2 + I2           = 0.435 + 0.325    = 0.76
    p3 = m2 l1 lc2               = 0.87
    p4 = m1 lc1 + m2 l1          = 1.30 + 1.74      = 3.04
    p5 = m2 lc2                  = 0.87
  The tensors are diagonal, positive and satisfy the triangle inequality
  (Ixx + Iyy >= Izz and permutations): a link's mass spread along its length.

  A URDF carries no gravity. The paper's g = 9.8 m/s^2 acts along -y (in the plane of
  motion); the package sets it (scenario key `gravity`, default for this arm [0, -9.8, 0]).
-->
<robot name="planar_2r">
  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="link_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="link_orange"><color rgba="0.95 0.55 0.15 1"/></material>
  <material name="joint_dark"><color rgba="0.15 0.15 0.15 1"/></material>
  <material name="tip_red"><color rgba="0.85 0.10 0.10 1"/></material>

  <link name="base">
    <visual>
      <origin xyz="0 0 -0.06" rpy="0 0 0"/>
      <geometry><box size="0.25 0.25 0.04"/></geometry>
      <material name="base_grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="100000" velocity="100"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.51" iyz="0" izz="0.51"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="link_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.1"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.2832" upper="6.2832" effort="100000" velocity="100"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.74"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.325" iyz="0" izz="0.325"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0.0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="1.0"/></geometry>
      <material name="link_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.1"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tip">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.06"/></geometry>
      <material name="tip_red"/>
    </visual>
  </link>
</robot>
