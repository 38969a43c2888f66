<?xml version="1.0"?>
<!-- bad: joint type "screw" does not exist in URDF -->
<robot name="unknown_joint_type">
  <link name="base"/>
  <joint name="twist" type="screw"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>
