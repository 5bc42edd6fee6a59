<?xml version="1.0"?>
<!-- comment -->
<robot name="r&amp;d" version="1.1" xmlns:xacro="http://wiki.ros.org/xacro">
  <material name="grey"><texture/><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="a">
    <inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1.5"/><inertia ixx="0.1" ixy="0.01" ixz="0" iyy="0.2" iyz="0" izz="0.3"/></inertial>
    <visual><geometry><mesh/></geometry></visual>
    <visual><origin xyz="1 2 3"/><geometry><box size="1 2 3"/></geometry><material name="grey"/></visual>
    <visual><origin quat_xyzw="0 0 0.7071068 0.7071068"/><geometry><capsule radius="0.1" length="0.5"/></geometry></visual>
    <collision><geometry><cylinder radius="0.1" length="1"/></geometry></collision>
    <visual><geometry><mesh filename="package://m.stl" scale="1 1 1"/></geometry><material name="t"><texture filename="t.png"/></material></visual>
  </link>
  <gazebo><plugin filename="x.so" xyz="anything"/></gazebo>
  <transmission name="t"><joint name="j1"><hardwareInterface>E</hardwareInterface></joint></transmission>
  <joint name="j1" type="revolute"><origin xyz="0 0 1" rpy="0 1.57 0"/><axis xyz="0 0 2"/><parent link="a"/><child link="b"/>
    <limit lower="-&#49;" upper="1" effort="10" velocity="1"/><dynamics damping="0.1" friction="0"/>
    <safety_controller soft_lower_limit="-0.9" soft_upper_limit="0.9" k_position="1" k_velocity="1"/></joint>
  <link name="b"><visual><geometry><sphere radius="0.2"/></geometry></visual></link>
  <joint name="j2" type="prismatic"><parent link="b"/><child link="c"/><axis xyz="1 0 0"/><limit lower="0" upper="0.5" effort="1" velocity="1"/></joint>
  <link name="c"/>
  <joint name="j3" type="continuous"><parent link="c"/><child link="d"/><mimic joint="j1" multiplier="-1" offset="0.5"/></joint>
  <link name="d"/>
  <joint name="j4" type="fixed"><parent link="d"/><child link="tool0"/><origin xyz="0 0 0.1"/></joint>
  <link name="tool0"/>
  <joint name="j5" type="floating"><parent link="a"/><child link="e"/></joint>
  <link name="e"/>
  <joint name="j6" type="planar"><parent link="a"/><child link="f"/><axis xyz="0 0 1"/></joint>
  <link name="f"/>
  <joint name="j7" type="spherical"><parent link="a"/><child link="g"/></joint>
  <link name="g"/>
</robot>
