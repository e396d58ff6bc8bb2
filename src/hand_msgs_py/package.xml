<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hand_msgs_py</name>
  <version>0.1.0</version>
  <description>Shared vocabulary: topic/frame contract, numpy-to-message conversions, hand skeleton and kinematics, user profiles, bag I/O.</description>
  <maintainer email="maintainers@hand-teleop.invalid">hand-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- mcapfile: lz4-compressed MCAP chunks -->
  <exec_depend>python3-lz4</exec_depend>

  <!-- bagio: rosbags (pure-Python rosbag2 reader/writer) and mcapfile: backports.zstd (zstd chunks) are PyPI only,
       pinned in requirements.txt / constraints.txt; no rosdep keys exist, these are the rosdep-style names they would
       get -->
  <exec_depend>python3-rosbags</exec_depend>
  <exec_depend>python3-backports-zstd</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>std_msgs</test_depend>
  <test_depend>visualization_msgs</test_depend>
  <test_depend>diagnostic_msgs</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
