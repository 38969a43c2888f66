<?xml version="1.0"?>
<!-- Test model: one prismatic joint along world x carrying a 2 kg point-like body (gravity is
     along -z, orthogonal to the joint, so tau = m qdd exactly). Effort limit 4 N gives an
     acceleration limit of 2 m/s^2; velocity limit 0.5 m/s. A double integrator for analytic checks. -->
<robot name="slider">
  <link name="rail"/>
  <joint name="slide" type="prismatic">
    <parent link="rail"/>
    <child link="carriage"/>
    <axis xyz="1 0 0"/>
    <limit lower="-10" upper="10" effort="4" velocity="0.5"/>
  </joint>
  <link name="carriage">
    <inertial><origin xyz="0 0 0"/><mass value="2"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
</robot>
