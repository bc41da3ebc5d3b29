<?xml version="1.0"?>
<!-- A planar two-link arm moving in the horizontal plane (both joints about z), written for springocp's
     two_link_sea_throw.yaml. Uniform rods: upper arm 0.5 m, 2.0 kg; forearm 0.4 m, 1.0 kg; the hand frame
     at the forearm's tip. Izz = m l^2 / 12 about each centre of mass; the other principal moments are
     small but positive so that the inertia is positive definite. Licence: BSD-3-Clause (springocp). -->
<robot name="two_link_planar">
  <link name="base_link"/>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0005" ixy="0" ixz="0" iyy="0.0416667" iyz="0" izz="0.0416667"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333" iyz="0" izz="0.0133333"/>
    </inertial>
  </link>
  <link name="hand"/>
  <joint name="shoulder" type="revolute">
    <parent link="base_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14159" upper="3.14159" effort="60" velocity="10"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="30" velocity="10"/>
  </joint>
  <joint name="hand_joint" type="fixed">
    <parent link="forearm"/>
    <child link="hand"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
  </joint>
</robot>
