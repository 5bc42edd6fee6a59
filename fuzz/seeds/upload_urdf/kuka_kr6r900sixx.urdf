<?xml version="1.0"?>
<!--
  KUKA KR 6 R900 sixx (KR AGILUS, 6R, spherical wrist), written for the urdfkin test
  fixtures from published dimensions. The joint layout (names, origins, axes, limits, the
  REP 199 frames base, flange and tool0) follows ROS-Industrial kuka_experimental,
  kuka_kr6_support/urdf/kr6r900sixx_macro.xacro (package licence: BSD, per its package.xml;
  limits and velocities there are from KUKA's "KR AGILUS sixx Specification" V12, 2015). The
  numbers are its numbers; the text is not a copy (no meshes, no xacro, no materials).

  The same geometry in the parameters of Brandstoetter, Angerer and Hofbaur, "An analytical
  solution of the inverse kinematics problem of industrial serial manipulators with an
  ortho-parallel basis and a spherical wrist" (Austrian Robotics Workshop 2014), with the
  offsets and sign corrections of ROS-Industrial opw_kinematics for the KUKA KR 6 sixx family:
    a1 = 0.025, a2 = -0.035, b = 0, c1 = 0.400, c2 = 0.455, c3 = 0.420, c4 = 0.080 (m)
    offsets = [0, -pi/2, 0, 0, 0, 0], sign corrections = [-1, 1, 1, -1, 1, -1]
  The OPW base frame is base_link and the OPW end frame is tool0 (no extra transform).
  opw_kinematics (opw_parameters_examples.h, makeKukaKR6_R700_sixx) and kuka_kr6_support
  (config/opw_kinematics_kr6r700sixx.yaml) publish this set for the KR 6 R700 sixx, with
  c2 = 0.315 and c3 = 0.365. No published R900 sixx set was found; its values are read off the
  xacro, which agrees with the R700 set everywhere else: c1 = joint_a1 z, a1 = joint_a2 x,
  c2 = joint_a3 x, -a2 = joint_a4 z, c3 = joint_a5 x, c4 = joint_a6 x.

  The source has no inertials; none are invented here. effort="0" as in the source.
  Licence of this file: MIT OR Apache-2.0 (see README.md).
-->
<robot name="kuka_kr6r900sixx">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="link_3"/>
  <link name="link_4"/>
  <link name="link_5"/>
  <link name="link_6"/>
  <!-- REP 199: the frame to attach end effectors to -->
  <link name="flange"/>
  <!-- KUKA $TOOL frame with no tool: z out of the flange -->
  <link name="tool0"/>
  <!-- KUKA $ROBROOT -->
  <link name="base"/>

  <!-- limits: +-170, -190..45, -120..156, +-185, +-120, +-350 deg;
       velocities: 360, 300, 360, 381, 388, 615 deg/s -->
  <joint name="joint_a1" type="revolute">
    <origin xyz="0 0 0.400" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" effort="0" velocity="6.283185307179586"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.3161255787892263" upper="0.7853981633974483" effort="0" velocity="5.235987755982989"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <origin xyz="0.455 0 0" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.722713633111154" effort="0" velocity="6.283185307179586"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.2288591161895095" upper="3.2288591161895095" effort="0" velocity="6.649704450098396"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <origin xyz="0.420 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" effort="0" velocity="6.771877497737998"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <origin xyz="0.080 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.1086523819801535" upper="6.1086523819801535" effort="0" velocity="10.733774899765127"/>
  </joint>
  <joint name="joint_a6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="flange-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
    <parent link="flange"/>
    <child link="tool0"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
</robot>
