<?xml version="1.0"?>
<package format="2">
  <name>handover_drake</name>
  <version>0.1.0</version>
  <description>Models of handover_drake: UR5e arm, parallel gripper, table, household objects.</description>
  <maintainer email="dev@handover-drake.invalid">handover_drake developers</maintainer>
  <license>MIT</license>
</package>
