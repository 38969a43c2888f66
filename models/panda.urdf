<?xml version="1.0"?>
<!--
  Franka Emika Panda, 7-DOF serial arm (no hand, no fingers), for the pathvel library.

  Sources
  [GAZ19]  C. Gaz, M. Cognetti, A. Oliva, P. Robuffo Giordano, A. De Luca, "Dynamic Identification
           of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
           Penalty-Based Optimization", IEEE Robotics and Automation Letters 4(4):4147-4154, 2019,
           and its Supplementary Material (Tables VIII and IX), repository
           marcocognetti/FrankaEmikaPandaDynModel, file pdf/RA-L_2019_PandaDynIdent_SUPPLEMENTARY_MATERIAL.pdf.
  [GAZ-M]  marcocognetti/FrankaEmikaPandaDynModel, matlab/ConvertDynPars2VREP/DynPars2VREP.m:
           masses m, centres of mass CoM_l and barycentric inertia tensors Il
           (row order Ixx Ixy Ixz Iyy Iyz Izz, axes parallel to the link frames), stated there to be
           "those reported in tables VIII and IX of the Supplementary material".
           Frames are the modified (Craig) DH frames of matlab/utils/Load_Franka_DH.m, which coincide
           with the franka_description URDF link frames panda_link1..panda_link7.
  [GAZ-F]  marcocognetti/FrankaEmikaPandaDynModel, cpp/panda_dyn_model_example/include/franka_model.h
           and matlab/dyn_model_panda/get_FrictionTorque.m: friction parameters phi1 (FI_1i),
           phi2 (FI_2i), phi3 (FI_3i) of
             tau_f(qd) = phi1/(1+exp(-phi2 (qd+phi3))) - phi1/(1+exp(-phi2 phi3)).
  [FR-ARM] frankaemika/franka_ros, franka_description/robots/common/franka_arm.xacro:
           joint origins (xyz, rpy = +-pi/2), axes, panda_joint8 (fixed, z = 0.107) to panda_link8.
  [FR-LIM] frankaemika/franka_ros, franka_description/robots/panda/joint_limits.yaml:
           position limits, max_velocity 2.175 (j1-4) / 2.61 (j5-7) rad/s, max_torque 87 / 12 Nm.
  [FR-IN]  frankaemika/franka_ros, franka_description/robots/common/inertial.yaml: the same [GAZ19]
           values (cross-check of the tensor element order), plus a link0 inertial that is not from
           [GAZ19].

  Approximations
  * Friction: URDF <dynamics> only carries viscous "damping" and a symmetric Coulomb "friction".
    The [GAZ19] sigmoid is approximated, per joint, by
      friction = phi1 - phi1/(1+exp(-phi2*phi3))
    i.e. the limit of tau_f for qd -> +infinity (saturation minus the offset term).
    For qd -> -infinity the model saturates at -phi1/(1+exp(-phi2*phi3)); that magnitude is given
    in each joint comment (the two differ because of the phi3 offset; their mean is phi1/2).
    damping = 0.0: the sigmoid has zero slope at high speed and [GAZ19] identifies no viscous term
    (the viscous row of the friction matrix in get_FrictionTorque.m is all zeros). The slope at
    qd = 0, phi1*phi2*s*(1-s) with s = 1/(1+exp(-phi2*phi3)), is given in each joint comment
    for reference only.
  * Centre of mass of link 1 along z: [GAZ-M] gives 0 (it is not identifiable from joint torques of
    a fixed-base arm); [FR-IN] uses -0.04762. The value 0 of [GAZ-M] is kept. It changes no joint
    torque.
  * The Franka Hand is not part of the [GAZ19] parameter set (franka_ros adds it separately with
    non-identified values); link 7 carries the [GAZ19] link-7 parameters only and panda_link8 is
    the massless flange frame.
  * The [GAZ19] inertial parameters are a physically feasible set retrieved from identified
    dynamic coefficients; the closed-form g(q) in the repository (GravityVector.cpp) was generated
    from the identified coefficients and differs slightly from the g(q) of these parameters.
  * No visual/collision geometry.
