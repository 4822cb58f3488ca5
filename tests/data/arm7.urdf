<?xml version="1.0"?>
<!-- An iiwa-like 7-joint arm (geometry and limits close to a KUKA LBR iiwa 14), written for
     tests/test_user_robots.py and the "bring your own robot" recipes of docs/scenario.md. -->
<robot name="arm7">
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="5.0"/><inertia ixx="0.03" iyy="0.03" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="a1" type="revolute">
    <parent link="base_link"/><child link="link_a1"/>
    <origin xyz="0 0 0.1575" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="320" velocity="1.483"/>
  </joint>
  <link name="link_a1">
    <inertial><origin xyz="0 0 0.10125"/><mass value="4.0"/><inertia ixx="0.017269" iyy="0.017269" izz="0.007200" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.10125"/><geometry><cylinder radius="0.06" length="0.2025"/></geometry></visual>
  </link>
  <joint name="a2" type="revolute">
    <parent link="link_a1"/><child link="link_a2"/>
    <origin xyz="0 0 0.2025" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="320" velocity="1.483"/>
  </joint>
  <link name="link_a2">
    <inertial><origin xyz="0 0 0.10225"/><mass value="4.0"/><inertia ixx="0.017540" iyy="0.017540" izz="0.007200" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.10225"/><geometry><cylinder radius="0.06" length="0.2045"/></geometry></visual>
  </link>
  <joint name="a3" type="revolute">
    <parent link="link_a2"/><child link="link_a3"/>
    <origin xyz="0 0 0.2045" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="176" velocity="1.745"/>
  </joint>
  <link name="link_a3">
    <inertial><origin xyz="0 0 0.10775"/><mass value="3.0"/><inertia ixx="0.014310" iyy="0.014310" izz="0.005400" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.10775"/><geometry><cylinder radius="0.06" length="0.2155"/></geometry></visual>
  </link>
  <joint name="a4" type="revolute">
    <parent link="link_a3"/><child link="link_a4"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-2.094" upper="2.094" effort="176" velocity="1.309"/>
  </joint>
  <link name="link_a4">
    <inertial><origin xyz="0 0 0.09225"/><mass value="2.7"/><inertia ixx="0.010089" iyy="0.010089" izz="0.004860" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.09225"/><geometry><cylinder radius="0.06" length="0.1845"/></geometry></visual>
  </link>
  <joint name="a5" type="revolute">
    <parent link="link_a4"/><child link="link_a5"/>
    <origin xyz="0 0 0.1845" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967" upper="2.967" effort="110" velocity="2.269"/>
  </joint>
  <link name="link_a5">
    <inertial><origin xyz="0 0 0.10775"/><mass value="1.7"/><inertia ixx="0.008109" iyy="0.008109" izz="0.003060" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.10775"/><geometry><cylinder radius="0.06" length="0.2155"/></geometry></visual>
  </link>
  <joint name="a6" type="revolute">
    <parent link="link_a5"/><child link="link_a6"/>
    <origin xyz="0 0 0.2155" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.094" upper="2.094" effort="40" velocity="2.356"/>
  </joint>
  <link name="link_a6">
    <inertial><origin xyz="0 0 0.04050"/><mass value="1.8"/><inertia ixx="0.002604" iyy="0.002604" izz="0.003240" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.04050"/><geometry><cylinder radius="0.06" length="0.081"/></geometry></visual>
  </link>
  <joint name="a7" type="revolute">
    <parent link="link_a6"/><child link="link_a7"/>
    <origin xyz="0 0 0.081" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.054" upper="3.054" effort="40" velocity="2.356"/>
  </joint>
  <link name="link_a7">
    <inertial><origin xyz="0 0 0.02250"/><mass value="0.3"/><inertia ixx="0.000321" iyy="0.000321" izz="0.000540" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0.02250"/><geometry><cylinder radius="0.06" length="0.045"/></geometry></visual>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link_a7"/><child link="tool"/>
    <origin xyz="0 0 0.045" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
