<?xml version="1.0"?>
<!--
  two_link_vertical: planar two-link revolute arm with uniform links, moving in the VERTICAL world x-z plane: the mount joint rotates the arm frame by +90 deg about x, so the
  joint axes (local z) point along world -y and gravity (world -z) loads both joints.

  Source: the two-link example of seed 000 (Jia, Olofsson, Nielsen, Robertsson, "Combined Path
  Velocity Control and Impedance Control for Path-Tracking on Surfaces", Lund University 2023):
  planar 2-link arm, torque limits +-10 Nm on both joints. The slides give no link data, so the
  links are uniform slender bars in the textbook model of Spong, Hutchinson, Vidyasagar, "Robot
  Modeling and Control" (Wiley 2006), section 7.4.2 "Planar elbow manipulator": centre of mass at
  mid-link, inertia about the centre m (l^2 + w^2)/12 about the two axes across the bar and
  m (2 w^2)/12 along it, square cross-section w = 0.05 m.
  Vertical variant for gravity-limited scenarios: l = 0.5 m, m = 2 kg, effort limits 30 / 15 Nm.
  Stretched horizontally the gravity torques are 19.6 Nm (joint 1, 65 % of its limit) and
  4.9 Nm (joint 2, 33 %).
  Link length l = 0.5 m, link mass m = 2.0 kg; joint limits +-pi rad, 10 rad/s; no friction.
  The tool frame is at the tip of link 2.
-->
<robot name="two_link_vertical">
  <link name="base"/>
  <joint name="mount" type="fixed">
    <parent link="base"/>
    <child link="link0"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
  </joint>
  <link name="link0"/>
  <joint name="joint1" type="revolute">
    <parent link="link0"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="30" velocity="10"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="link1">
    <!-- uniform bar: m = 2.0 kg, l = 0.5 m, centre of mass at l/2 -->
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.000833333333333" ixy="0" ixz="0" iyy="0.0420833333333" iyz="0" izz="0.0420833333333"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="15" velocity="10"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="link2">
    <!-- uniform bar: m = 2.0 kg, l = 0.5 m, centre of mass at l/2 -->
    <inertial>
      <origin xyz="0.25 0 0" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.000833333333333" ixy="0" ixz="0" iyy="0.0420833333333" iyz="0" izz="0.0420833333333"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
