<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rtht_bringup</name>
  <version>0.1.0</version>
  <description>Starting and recording hybrid tests: the rtht command, the launcher, the recorder node, parameter files.</description>
  <maintainer email="maintainers@rtht-toolkit.org">RtHT toolkit maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rtht_msgs</exec_depend>
  <exec_depend>rtht_common</exec_depend>
  <exec_depend>rtht_analysis</exec_depend>
  <exec_depend>rtht_numerical</exec_depend>
  <exec_depend>rtht_transfer</exec_depend>
  <exec_depend>rtht_rig_sim</exec_depend>
  <exec_depend>rtht_passivity</exec_depend>
  <exec_depend>rtht_view</exec_depend>
  <exec_depend>rtht_link</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
