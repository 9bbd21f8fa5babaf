<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>obm_control</name>
  <version>0.1.0</version>
  <description>OBM control laws (PID, H-infinity, SMC), design tools, headless runner and controller_node.</description>
  <maintainer email="obm@example.org">obm team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>obm_msgs_py</exec_depend>
  <exec_depend>obm_plant</exec_depend>
  <exec_depend>obm_estimation</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-control</exec_depend>
  <exec_depend>python3-slycot</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
