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
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- optional, not declared: bench.py renders with hand_sim when it is installed (else its own synthetic scenes)
       and compares against open3d (PyPI only, pinned in requirements.txt; rosdep-style name python3-open3d) -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>hand_sim</test_depend>
  <test_depend>std_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
