<?xml version="1.0" ?>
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
<robot name="planar_mobile_manipulator">
  <material name="base_grey">
    <color rgba="0.45 0.50 0.58 1.0"/>
  </material>
  <material name="wheel_black">
    <color rgba="0.08 0.08 0.08 1.0"/>
  </material>
  <material name="link1_orange">
    <color rgba="0.95 0.55 0.10 1.0"/>
  </material>
  <material name="link2_blue">
    <color rgba="0.20 0.45 0.85 1.0"/>
  </material>
  <material name="joint_dark">
    <color rgba="0.20 0.20 0.20 1.0"/>
  </material>
  <material name="ee_red">
    <color rgba="0.85 0.10 0.10 1.0"/>
  </material>
  <!-- base body (the wheels are separate links on fixed joints) -->
  <link name="base_link">
    <inertial>
      <origin rpy="0 0 0" xyz="0.0 0 0"/>
      <mass value="94.0"/>
      <!-- Table 1: diag(0, 0, 6.609); Ixx = Iyy = 0 kept as tabled (no work in the plane) -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="6.609"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="-0.2 0 -0.15"/>
      <geometry>
        <box size="0.9 0.26 0.20"/>
      </geometry>
      <material name="base_grey"/>
    </visual>
    <!-- front caster, visual only (no mass, no constraint) -->
    <visual>
      <origin rpy="0 0 0" xyz="0.15 0 -0.26"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
      <material name="wheel_black"/>
    </visual>
    <!-- mast from the base top to the arm plane, at F -->
    <visual>
      <origin rpy="0 0 0" xyz="0 0 -0.025"/>
      <geometry>
        <cylinder length="0.05" radius="0.04"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="wheel_left_joint" type="fixed">
    <parent link="base_link"/>
    <child link="wheel_left"/>
    <origin rpy="0 0 0" xyz="-0.4 0.171 -0.225"/>
  </joint>
  <!-- wheel frame: x forward, y along the axle, z up (as Table 1 is read) -->
  <link name="wheel_left">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.131" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.131"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.04" radius="0.075"/>
      </geometry>
      <material name="wheel_black"/>
    </visual>
  </link>
  <joint name="wheel_right_joint" type="fixed">
    <parent link="base_link"/>
    <child link="wheel_right"/>
    <origin rpy="0 0 0" xyz="-0.4 -0.171 -0.225"/>
  </joint>
  <!-- wheel frame: x forward, y along the axle, z up (as Table 1 is read) -->
  <link name="wheel_right">
    <inertial>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.131" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.131"/>
    </inertial>
    <visual>
      <origin rpy="1.5707963267948966 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.04" radius="0.075"/>
      </geometry>
      <material name="wheel_black"/>
    </visual>
  </link>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin rpy="0 0 0" xyz="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="34.67" lower="-9.42477796076938" upper="9.42477796076938" velocity="5.37"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin rpy="0 0 0" xyz="0.25 0 0"/>
      <mass value="5.0"/>
      <!-- thin rod along x: Ixx = 0, Iyy = Izz (Ixx, Iyy do no work in the plane) -->
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.1035" iyz="0" izz="0.1035"/>
    </inertial>
    <visual>
      <origin rpy="0 0 0" xyz="0.25 0 0"/>
      <geometry>
        <box size="0.5 0.05 0.04"/>
      </geometry>
      <material name="link1_orange"/>
    </visual>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0"/>
      <geometry>
        <cylinder length="0.06" radius="0.035"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin rpy="0 0 0" xyz="0.5 0 0"/>
    <axis xyz="0 0 1"/>
    <limit effort="12.21" lower="-3.141592653589793" upper="3.141592653589793" velocity="5.09"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin rpy="0 0 0" xyz="0.25 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.0625" iyz="0" izz="0.0625"/>
    </inertial>
    <!-- drawn 0.045 m above the arm plane so that the links do not overlap (visual only) -->
    <visual>
      <origin rpy="0 0 0" xyz="0.25 0 0.045"/>
      <geometry>
        <box size="0.5 0.04 0.03"/>
      </geometry>
      <material name="link2_blue"/>
    </visual>
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.02"/>
      <geometry>
        <cylinder length="0.08" radius="0.03"/>
      </geometry>
      <material name="joint_dark"/>
    </visual>
  </link>
  <joint name="ee_joint" type="fixed">
    <parent link="link2"/>
    <child link="ee"/>
    <origin rpy="0 0 0" xyz="0.5 0 0"/>
  </joint>
  <link name="ee">
    <visual>
      <origin rpy="0 0 0" xyz="0 0 0.045"/>
      <geometry>
        <sphere radius="0.03"/>
      </geometry>
      <material name="ee_red"/>
    </visual>
  </link>
</robot>
