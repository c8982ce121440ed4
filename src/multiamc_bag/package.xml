<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>multiamc_bag</name>
  <version>0.1.0</version>
  <description>Recording of multiamc runs as rosbag2 (MCAP) bags, reading them back, recovery of truncated bags, metrics and the paper's figures.</description>
  <maintainer email="dev@multiamc.invalid">multiamc developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>multiamc_core</exec_depend>
  <exec_depend>multiamc_graph</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- PyPI only (no rosdep key): rosbags, mcap, mcap-ros2-support; see requirements.txt -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
