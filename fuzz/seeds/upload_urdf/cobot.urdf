<?xml version="1.0"?>
<!--
  The course robot: a UR-style collaborative arm (axes 2, 3 and 4 parallel, no spherical wrist).
  Joint origins are those of the course notes, section 2; d1 = 0.056 + 0.0799, a2 = 0.694,
  a3 = 0.675, d4 = 0.1155, d5 = 0.1155, d6 = 0.0675. Inertials are plausible values for an arm
  of this size (uniform cylinders), not measured ones.
-->
<robot name="cobot">
  <material name="base_grey"><color rgba="0.35 0.37 0.40 1"/></material>
  <material name="arm_blue"><color rgba="0.20 0.45 0.80 1"/></material>
  <material name="joint_grey"><color rgba="0.75 0.76 0.78 1"/></material>

  <link name="base_link"/>
  <link name="robot_base">
    <visual>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.05"/></geometry>
      <material name="base_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.025" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.0044667" ixy="0" ixz="0" iyy="0.0044667" iyz="0" izz="0.0081"/>
    </inertial>
  </link>
  <link name="link_0">
    <visual>
      <origin xyz="0 0 0.028" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.056"/></geometry>
      <material name="base_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.028" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0022295" ixy="0" ixz="0" iyy="0.0022295" iyz="0" izz="0.003675"/>
    </inertial>
  </link>
  <link name="link_1">
    <visual>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.08"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 0.04" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0058814" ixy="0" ixz="0" iyy="0.0058814" iyz="0" izz="0.0078163"/>
    </inertial>
  </link>
  <link name="link_2">
    <visual>
      <origin xyz="0.347 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.694"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.14"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.347 0 0" rpy="0 0 0"/>
      <mass value="8.4"/>
      <inertia ixx="0.0105" ixy="0" ixz="0" iyy="0.3424" iyz="0" izz="0.3424"/>
    </inertial>
  </link>
  <link name="link_3">
    <visual>
      <origin xyz="0.3375 0 0.1155" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.675"/></geometry>
      <material name="arm_blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.0578" rpy="0 0 0"/>
      <geometry><cylinder radius="0.055" length="0.1155"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <inertial>
      <origin xyz="0.3375 0 0.1155" rpy="0 0 0"/>
      <mass value="4.6"/>
      <inertia ixx="0.00368" ixy="0" ixz="0" iyy="0.1765" iyz="0" izz="0.1765"/>
    </inertial>
  </link>
  <link name="link_4">
    <visual>
      <origin xyz="0 -0.0578 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.1155"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 -0.0578 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0019415" ixy="0" ixz="0" iyy="0.001215" iyz="0" izz="0.0019415"/>
    </inertial>
  </link>
  <link name="link_5">
    <visual>
      <origin xyz="0 0.0338 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.045" length="0.0675"/></geometry>
      <material name="joint_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0.0338 0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0010631" ixy="0" ixz="0" iyy="0.001215" iyz="0" izz="0.0010631"/>
    </inertial>
  </link>
  <link name="link_6">
    <visual>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.04" length="0.02"/></geometry>
      <material name="base_grey"/>
    </visual>
    <inertial>
      <origin xyz="0 0 -0.01" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.00013" ixy="0" ixz="0" iyy="0.00013" iyz="0" izz="0.00024"/>
    </inertial>
  </link>

  <joint name="base_link_to_robot_base" type="fixed">
    <parent link="base_link"/>
    <child link="robot_base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="robot_base_to_link_0" type="fixed">
    <parent link="robot_base"/>
    <child link="link_0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <joint name="joint_0" type="revolute">
    <parent link="link_0"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.056" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <joint name="joint_1" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0 0.0799" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.694 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150" velocity="3.15"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0.675 0 0.1155" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.2"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 -0.1155 0" rpy="1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.2"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 0.0675 0" rpy="-1.57079633 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28" velocity="3.2"/>
  </joint>
</robot>