-->
<robot name="panda">

  <!-- panda_link0 (base, fixed to the world): not identified by [GAZ19]; inertial copied from
       [FR-IN] link0 (franka_ros states the file "does not contain official inertial properties").
       Irrelevant for fixed-base dynamics. -->
  <link name="panda_link0">
    <inertial>
      <origin xyz="-0.041018 -0.00014 0.049974" rpy="0 0 0"/>
      <mass value="0.629769"/>
      <inertia ixx="0.00315" ixy="8.2904e-07" ixz="0.00015" iyy="0.00388" iyz="8.2299e-06" izz="0.004285"/>
    </inertial>
  </link>

  <!-- panda_joint1: origin [FR-ARM] (modified DH d1=0.333); limits [FR-LIM].
       Friction [GAZ-F]: phi1=0.54615, phi2=5.1181, phi3=0.039533
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.245543 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.300607 Nm; slope at qd=0: 0.6917 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint1" type="revolute">
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87.0" velocity="2.175"/>
    <dynamics damping="0.0" friction="0.245543"/>
  </joint>

  <!-- panda_link1: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(1), CoM_l row 1, Il row 1); element order confirmed by [FR-IN] link1. CoM z = 0 as in [GAZ-M] ([FR-IN]: -0.04762). -->
  <link name="panda_link1">
    <inertial>
      <origin xyz="3.875e-03 2.081e-03 0.0" rpy="0 0 0"/>
      <mass value="4.970684"/>
      <inertia ixx="7.0337e-01" ixy="-1.3900e-04" ixz="6.7720e-03" iyy="7.0661e-01" iyz="1.9169e-02" izz="9.1170e-03"/>
    </inertial>
  </link>

  <!-- panda_joint2: origin [FR-ARM] (modified DH alpha1=-pi/2); limits [FR-LIM].
       Friction [GAZ-F]: phi1=0.87224, phi2=9.0657, phi3=0.025882
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.385188 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.487052 Nm; slope at qd=0: 1.9499 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint2" type="revolute">
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" effort="87.0" velocity="2.175"/>
    <dynamics damping="0.0" friction="0.385188"/>
  </joint>

  <!-- panda_link2: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(2), CoM_l row 2, Il row 2); element order confirmed by [FR-IN] link2. -->
  <link name="panda_link2">
    <inertial>
      <origin xyz="-3.141e-03 -2.872e-02 3.495e-03" rpy="0 0 0"/>
      <mass value="0.646926"/>
      <inertia ixx="7.9620e-03" ixy="-3.9250e-03" ixz="1.0254e-02" iyy="2.8110e-02" iyz="7.0400e-04" izz="2.5995e-02"/>
    </inertial>
  </link>

  <!-- panda_joint3: origin [FR-ARM] (modified DH d3=0.316, alpha2=pi/2); limits [FR-LIM].
       Friction [GAZ-F]: phi1=0.64068, phi2=10.136, phi3=-0.04607
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.393804 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.246876 Nm; slope at qd=0: 1.5381 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint3" type="revolute">
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="87.0" velocity="2.175"/>
    <dynamics damping="0.0" friction="0.393804"/>
  </joint>

  <!-- panda_link3: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(3), CoM_l row 3, Il row 3); element order confirmed by [FR-IN] link3. -->
  <link name="panda_link3">
    <inertial>
      <origin xyz="2.7518e-02 3.9252e-02 -6.6502e-02" rpy="0 0 0"/>
      <mass value="3.228604"/>
      <inertia ixx="3.7242e-02" ixy="-4.7610e-03" ixz="-1.1396e-02" iyy="3.6155e-02" iyz="-1.2805e-02" izz="1.0830e-02"/>
    </inertial>
  </link>

  <!-- panda_joint4: origin [FR-ARM] (modified DH a3=0.0825, alpha3=pi/2); limits [FR-LIM].
       Friction [GAZ-F]: phi1=1.2794, phi2=5.5903, phi3=0.036194
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.575203 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.704197 Nm; slope at qd=0: 1.7699 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint4" type="revolute">
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" effort="87.0" velocity="2.175"/>
    <dynamics damping="0.0" friction="0.575203"/>
  </joint>

  <!-- panda_link4: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(4), CoM_l row 4, Il row 4); element order confirmed by [FR-IN] link4. -->
  <link name="panda_link4">
    <inertial>
      <origin xyz="-5.317e-02 1.04419e-01 2.7454e-02" rpy="0 0 0"/>
      <mass value="3.587895"/>
      <inertia ixx="2.5853e-02" ixy="7.7960e-03" ixz="-1.3320e-03" iyy="1.9552e-02" iyz="8.6410e-03" izz="2.8323e-02"/>
    </inertial>
  </link>

  <!-- panda_joint5: origin [FR-ARM] (modified DH a4=-0.0825, d5=0.384, alpha4=-pi/2); limits [FR-LIM].
       Friction [GAZ-F]: phi1=0.83904, phi2=8.3469, phi3=0.026226
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.373785 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.465255 Nm; slope at qd=0: 1.7300 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint5" type="revolute">
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12.0" velocity="2.61"/>
    <dynamics damping="0.0" friction="0.373785"/>
  </joint>

  <!-- panda_link5: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(5), CoM_l row 5, Il row 5); element order confirmed by [FR-IN] link5. -->
  <link name="panda_link5">
    <inertial>
      <origin xyz="-1.1953e-02 4.1065e-02 -3.8437e-02" rpy="0 0 0"/>
      <mass value="1.225946"/>
      <inertia ixx="3.5549e-02" ixy="-2.1170e-03" ixz="-4.0370e-03" iyy="2.9474e-02" iyz="2.2900e-04" izz="8.6270e-03"/>
    </inertial>
  </link>

  <!-- panda_joint6: origin [FR-ARM] (modified DH alpha5=pi/2); limits [FR-LIM].
       Friction [GAZ-F]: phi1=0.30301, phi2=17.133, phi3=-0.021047
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.178529 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.124481 Nm; slope at qd=0: 1.2566 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint6" type="revolute">
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" effort="12.0" velocity="2.61"/>
    <dynamics damping="0.0" friction="0.178529"/>
  </joint>

  <!-- panda_link6: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(6), CoM_l row 6, Il row 6); element order confirmed by [FR-IN] link6. -->
  <link name="panda_link6">
    <inertial>
      <origin xyz="6.0149e-02 -1.4117e-02 -1.0517e-02" rpy="0 0 0"/>
      <mass value="1.666555"/>
      <inertia ixx="1.9640e-03" ixy="1.0900e-04" ixz="-1.1580e-03" iyy="4.3540e-03" iyz="3.4100e-04" izz="5.4330e-03"/>
    </inertial>
  </link>

  <!-- panda_joint7: origin [FR-ARM] (modified DH a6=0.088, alpha6=pi/2); limits [FR-LIM].
       Friction [GAZ-F]: phi1=0.56489, phi2=10.336, phi3=0.0035526
       -> friction = phi1 - phi1/(1+exp(-phi2*phi3)) = 0.277260 Nm (qd -> +inf);
          saturation for qd -> -inf: 0.287630 Nm; slope at qd=0: 1.4592 Nm s/rad (not used); damping 0. -->
  <joint name="panda_joint7" type="revolute">
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" effort="12.0" velocity="2.61"/>
    <dynamics damping="0.0" friction="0.277260"/>
  </joint>

  <!-- panda_link7: mass, CoM and barycentric inertia from [GAZ19] Tables VIII/IX via [GAZ-M]
       (m(7), CoM_l row 7, Il row 7); element order confirmed by [FR-IN] link7. -->
  <link name="panda_link7">
    <inertial>
      <origin xyz="1.0517e-02 -4.252e-03 6.1597e-02" rpy="0 0 0"/>
      <mass value="0.735522"/>
      <inertia ixx="1.2516e-02" ixy="-4.2800e-04" ixz="-1.1960e-03" iyy="1.0027e-02" iyz="-7.4100e-04" izz="4.8150e-03"/>
    </inertial>
  </link>

  <!-- panda_joint8 / panda_link8: fixed flange frame, 0.107 m along z of panda_link7 [FR-ARM].
       Massless; no hand. -->
  <joint name="panda_joint8" type="fixed">
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
  </joint>
  <link name="panda_link8"/>
</robot>
