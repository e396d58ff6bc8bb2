<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hand_lab</name>
  <version>0.1.0</version>
  <description>The laboratory: every stage benchmark, the thesis baselines (virtual-force fitting, generic quadric model), the baseline comparison and the baseline tracker node.</description>
  <maintainer email="maintainers@hand-teleop.invalid">hand-teleop maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>hand_msgs_py</exec_depend>
  <exec_depend>hand_sim</exec_depend>
  <exec_depend>hand_carver</exec_depend>
  <exec_depend>hand_calib</exec_depend>
  <exec_depend>hand_ukf</exec_depend>
  <exec_depend>hand_retarget</exec_depend>
  <exec_depend>hand_rig</exec_depend>
  <exec_depend>hand_eval</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- PyPI only, pinned in requirements.txt; no rosdep key exists, these are the rosdep-style names they would get:
       filterpy (the reference UKF of bench.ukf), open3d (the reference carver of bench.carver), mcap (the independent
       MCAP reader of bench.reliability) -->
  <exec_depend>python3-filterpy</exec_depend>
  <exec_depend>python3-open3d</exec_depend>
  <exec_depend>python3-mcap</exec_depend>
  <!-- mcap-ros2-support: the independent CDR decoder of bench.bags (PyPI only, pinned in requirements.txt) -->
  <exec_depend>python3-mcap-ros2-support</exec_depend>
  <!-- rosidl's own RIHS01 type hashing, the reference for the bags' topic_type_hash (bench.bags) -->
  <exec_depend>rosidl_adapter</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>rosidl_generator_type_description</exec_depend>
  <!-- the WebSocket client of bench.view (PyPI only, pinned in requirements.txt) -->
  <exec_depend>python3-websockets</exec_depend>
  <!-- dex-retargeting (PyPI only, and not in requirements.txt): the reference retargeter of bench.dex_retargeting,
       which runs in its own venv built by scripts/compare_env.sh -->
  <exec_depend>python3-dex-retargeting</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
