<?xml version="1.0"?>
<!--
  Unimation PUMA 560 (6R, spherical wrist), written from its standard Denavit-Hartenberg
  model as published in Peter Corke's Robotics Toolbox:
    - Robotics Toolbox for MATLAB, models/mdl_puma560.m (kinematic and dynamic parameters,
      "params of 8/95", joint limits qlim), and
    - Robotics Toolbox for Python, roboticstoolbox/models/DH/Puma560.py, which adds the
      pedestal: d1 = 26.45 in = 0.67183 m "from mounting surface to shoulder axis";
  both citing P. Corke and B. Armstrong-Helouvry, "A search for consensus among model
  parameters reported for the PUMA 560 robot", Proc. IEEE ICRA, San Diego, 1994,
  pp. 1608-1613, and, for the joint limits, Wang and Chen, IEEE Trans. RA 7(4), 1991.

  Standard DH, T_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), no joint offsets:
     i   d_i (m)   a_i (m)   alpha_i   qlim (deg)
     1   0.67183   0         +pi/2     -160 .. 160
     2   0         0.4318    0          -45 .. 225
     3   0.15005   0.0203    -pi/2     -225 ..  45
     4   0.4318    0         +pi/2     -110 .. 170
     5   0         0         -pi/2     -100 .. 100
     6   0         0         0         -266 .. 266

  Frames: base_link is DH frame 0. Each joint turns about the z axis of its own frame, and
  link_i is DH frame i-1 turned by theta_i, so joint i+1's origin carries the constant part
  of row i: xyz = (a_i, 0, d_i), rpy = (alpha_i, 0, 0), i.e. Tz(d_i) Tx(a_i) Rx(alpha_i).
  link_6 is therefore DH frame 6; tool0 is DH frame 6 moved 0.05 m along its z axis (a tool
  offset chosen for this file, not part of the published model).

  Inertials: the published masses, centres of mass r_i and inertia tensors about the centre
  of mass (mdl_puma560.m, Armstrong et al.), given there in DH frame i and re-expressed here
  in link_i's frame (origin xyz = (a_i, 0, d_i) + Rx(alpha_i) r_i, rpy = (alpha_i, 0, 0)). The
  source gives m1 = 0 ("Armstrong found no value for it"); that value is kept. base_link and
  tool0 carry no inertial. The source gives no effort or velocity limits: both are 0 here.

  Written for the urdfkin test fixtures; licence MIT OR Apache-2.0 (see README.md).
-->
<robot name="puma560">
  <link name="base_link"/>
  <link name="link_1">
    <inertial>
      <origin xyz="0 0 0.67183" rpy="1.5707963267948966 0 0"/>
      <mass value="0"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0.35" iyz="0" izz="0"/>
    </inertial>
  </link>
  <link name="link_2">
    <inertial>
      <origin xyz="0.068 0.006 0.2275" rpy="0 0 0"/>
      <mass value="17.4"/>
      <inertia ixx="0.13" ixy="0" ixz="0" iyy="0.524" iyz="0" izz="0.539"/>
    </inertial>
  </link>
  <link name="link_3">
    <inertial>
      <origin xyz="0 0.07 0.16415" rpy="-1.5707963267948966 0 0"/>
      <mass value="4.8"/>
      <inertia ixx="0.066" ixy="0" ixz="0" iyy="0.086" iyz="0" izz="0.0125"/>
    </inertial>
  </link>
  <link name="link_4">
    <inertial>
      <origin xyz="0 0 0.4508" rpy="1.5707963267948966 0 0"/>
      <mass value="0.82"/>
      <inertia ixx="1.8e-3" ixy="0" ixz="0" iyy="1.3e-3" iyz="0" izz="1.8e-3"/>
    </inertial>
  </link>
  <link name="link_5">
    <inertial>
      <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
      <mass value="0.34"/>
      <inertia ixx="0.3e-3" ixy="0" ixz="0" iyy="0.4e-3" iyz="0" izz="0.3e-3"/>
    </inertial>
  </link>
  <link name="link_6">
    <inertial>
      <origin xyz="0 0 0.032" rpy="0 0 0"/>
      <mass value="0.09"/>
      <inertia ixx="0.15e-3" ixy="0" ixz="0" iyy="0.15e-3" iyz="0" izz="0.04e-3"/>
    </inertial>
  </link>
  <link name="tool0"/>

  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" effort="0" velocity="0"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0 0 0.67183" rpy="1.5707963267948966 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.7853981633974483" upper="3.9269908169872414" effort="0" velocity="0"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0.4318 0 0" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.9269908169872414" upper="0.7853981633974483" effort="0" velocity="0"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0.0203 0 0.15005" rpy="-1.5707963267948966 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.9198621771937625" upper="2.9670597283903604" effort="0" velocity="0"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0 0 0.4318" rpy="1.5707963267948966 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7453292519943295" upper="1.7453292519943295" effort="0" velocity="0"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.642575810304916" upper="4.642575810304916" effort="0" velocity="0"/>
  </joint>
  <!-- DH row 6 (d6 = a6 = alpha6 = 0) followed by the 0.05 m tool offset along z. -->
  <joint name="joint_6-tool0" type="fixed">
    <origin xyz="0 0 0.05" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="tool0"/>
  </joint>
</robot>
