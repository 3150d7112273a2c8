<?xml version="1.0"?>
<!-- A four-joint serial revolute arm that no DH table describes: joint frames turned about
     all three axes (roll-pitch-yaw), axes not along z (one is a unit vector off every
     coordinate axis), a joint origin off the common normal, full (non-diagonal) inertias,
     and a tool frame offset and turned.  Used by tests/test_urdf_robot.py (docs/robots.md). -->
<robot name="skew_arm">
  <link name="base"/>
  <link name="upper">
    <inertial>
      <origin xyz="0.02 -0.01 0.15" rpy="0.1 -0.2 0.3"/>
      <mass value="8.0"/>
      <inertia ixx="0.12" ixy="0.004" ixz="-0.006" iyy="0.10" iyz="0.003" izz="0.05"/>
    </inertial>
  </link>
  <link name="arm">
    <inertial>
      <origin xyz="0.20 0.03 -0.02" rpy="0 0.4 0"/>
      <mass value="6.0"/>
      <inertia ixx="0.02" ixy="-0.002" ixz="0.001" iyy="0.09" iyz="0.0" izz="0.09"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.15 -0.02 0.01" rpy="-0.3 0 0.2"/>
      <mass value="3.5"/>
      <inertia ixx="0.01" ixy="0.001" ixz="0.0005" iyy="0.04" iyz="-0.001" izz="0.04"/>
    </inertial>
  </link>
  <link name="wrist">
    <inertial>
      <origin xyz="0.01 0.04 0.03" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.003" ixy="0.0002" ixz="-0.0001" iyy="0.002" iyz="0.0001" izz="0.0025"/>
    </inertial>
  </link>
  <link name="tool_link"/>
  <joint name="base_yaw" type="revolute">
    <parent link="base"/>
    <child link="upper"/>
    <origin xyz="0.05 -0.03 0.30" rpy="0.15 -0.1 0.4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="300" velocity="2.0"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="upper"/>
    <child link="arm"/>
    <origin xyz="0.04 0.06 0.25" rpy="1.2 0.3 -0.5"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-1.8" upper="1.6" effort="300" velocity="2.0"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="arm"/>
    <child link="forearm"/>
    <origin xyz="0.40 -0.05 0.02" rpy="-0.7 0.2 0.9"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.2" upper="2.0" effort="200" velocity="2.5"/>
  </joint>
  <joint name="wrist_roll" type="revolute">
    <parent link="forearm"/>
    <child link="wrist"/>
    <origin xyz="0.30 0.02 -0.03" rpy="0.5 -0.6 0.1"/>
    <axis xyz="0.48 0.6 -0.64"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="3.0"/>
  </joint>
  <joint name="tool_fixed" type="fixed">
    <parent link="wrist"/>
    <child link="tool_link"/>
    <origin xyz="0.02 0.01 0.12" rpy="0.3 0.2 0.1"/>
  </joint>
</robot>
