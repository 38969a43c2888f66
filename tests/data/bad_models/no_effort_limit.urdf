<?xml version="1.0"?>
<!-- bad: a revolute joint without an effort limit -->
<robot name="no_effort_limit">
  <link name="base"/>
  <joint name="weak" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1"/></joint>
  <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>
