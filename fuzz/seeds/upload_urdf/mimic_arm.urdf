<?xml version="1.0"?>
<!--
  A synthetic arm written for the dynamics reference (make_reference.py beside this file); not
  a real robot. It exercises what the real fixtures do not: mimic offsets, a mimic of a mimic
  (j4 follows j3, which follows j2; c2 follows c1, which follows j1), a prismatic joint that
  follows a revolute one, continuous joints (j2, and the mimics c1 and c2), joint axes that are
  not coordinate axes, inertial frames turned by rpy with products of inertia, a point mass
  (side_b), a link without <inertial> (flange) and a massive link beyond it (tool).
  Licence: as this crate (MIT OR Apache-2.0).
-->
<robot name="mimic_arm">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0.05" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.03"/>
    </inertial>
  </link>
  <link name="link_1">
    <inertial>
      <origin xyz="0.01 0.02 0.08" rpy="0.3 -0.2 0.5"/>
      <mass value="2.2"/>
      <inertia ixx="0.012" ixy="0.001" ixz="-0.0005" iyy="0.010" iyz="0.0008" izz="0.008"/>
    </inertial>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.15 -0.01 0.02" rpy="-0.4 0.1 1.2"/>
      <mass value="1.8"/>
      <inertia ixx="0.004" ixy="0.0003" ixz="0.0002" iyy="0.02" iyz="-0.0004" izz="0.019"/>
    </inertial>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0.1 0.02 -0.01" rpy="0.7 0.25 -0.6"/>
      <mass value="1.1"/>
      <inertia ixx="0.003" ixy="-0.0002" ixz="0.0001" iyy="0.009" iyz="0.0003" izz="0.008"/>
    </inertial>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0.04 0 0.01" rpy="0 0.5 0"/>
      <mass value="0.6"/>
      <inertia ixx="0.0008" ixy="0.0001" ixz="0" iyy="0.0012" iyz="-0.0001" izz="0.001"/>
    </inertial>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0.02 0.01 0.03" rpy="1.1 -0.3 0.2"/>
      <mass value="0.4"/>
      <inertia ixx="0.0005" ixy="0.00005" ixz="-0.00003" iyy="0.0004" iyz="0.00002" izz="0.0003"/>
    </inertial>
  </link>
  <link name="flange"/>
  <link name="tool">
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <link name="side_a">
    <inertial>
      <origin xyz="0 0.05 0" rpy="0.2 0.2 0.2"/>
      <mass value="0.5"/>
      <inertia ixx="0.0006" ixy="0.0001" ixz="0.00005" iyy="0.0005" iyz="-0.00002" izz="0.0004"/>
    </inertial>
  </link>
  <link name="side_b">
    <inertial>
      <origin xyz="0.03 0 0" rpy="0 0 0"/>
      <mass value="0.2"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="spinner">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0.3 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0003" ixy="0" ixz="0.00002" iyy="0.0003" iyz="0" izz="0.0005"/>
    </inertial>
  </link>
  <link name="spinner_2">
    <inertial>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <mass value="0.15"/>
      <inertia ixx="0.0001" ixy="0.00001" ixz="0" iyy="0.00012" iyz="0" izz="0.00015"/>
    </inertial>
  </link>

  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="100" velocity="2"/>
  </joint>
  <joint name="j2" type="continuous">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.2" rpy="0.1 0 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <joint name="j3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.3 0 0" rpy="0 0 0.2"/>
    <axis xyz="0 0.6 0.8"/>
    <limit lower="-2" upper="2" effort="50" velocity="2"/>
    <mimic joint="j2" multiplier="0.7" offset="0.3"/>
  </joint>
  <joint name="j4" type="prismatic">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.25 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.1" effort="50" velocity="0.5"/>
    <mimic joint="j3" multiplier="-0.05" offset="0.02"/>
  </joint>
  <joint name="j5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.1 0 0" rpy="0 1.5707963267948966 0"/>
    <axis xyz="0.28 0 0.96"/>
    <limit lower="-3" upper="3" effort="20" velocity="3"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="link_5"/>
    <child link="flange"/>
    <origin xyz="0 0 0.05" rpy="0.3 0.2 0.1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="flange"/>
    <child link="tool"/>
    <origin xyz="0 0 0.01" rpy="0 0 0"/>
  </joint>
  <joint name="s1" type="revolute">
    <parent link="link_1"/>
    <child link="side_a"/>
    <origin xyz="0 0.1 0.1" rpy="0.5 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.5" upper="1.5" effort="10" velocity="2"/>
  </joint>
  <joint name="s2" type="revolute">
    <parent link="side_a"/>
    <child link="side_b"/>
    <origin xyz="0 0.12 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="10" velocity="2"/>
    <mimic joint="s1" multiplier="1.5" offset="0.4"/>
  </joint>
  <joint name="c1" type="continuous">
    <parent link="link_2"/>
    <child link="spinner"/>
    <origin xyz="0.1 0.05 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <mimic joint="j1" multiplier="2" offset="-0.5"/>
  </joint>
  <joint name="c2" type="continuous">
    <parent link="spinner"/>
    <child link="spinner_2"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <mimic joint="c1" multiplier="-1" offset="0.25"/>
  </joint>
</robot>
