<?xml version="1.0" ?>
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
<robot name="puma_linear_track">
  <material name="rail_grey">
    <color rgba="0.55 0.55 0.55 1.0"/>
  </material>
  <material name="carriage_blue">
    <color rgba="0.20 0.35 0.70 1.0"/>
  </material>
  <material name="column_grey">
    <color rgba="0.75 0.75 0.78 1.0"/>
  </material>
  <material name="upper_arm_orange">
    <color rgba="0.95 0.55 0.10 1.0"/>
  </material>
  <material name="forearm_yellow">
    <color rgba="0.95 0.80 0.15 1.0"/>
  </material>
  <material name="joint_dark">
    <color rgba="0.20 0.20 0.20 1.0"/>
  </material>
  <material name="ee_red">
    <color rgba="0.85 0.10 0.10 1.0"/>
  </material>
  <link name="world">
    <visual>
      <origin rpy="0 0 0" xyz="0.25 0 -0.125"/>
      <geometry>
        <box size="2.5 0.12 0.05"/>
      </geometry>
      <material name="rail_grey"/>
    </visual>
  </link>
  <joint name="track" type="prismatic">
    <parent link="world"/>
    <child link="carriage"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit effort="1000.0" lower="-1.0" upper="1.0" velocity="2.0"/>
  </joint>
  <!-- carriage frame = DH frame 0 (z up); the box hangs below it, top face at z = 0 -->
  <link name="carriage">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 -0.05"/>
      <mass value="21.0"/>
      <inertia ixx="0.175" ixy="0" ixz="0" iyy="0.2975" iyz="0" izz="0.4375"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 -0.05"/>
      <geometry>
        <box size="0.4 0.3 0.1"/>
      </geometry>
      <material name="carriage_blue"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="carriage"/>
    <child link="rot1"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="10.0" lower="-3.141592653589793" upper="3.141592653589793" velocity="5.71"/>
  </joint>
  <link name="rot1">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.2"/>
      <geometry>
        <cylinder length="0.4" radius="0.06"/>
      </geometry>
      <material name="column_grey"/>
    </visual>
  </link>
  <joint name="dh1" type="fixed">
    <parent link="rot1"/>
    <child link="link1"/>
    <origin rpy="1.5707963267948966 0 0" xyz="0.0 0 0.4"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin rpy="0 0 0" xyz="0 -0.2 0"/>
      <mass value="12.0"/>
      <inertia ixx="0.2" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="rot2"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="30.0" lower="-3.141592653589793" upper="3.141592653589793" velocity="6.41"/>
  </joint>
  <link name="rot2">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.16" radius="0.07"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="dh2" type="fixed">
    <parent link="rot2"/>
    <child link="link2"/>
    <origin rpy="0.0 0 0" xyz="0.5 0 0.0"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin rpy="0 0 0" xyz="-0.25 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.2" iyz="0" izz="0.2"/>
    </inertial>
    <!-- upper arm from the shoulder (x2 = -a2) to the elbow (origin of frame 2) -->
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="-0.25 0 0"/>
      <geometry>
        <cylinder length="0.5" radius="0.045"/>
      </geometry>
      <material name="upper_arm_orange"/>
    </visual>
  </link>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="rot3"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="6.67" lower="-3.141592653589793" upper="3.141592653589793" velocity="4.6"/>
  </joint>
  <link name="rot3">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.12" radius="0.06"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="dh3" type="fixed">
    <parent link="rot3"/>
    <child link="link3"/>
    <origin rpy="0.0 0 0" xyz="0.5 0 0.0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin rpy="0 0 0" xyz="-0.25 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
    <visual>
      <origin rpy="0 1.5707963267948966 0" xyz="-0.25 0 0"/>
      <geometry>
        <cylinder length="0.5" radius="0.035"/>
      </geometry>
      <material name="forearm_yellow"/>
    </visual>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link3"/>
    <child link="ee"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
  </joint>
  <link name="ee">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
