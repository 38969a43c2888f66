<?xml version="1.0"?>
<!--
  Universal Robots UR5 (CB-series), 6-DOF serial arm, for the pathvel library.

  Sources
  [UR-DH]  Universal Robots, "DH parameters for calculations of kinematics and dynamics",
           https://www.universal-robots.com/articles/ur/application-installation/dh-parameters-for-calculations-of-kinematics-and-dynamics/
           UR5: d1=0.089159 a2=-0.425 a3=-0.39225 d4=0.10915 d5=0.09465 d6=0.0823,
           alpha=[pi/2,0,0,pi/2,-pi/2,0]; link masses 3.7 8.393 2.33 1.219 1.219 0.1879 kg;
           centres of mass given in the DH frames of each link.
  [ROS-KIN] ros-industrial/universal_robot, ur_description/config/ur5/default_kinematics.yaml
           (joint origins xyz/rpy of the URDF chain = the DH values above; the calibration
           residuals of ~1e-11 m and the 2e-10 rad on the wrist_3 roll in that file were rounded
           to the exact DH values).
  [ROS2-PHYS] UniversalRobots/Universal_Robots_ROS2_Description, config/ur5/physical_parameters.yaml
           (masses = [UR-DH]; centres of mass = [UR-DH] re-expressed in the URDF link frames;
           inertia tensors and their rotations, "generated using cylinder approximation";
           base_mass 4.0 kg "might be incorrect", base cylinder r=0.06 m, l=0.05 m).
  [ROS2-MACRO] UniversalRobots/Universal_Robots_ROS2_Description, urdf/ur_macro.xacro
           (how the yaml values are placed: <origin rpy=rotation xyz=cog>; joint axes z;
           <dynamics damping="0" friction="0"/>; wrist_3 -> flange -> tool0 rotations, whose
           product is the identity, so tool0 coincides with wrist_3_link).
  [ROS2-LIM] UniversalRobots/Universal_Robots_ROS2_Description, config/ur5/joint_limits.yaml
           (same values in ros-industrial/universal_robot ur_description/config/ur5/joint_limits.yaml):
           max_effort 150,150,150,28,28,28 Nm; max_velocity 180 deg/s = pi rad/s for all joints
           (older ROS1 ur5.urdf.xacro files wrote this as velocity="3.15").
           Citing: UR5 User Manual CB3 v3.13 and UR article "Max. joint torques".

  Conventions / approximations
  * Root link "base_link" here is the UR controller "Base" frame = DH frame 0
    (= "base" / "base_link_inertia" in ur_description). The REP-103 "base_link" of
    ur_description is rotated by pi about z with respect to this frame; it is not modelled
    (a single chain of revolute joints plus one fixed tool joint was wanted).
  * Position limits are +-2*pi on every joint. ur_description limits elbow_joint to +-pi
    (the elbow physically cannot turn much beyond +-pi because of self-collision).
  * Friction: Universal Robots publish no joint friction/damping values; ur_description uses
    damping="0" friction="0", which is kept here.
  * Inertia tensors are NOT manufacturer data: they are the cylinder approximations of
    [ROS2-PHYS]. Masses and centres of mass are manufacturer data [UR-DH].
  * No visual/collision geometry.
