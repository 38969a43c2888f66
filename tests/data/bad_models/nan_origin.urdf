<?xml version="1.0"?>
<!-- bad: a NaN in a joint origin -->
<robot name="nan_origin">
  <link name="base"/>
  <joint name="elbow" type="revolute"><parent link="base"/><child link="a"/><origin xyz="0 nan 0"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>
</robot>
