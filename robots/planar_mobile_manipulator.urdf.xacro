<?xml version="1.0"?>
<!--
  Planar mobile manipulator of the paper (Table 1, Figure 4): a differential-drive base with a
  two-link arm turning about the vertical axis.

  planar_mobile_manipulator.urdf (inertia_reading:=centroidal) and
  planar_mobile_manipulator_joint_inertia.urdf (inertia_reading:=joint) are generated from
  planar_mobile_manipulator.urdf.xacro with xacrodoc: edit the .urdf.xacro, then run
      /work/venv/bin/python tests/test_robots_urdf.py regenerate
  (tests/test_robots_urdf.py fails when a generated file is out of date).

  Frames: base_link origin = arm mount point F, x forward, z up. The loader adds a planar root
  joint (pinocchio.JointModelPlanar) above base_link, so this file has no joint above it.
  The arm moves in the plane z = 0 of base_link; the floor is at z = -floor_depth.
  Every modelling choice is listed in robots/README.md.

  Argument inertia_reading:
    centroidal (default): I1, I2 of Table 1 are centroidal (URDF <inertial> convention).
    joint: I1 = 0.416 = m1 L1^2/3 is read as about joint 1 and converted to centroidal,
           I1c = I1 - m1 Lc1^2 = 0.1035 kg m^2. I2 keeps the centroidal reading, because
           I2 - m2 Lc2^2 = 0.0625 - 0.1875 < 0 is impossible.
