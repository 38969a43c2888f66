<?xml version="1.0"?>
<!-- bad: a floating base is not a serial chain of 1-DOF joints -->
<robot name="floating_joint">
  <link name="world"/>
  <joint name="free" type="floating"><parent link="world"/><child link="a"/></joint>
  <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>
