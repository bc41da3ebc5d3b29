<?xml version="1.0"?>
<!-- Hand-written test robot (springocp): continuous joints about aligned and unaligned axes, mixed with
     revolute, prismatic and fixed joints, a branch, and non-diagonal link inertias. -->
<robot name="continuous_arm">
  <link name="world"/>
  <link name="base">
    <inertial><origin xyz="0 0 0.05"/><mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/></inertial>
  </link>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="base"/><origin xyz="0.1 -0.2 0.3" rpy="0.1 0 0.2"/>
  </joint>
  <link name="link1">
    <inertial><origin xyz="0.02 0.01 0.15" rpy="0.1 0.2 0.3"/><mass value="2.0"/>
      <inertia ixx="0.05" ixy="0.004" ixz="-0.003" iyy="0.06" iyz="0.002" izz="0.02"/></inertial>
  </link>
  <joint name="spin" type="continuous">
    <parent link="base"/><child link="link1"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit effort="40" velocity="3.0"/>
  </joint>
  <link name="link2">
    <inertial><origin xyz="0.2 0.0 0.03"/><mass value="1.5"/>
      <inertia ixx="0.01" ixy="-0.002" ixz="0.001" iyy="0.04" iyz="0.0" izz="0.045"/></inertial>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="link1"/><child link="link2"/><origin xyz="0.0 0.05 0.3" rpy="0.3 -0.2 0.1"/>
    <axis xyz="0 1 0"/><limit lower="-2.0" upper="2.5" effort="30" velocity="2.5"/>
  </joint>
  <link name="link3">
    <inertial><origin xyz="0.1 0.02 -0.01" rpy="-0.2 0.1 0.4"/><mass value="1.0"/>
      <inertia ixx="0.004" ixy="0.0005" ixz="0.0002" iyy="0.012" iyz="-0.0004" izz="0.011"/></inertial>
  </link>
  <joint name="elbow" type="continuous">
    <parent link="link2"/><child link="link3"/><origin xyz="0.4 0.0 0.0" rpy="0.0 0.2 -0.3"/>
    <axis xyz="0.3 -0.5 0.8"/><limit effort="20" velocity="4.0"/>
  </joint>
  <link name="link4">
    <inertial><origin xyz="0.0 0.0 0.05"/><mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.0005"/></inertial>
  </link>
  <joint name="slide" type="prismatic">
    <parent link="link3"/><child link="link4"/><origin xyz="0.25 0.0 0.0"/>
    <axis xyz="0 0.6 -0.8"/><limit lower="-0.1" upper="0.2" effort="100" velocity="0.5"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_mount" type="fixed">
    <parent link="link4"/><child link="tool"/><origin xyz="0.02 0.03 0.1" rpy="0.1 0.2 0.3"/>
  </joint>
  <link name="side_link">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0" iyy="0.0006" iyz="0" izz="0.0006"/></inertial>
  </link>
  <joint name="side_wheel" type="continuous">
    <parent link="link2"/><child link="side_link"/><origin xyz="0.1 -0.1 0.05" rpy="0.5 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
</robot>