-->
<robot name="planar_mobile_manipulator" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <xacro:arg name="inertia_reading" default="centroidal"/>
  <xacro:property name="inertia_reading" value="$(arg inertia_reading)"/>

  <!-- Table 1 [m, kg, kg m^2] -->
  <xacro:property name="L0" value="0.4"/>
  <xacro:property name="b" value="0.171"/>
  <xacro:property name="r_wheel" value="0.075"/>
  <xacro:property name="m_base" value="94.0"/>
  <xacro:property name="izz_base" value="6.609"/>
  <xacro:property name="m_wheel" value="5.0"/>
  <xacro:property name="ixx_wheel" value="0.131"/>
  <xacro:property name="iyy_wheel" value="0.01"/>
  <xacro:property name="izz_wheel" value="0.131"/>
  <xacro:property name="L1" value="0.5"/>
  <xacro:property name="L2" value="0.5"/>
  <xacro:property name="Lc1" value="0.25"/>
  <xacro:property name="Lc2" value="0.25"/>
  <xacro:property name="m1" value="5.0"/>
  <xacro:property name="m2" value="3.0"/>
  <xacro:property name="I1_table" value="0.416"/>
  <xacro:property name="I2_table" value="0.0625"/>
  <!-- motor data (paper, Simulation Conditions): stall torque [N m], no-load speed [rad/s] -->
  <xacro:property name="tau_s1" value="34.67"/>
  <xacro:property name="tau_s2" value="12.21"/>
  <xacro:property name="w_nl1" value="5.37"/>
  <xacro:property name="w_nl2" value="5.09"/>

  <!-- Choices (robots/README.md) -->
  <!-- base body centre of mass: at F (the paper does not say) -->
  <xacro:property name="base_com_x" value="0.0"/>
  <!-- centroidal link inertia [kg m^2] under the chosen reading -->
  <xacro:if value="${inertia_reading == 'centroidal'}">
    <xacro:property name="I1c" value="${I1_table}"/>
  </xacro:if>
  <xacro:if value="${inertia_reading == 'joint'}">
    <xacro:property name="I1c" value="${round(I1_table - m1 * Lc1**2, 12)}"/>
  </xacro:if>
  <xacro:unless value="${inertia_reading in ('centroidal', 'joint')}">
    <error message="${xacro.fatal('inertia_reading must be centroidal or joint, found ' + inertia_reading)}"/>
  </xacro:unless>
  <xacro:property name="I2c" value="${I2_table}"/>
  <!-- joint position limits [rad]: joint1 = the paper's state box |theta1| <= 3 pi;
       joint2 = -pi..pi (the paper's 0.1..3 rad is the Galerkin domain, not a stop) -->
  <xacro:property name="q1_max" value="${3 * pi}"/>
  <xacro:property name="q2_max" value="${pi}"/>
  <!-- visual-only sizes [m] -->
  <xacro:property name="floor_depth" value="0.30"/>
  <xacro:property name="wheel_width" value="0.04"/>

  <material name="base_grey"><color rgba="0.45 0.50 0.58 1.0"/></material>
  <material name="wheel_black"><color rgba="0.08 0.08 0.08 1.0"/></material>
  <material name="link1_orange"><color rgba="0.95 0.55 0.10 1.0"/></material>
  <material name="link2_blue"><color rgba="0.20 0.45 0.85 1.0"/></material>
  <material name="joint_dark"><color rgba="0.20 0.20 0.20 1.0"/></material>
  <material name="ee_red"><color rgba="0.85 0.10 0.10 1.0"/></material>

  <!-- base body (the wheels are separate links on fixed joints) -->
  <link name="base_link">
    <inertial>
      <origin xyz="${base_com_x} 0 0" rpy="0 0 0"/>
      <mass value="${m_base}"/>
      <!-- Table 1: diag(0, 0, 6.609); Ixx = Iyy = 0 kept as tabled (no work in the plane) -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="${izz_base}"/>
    </inertial>
    <visual>
      <origin xyz="${-L0 / 2} 0 -0.15" rpy="0 0 0"/>
      <geometry><box size="0.9 0.26 0.20"/></geometry>
      <material name="base_grey"/>
    </visual>
    <!-- front caster, visual only (no mass, no constraint) -->
    <visual>
      <origin xyz="0.15 0 ${-floor_depth + 0.04}" rpy="0 0 0"/>
      <geometry><sphere radius="0.04"/></geometry>
      <material name="wheel_black"/>
    </visual>
    <!-- mast from the base top to the arm plane, at F -->
    <visual>
      <origin xyz="0 0 -0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.05"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <xacro:macro name="wheel" params="side y">
    <joint name="wheel_${side}_joint" type="fixed">
      <parent link="base_link"/>
      <child link="wheel_${side}"/>
      <origin xyz="${-L0} ${y} ${round(-floor_depth + r_wheel, 12)}" rpy="0 0 0"/>
    </joint>
    <!-- wheel frame: x forward, y along the axle, z up (as Table 1 is read) -->
    <link name="wheel_${side}">
      <inertial>
        <origin xyz="0 0 0" rpy="0 0 0"/>
        <mass value="${m_wheel}"/>
        <inertia ixx="${ixx_wheel}" ixy="0" ixz="0" iyy="${iyy_wheel}" iyz="0" izz="${izz_wheel}"/>
      </inertial>
      <visual>
        <origin xyz="0 0 0" rpy="${pi / 2} 0 0"/>
        <geometry><cylinder radius="${r_wheel}" length="${wheel_width}"/></geometry>
        <material name="wheel_black"/>
      </visual>
    </link>
  </xacro:macro>
  <xacro:wheel side="left" y="${b}"/>
  <xacro:wheel side="right" y="${-b}"/>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="${-q1_max}" upper="${q1_max}" effort="${tau_s1}" velocity="${w_nl1}"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="${Lc1} 0 0" rpy="0 0 0"/>
      <mass value="${m1}"/>
      <!-- thin rod along x: Ixx = 0, Iyy = Izz (Ixx, Iyy do no work in the plane) -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="${I1c}" iyz="0" izz="${I1c}"/>
    </inertial>
    <visual>
      <origin xyz="${L1 / 2} 0 0" rpy="0 0 0"/>
      <geometry><box size="${L1} 0.05 0.04"/></geometry>
      <material name="link1_orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.035" length="0.06"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="${L1} 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="${-q2_max}" upper="${q2_max}" effort="${tau_s2}" velocity="${w_nl2}"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="${Lc2} 0 0" rpy="0 0 0"/>
      <mass value="${m2}"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="${I2c}" iyz="0" izz="${I2c}"/>
    </inertial>
    <!-- drawn 0.045 m above the arm plane so that the links do not overlap (visual only) -->
    <visual>
      <origin xyz="${L2 / 2} 0 0.045" rpy="0 0 0"/>
      <geometry><box size="${L2} 0.04 0.03"/></geometry>
      <material name="link2_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <geometry><cylinder radius="0.03" length="0.08"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </link>

  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="ee"/>
    <origin xyz="${L2} 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee">
    <visual>
      <origin xyz="0 0 0.045" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
