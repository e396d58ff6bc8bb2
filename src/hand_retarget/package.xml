<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hand_retarget</name>
  <version>0.1.0</version>
  <description>Human hand joint states to robot hand joint commands, within the robot's limits.</description>
  <maintainer email="maintainers@hand-teleop.invalid">hand-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hand_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <!-- the tests play hand_sim's motions A, B, C -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>hand_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
