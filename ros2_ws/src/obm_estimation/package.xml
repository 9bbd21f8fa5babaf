<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>obm_estimation</name>
  <version>0.1.0</version>
  <description>Base-oscillation estimator: FFT harmonic model, Kalman/H-infinity filter bank, estimator_node.</description>
  <maintainer email="obm@example.org">obm team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>obm_msgs_py</exec_depend>
  <exec_depend>obm_plant</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
