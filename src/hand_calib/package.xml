<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hand_calib</name>
  <version>0.1.0</version>
  <description>Per-user hand model calibration from a calibration motion.</description>
  <maintainer email="maintainers@hand-teleop.invalid">hand-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hand_msgs_py</exec_depend>
  <exec_depend>hand_carver</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <!-- the tests voxelize hand_sim's calibration motion -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-yaml</test_depend>
  <test_depend>hand_sim</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
