<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hand_sim</name>
  <version>0.1.0</version>
  <description>Multi-camera hand simulator: primitive-surface renderer, camera rigs, motions and rosbag2 writer.</description>
  <maintainer email="maintainers@hand-teleop.invalid">hand-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hand_msgs_py</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>std_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