-->
<robot name="ur5">

  <!-- Base: fixed to the world. Mass 4.0 kg and the solid cylinder r=0.06 m, l=0.05 m are from
       [ROS2-PHYS] (flagged there as possibly incorrect); tensor = ur_common.xacro cylinder_inertial:
       ixx=iyy=m(3r^2+l^2)/12, izz=m r^2/2. Irrelevant for fixed-base dynamics. -->
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.004433333333333333" ixy="0" ixz="0" iyy="0.004433333333333333" iyz="0" izz="0.0072"/>
    </inertial>
  </link>

  <!-- shoulder_pan_joint: origin from [ROS-KIN] (d1 = 0.089159); limits [ROS2-LIM] (150.0 Nm, pi rad/s), +-2pi -->
  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089159" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <!-- no published friction/damping for the UR5; ur_description uses 0 / 0 -->
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- shoulder_link: mass 3.7 kg and CoM [UR-DH] (DH frame 1: [0, -0.02561, 0.00193]) as re-expressed in [ROS2-PHYS] shoulder_cog; tensor [ROS2-PHYS] tensor.shoulder -->
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.0 -0.00193 -0.02561" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.014972358333333331" ixy="0" ixz="0" iyy="0.014972358333333331" iyz="0" izz="0.01040625"/>
    </inertial>
  </link>

  <!-- shoulder_lift_joint: origin from [ROS-KIN] (alpha1 = pi/2); limits [ROS2-LIM] (150.0 Nm, pi rad/s), +-2pi -->
  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <!-- no published friction/damping for the UR5; ur_description uses 0 / 0 -->
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- upper_arm_link: mass 8.393 kg and CoM [UR-DH] (DH frame 2: [0.2125, 0, 0.11336]) as in [ROS2-PHYS] upper_arm_cog (x - 0.425); tensor [ROS2-PHYS] tensor.upper_arm, expressed in a frame rotated by rotation.upper_arm = (0, pi/2, 0) (cylinder axis along link x) -->
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.2125 0.0 0.11336" rpy="0 1.5707963267948966 0"/>
      <mass value="8.393"/>
      <inertia ixx="0.13388583541666665" ixy="0" ixz="0" iyy="0.13388583541666665" iyz="0" izz="0.0151074"/>
    </inertial>
  </link>

  <!-- elbow_joint: origin from [ROS-KIN] (a2 = -0.425); limits [ROS2-LIM] (150.0 Nm, pi rad/s), +-2pi -->
  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="150.0" velocity="3.141592653589793"/>
    <!-- no published friction/damping for the UR5; ur_description uses 0 / 0 -->
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- forearm_link: mass 2.33 kg and CoM [UR-DH] (DH frame 3: [0.15, 0, 0.0265]) as in [ROS2-PHYS] forearm_cog (x - 0.39225); tensor [ROS2-PHYS] tensor.forearm, rotated by rotation.forearm = (0, pi/2, 0). (The older ros-industrial ur5 physical_parameters.yaml used 2.275 kg.) -->
  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.24225 0.0 0.0265" rpy="0 1.5707963267948966 0"/>
      <mass value="2.33"/>
      <inertia ixx="0.031216803515624995" ixy="0" ixz="0" iyy="0.031216803515624995" iyz="0" izz="0.004095"/>
    </inertial>
  </link>

  <!-- wrist_1_joint: origin from [ROS-KIN] (a3 = -0.39225, d4 = 0.10915); limits [ROS2-LIM] (28.0 Nm, pi rad/s), +-2pi -->
  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.39225 0 0.10915" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <!-- no published friction/damping for the UR5; ur_description uses 0 / 0 -->
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- wrist_1_link: mass 1.219 kg and CoM [UR-DH] (DH frame 4: [0, -0.0018, 0.01634]) as in [ROS2-PHYS] wrist_1_cog; tensor [ROS2-PHYS] tensor.wrist_1 -->
  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0.0 -0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.002013889583333333" ixy="0" ixz="0" iyy="0.002013889583333333" iyz="0" izz="0.0021942"/>
    </inertial>
  </link>

  <!-- wrist_2_joint: origin from [ROS-KIN] (d5 = 0.09465, alpha4 = pi/2); limits [ROS2-LIM] (28.0 Nm, pi rad/s), +-2pi -->
  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.09465 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <!-- no published friction/damping for the UR5; ur_description uses 0 / 0 -->
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- wrist_2_link: mass 1.219 kg and CoM [UR-DH] (DH frame 5: [0, 0.0018, 0.01634]) as in [ROS2-PHYS] wrist_2_cog; tensor [ROS2-PHYS] tensor.wrist_2 -->
  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0.0 0.01634 -0.0018" rpy="0 0 0"/>
      <mass value="1.219"/>
      <inertia ixx="0.0018310395833333333" ixy="0" ixz="0" iyy="0.0018310395833333333" iyz="0" izz="0.0021942"/>
    </inertial>
  </link>

  <!-- wrist_3_joint: origin from [ROS-KIN] (d6 = 0.0823, alpha5 = -pi/2) rpy (pi/2, pi, pi) as in [ROS-KIN]; equal to (-pi/2, 0, 0), i.e. DH alpha5 = -pi/2; limits [ROS2-LIM] (28.0 Nm, pi rad/s), +-2pi -->
  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0823 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" effort="28.0" velocity="3.141592653589793"/>
    <!-- no published friction/damping for the UR5; ur_description uses 0 / 0 -->
    <dynamics damping="0.0" friction="0.0"/>
  </joint>

  <!-- wrist_3_link: mass 0.1879 kg and CoM [UR-DH] (DH frame 6: [0, 0, -0.001159]) as in [ROS2-PHYS] wrist_3_cog; tensor [ROS2-PHYS] tensor.wrist_3 -->
  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0.0 0.0 -0.001159" rpy="0 0 0"/>
      <mass value="0.1879"/>
      <inertia ixx="8.062475833333332e-05" ixy="0" ixz="0" iyy="8.062475833333332e-05" iyz="0" izz="0.0001321171875"/>
    </inertial>
  </link>

  <!-- tool0: ROS-Industrial all-zeros tool frame. In [ROS2-MACRO] wrist_3_link -> flange has
       rpy (0, -pi/2, -pi/2) and flange -> tool0 has rpy (pi/2, 0, pi/2); their product is the
       identity, so tool0 = wrist_3_link frame (z out of the tool flange). Massless. -->
  <joint name="wrist_3_link-tool0_fixed_joint" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tool0"/>
</robot>
