<?xml version="1.0"?>
<!-- bad: an inertia tensor that is not positive semi-definite -->
<robot name="negative_inertia">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="odd"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="odd"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="-0.5" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>
