<?xml version="1.0"?>
<package format="2">
  <name>tia_drake</name>
  <version>0.1.0</version>
  <description>Models of the tia_drake project: robots, tools and scenes, addressed as package://tia_drake/...</description>
  <maintainer email="tia-drake@localhost">tia_drake</maintainer>
  <license>MIT</license>
</package>
