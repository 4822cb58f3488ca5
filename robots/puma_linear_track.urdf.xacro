<?xml version="1.0"?>
<!--
  Three-joint Puma arm on a linear track (paper Table 2, Figure 11).

  puma_linear_track.urdf is generated from puma_linear_track.urdf.xacro with xacrodoc: edit the
  .urdf.xacro, then run
      /work/venv/bin/python tests/test_robots_urdf.py regenerate
  (tests/test_robots_urdf.py fails when the generated file is out of date).

  Chain: world -(track, prismatic along x)-> carriage = DH frame 0 (z up)
         -(jointI, revolute about z of DH frame I-1)-> rotI = DH frame I-1 turned by thetaI
         -(dhI, fixed: Tz(dI) Tx(aI) Rx(alphaI))-> linkI = DH frame I, I = 1, 2, 3
         -(ee_joint, fixed, identity)-> ee = origin of DH frame 3.
  So T(carriage -> linkI) is the standard DH product and the URDF joint angle equals the DH
  theta (zero where the DH angles are zero). The rotI links are massless; each linkI carries the
  Table 2 inertial exactly as tabled (centre of mass and centroidal inertia in DH frame I).
  Every modelling choice is listed in robots/README.md.
-->
<robot name="puma_linear_track" xmlns:xacro="http://www.ros.org/wiki/xacro">
  <!-- Table 2, standard DH [rad, m] -->
  <xacro:property name="alpha1" value="${pi / 2}"/>
  <xacro:property name="a1" value="0.0"/>
  <xacro:property name="d1" value="0.4"/>
  <xacro:property name="alpha2" value="0.0"/>
  <xacro:property name="a2" value="0.5"/>
  <xacro:property name="d2" value="0.0"/>
  <xacro:property name="alpha3" value="0.0"/>
  <xacro:property name="a3" value="0.5"/>
  <xacro:property name="d3" value="0.0"/>
  <!-- motor data (paper, Puma text): stall torque [N m], no-load speed [rad/s] -->
  <xacro:property name="tau_s1" value="10.0"/>
  <xacro:property name="tau_s2" value="30.0"/>
  <xacro:property name="tau_s3" value="6.67"/>
  <xacro:property name="w_nl1" value="5.71"/>
  <xacro:property name="w_nl2" value="6.41"/>
  <xacro:property name="w_nl3" value="4.6"/>
  <!-- base: 21 kg (paper); its inertia is not given: solid box 0.4 x 0.3 x 0.1 m below frame 0 -->
  <xacro:property name="m_carriage" value="21.0"/>
  <xacro:property name="carriage_x" value="0.4"/>
  <xacro:property name="carriage_y" value="0.3"/>
  <xacro:property name="carriage_z" value="0.1"/>
  <!-- track data: none in the paper (the base is prescribed); chosen, see README -->
  <xacro:property name="track_effort" value="1000.0"/>
  <xacro:property name="track_velocity" value="2.0"/>
  <xacro:property name="track_lower" value="-1.0"/>
  <xacro:property name="track_upper" value="1.0"/>

  <material name="rail_grey"><color rgba="0.55 0.55 0.55 1.0"/></material>
  <material name="carriage_blue"><color rgba="0.20 0.35 0.70 1.0"/></material>
  <material name="column_grey"><color rgba="0.75 0.75 0.78 1.0"/></material>
  <material name="upper_arm_orange"><color rgba="0.95 0.55 0.10 1.0"/></material>
  <material name="forearm_yellow"><color rgba="0.95 0.80 0.15 1.0"/></material>
  <material name="joint_dark"><color rgba="0.20 0.20 0.20 1.0"/></material>
  <material name="ee_red"><color rgba="0.85 0.10 0.10 1.0"/></material>

  <link name="world">
    <visual>
      <origin xyz="0.25 0 ${-carriage_z - 0.025}" rpy="0 0 0"/>
      <geometry><box size="2.5 0.12 0.05"/></geometry>
      <material name="rail_grey"/>
    </visual>
  </link>

  <joint name="track" type="prismatic">
    <parent link="world"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="${track_lower}" upper="${track_upper}" effort="${track_effort}"
           velocity="${track_velocity}"/>
  </joint>
  <!-- carriage frame = DH frame 0 (z up); the box hangs below it, top face at z = 0 -->
  <link name="carriage">
    <inertial>
      <origin xyz="0 0 ${-carriage_z / 2}" rpy="0 0 0"/>
      <mass value="${m_carriage}"/>
      <inertia ixx="${round(m_carriage * (carriage_y**2 + carriage_z**2) / 12, 12)}" ixy="0" ixz="0"
               iyy="${round(m_carriage * (carriage_x**2 + carriage_z**2) / 12, 12)}" iyz="0"
               izz="${round(m_carriage * (carriage_x**2 + carriage_y**2) / 12, 12)}"/>
    </inertial>
    <visual>
      <origin xyz="0 0 ${-carriage_z / 2}" rpy="0 0 0"/>
      <geometry><box size="${carriage_x} ${carriage_y} ${carriage_z}"/></geometry>
      <material name="carriage_blue"/>
    </visual>
  </link>

  <!-- joint i about z of DH frame i-1, then the fixed DH offset Tz(d) Tx(a) Rx(alpha) -->
  <xacro:macro name="dh_joint" params="i parent alpha a d effort velocity *rot_visuals">
    <joint name="joint${i}" type="revolute">
      <parent link="${parent}"/>
      <child link="rot${i}"/>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <axis xyz="0 0 1"/>
      <limit lower="${-pi}" upper="${pi}" effort="${effort}" velocity="${velocity}"/>
    </joint>
    <link name="rot${i}">
      <xacro:insert_block name="rot_visuals"/>
    </link>
    <joint name="dh${i}" type="fixed">
      <parent link="rot${i}"/>
      <child link="link${i}"/>
      <origin xyz="${a} 0 ${d}" rpy="${alpha} 0 0"/>
    </joint>
  </xacro:macro>

  <xacro:dh_joint i="1" parent="carriage" alpha="${alpha1}" a="${a1}" d="${d1}"
                  effort="${tau_s1}" velocity="${w_nl1}">
    <visual>
      <origin xyz="0 0 ${d1 / 2}" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="${d1}"/></geometry>
      <material name="column_grey"/>
    </visual>
  </xacro:dh_joint>
  <link name="link1">
    <inertial>
      <origin xyz="0 -0.2 0" rpy="0 0 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0"/>
    </inertial>
  </link>

  <xacro:dh_joint i="2" parent="link1" alpha="${alpha2}" a="${a2}" d="${d2}"
                  effort="${tau_s2}" velocity="${w_nl2}">
    <!-- shoulder hub along z1 = joint 2 axis -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.16"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </xacro:dh_joint>
  <link name="link2">
    <inertial>
      <origin xyz="-0.25 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
    <!-- upper arm from the shoulder (x2 = -a2) to the elbow (origin of frame 2) -->
    <visual>
      <origin xyz="${-a2 / 2} 0 0" rpy="0 ${pi / 2} 0"/>
      <geometry><cylinder radius="0.045" length="${a2}"/></geometry>
      <material name="upper_arm_orange"/>
    </visual>
  </link>

  <xacro:dh_joint i="3" parent="link2" alpha="${alpha3}" a="${a3}" d="${d3}"
                  effort="${tau_s3}" velocity="${w_nl3}">
    <!-- elbow hub along z2 = joint 3 axis -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <material name="joint_dark"/>
    </visual>
  </xacro:dh_joint>
  <link name="link3">
    <inertial>
      <origin xyz="-0.25 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
    <visual>
      <origin xyz="${-a3 / 2} 0 0" rpy="0 ${pi / 2} 0"/>
      <geometry><cylinder radius="0.035" length="${a3}"/></geometry>
      <material name="forearm_yellow"/>
    </visual>
  </link>

  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
