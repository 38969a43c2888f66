<?xml version="1.0"?>
<!-- bad: a joint naming a link that does not exist -->
<robot name="unknown_link">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="ghost"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
</robot>
