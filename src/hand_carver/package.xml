<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hand_carver</name>
  <version>0.1.0</version>
  <description>Synchronized multi-camera silhouettes to octree voxel carving, published as PointCloud2.</description>
  <maintainer email="maintainers@hand-teleop.invalid">hand-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hand_msgs_py</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <!-- the tests render with hand_sim and compare against hand_lab's reference carver (hand_lab.oracles); hand_lab is
       not a test_depend: it exec-depends on hand_carver, and colcon orders packages by test dependencies too, so
       the pair would be a cycle. The suite runs with every workspace package installed. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>hand_sim</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>rcl_interfaces</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
