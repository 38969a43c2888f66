<?xml version="1.0"?>
<!--
  two_link_planar: planar two-link revolute arm with uniform links, moving in the HORIZONTAL world x-y plane: joint axes along world z, parallel to gravity, so gravity
  produces no joint torque.

  Source: the two-link example of seed 000 (Jia, Olofsson, Nielsen, Robertsson, "Combined Path
  Velocity Control and Impedance Control for Path-Tracking on Surfaces", Lund University 2023):
  planar 2-link arm, torque limits +-10 Nm on both joints. The slides give no link data, so the
  links are uniform slender bars in the textbook model of Spong, Hutchinson, Vidyasagar, "Robot
  Modeling and Control" (Wiley 2006), section 7.4.2 "Planar elbow manipulator": centre of mass at
  mid-link, inertia about the centre m (l^2 + w^2)/12 about the two axes across the bar and
  m (2 w^2)/12 along it, square cross-section w = 0.05 m.
  Sizing: with l = 1 m and m = 10 kg the torque-limited time-optimal traverse of a 0.4 m straight
  line at x = 1.2 m (y from -0.2 to 0.2 m, rest to rest) takes about 1.36 s (toppra), inside
  the 1-3 s the wall scenario asks for.
  Link length l = 1.0 m, link mass m = 10.0 kg; joint limits +-pi rad, 10 rad/s; no friction.
  The tool frame is at the tip of link 2.
-->
<robot name="two_link_planar">
  <link name="base"/>
  <joint name="mount" type="fixed">
    <parent link="base"/>
    <child link="link0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="link0"/>
  <joint name="joint1" type="revolute">
    <parent link="link0"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="10" velocity="10"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="link1">
    <!-- uniform bar: m = 10.0 kg, l = 1.0 m, centre of mass at l/2 -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.00416666666667" ixy="0" ixz="0" iyy="0.835416666667" iyz="0" izz="0.835416666667"/>
    </inertial>
  </link>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="10" velocity="10"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="link2">
    <!-- uniform bar: m = 10.0 kg, l = 1.0 m, centre of mass at l/2 -->
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.00416666666667" ixy="0" ixz="0" iyy="0.835416666667" iyz="0" izz="0.835416666667"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool"/>
</robot>
