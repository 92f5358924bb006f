<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rtht_transfer</name>
  <version>0.1.0</version>
  <description>Transfer system between the numerical demand and the actuator command: the compensator slot.</description>
  <maintainer email="maintainers@rtht-toolkit.org">RtHT toolkit maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rtht_msgs</exec_depend>
  <exec_depend>rtht_common</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-numpy</test_depend>
  <test_depend>python3-scipy</test_depend>
  <test_depend>rtht_rig_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
