<?xml version="1.0"?>
<!-- bad: the moving link "arm" has no <inertial> element -->
<robot name="missing_inertial">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="arm"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
  <link name="arm"/>
</robot>
