<?xml version="1.0"?>
<!-- A 16-joint four-finger hand with Allegro-like kinematics, written for hand_retarget.
     Frame convention (= the human wrist frame hand_wrist): +x toward the fingertips, +y thumb side,
     +z dorsal (the palm faces -z).  Flexion (positive about +y) curls toward the palm.
     Link lengths and ranges follow the published Allegro Hand v4 values (base 16.4 mm, proximal 54 mm,
     medial 38.4 mm, distal 26.7 mm + 15.7 mm tip); velocity limits 6 rad/s.  Departures from the Allegro:
     the middle finger base sits 15 mm further out than index and ring, the thumb base lies in the palm
     plane and its opposition joint starts at 0 rad (Allegro: 0.263), so that a scaled human open hand is
     inside the workspace. -->
<robot name="allegro_like">
  <link name="palm"/>
  <link name="index_base"/>
  <link name="index_proximal"/>
  <link name="index_medial"/>
  <link name="index_distal"/>
  <link name="index_tip"/>
  <joint name="index_joint_0" type="revolute">
    <parent link="palm"/>
    <child link="index_base"/>
    <origin xyz="0.087 0.0435 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" velocity="6" effort="0.7"/>
  </joint>
  <joint name="index_joint_1" type="revolute">
    <parent link="index_base"/>
    <child link="index_proximal"/>
    <origin xyz="0.0164 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" velocity="6" effort="0.7"/>
  </joint>
  <joint name="index_joint_2" type="revolute">
    <parent link="index_proximal"/>
    <child link="index_medial"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" velocity="6" effort="0.7"/>
  </joint>
  <joint name="index_joint_3" type="revolute">
    <parent link="index_medial"/>
    <child link="index_distal"/>
    <origin xyz="0.0384 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" velocity="6" effort="0.7"/>
  </joint>
  <joint name="index_tip_joint" type="fixed">
    <parent link="index_distal"/>
    <child link="index_tip"/>
    <origin xyz="0.0424 0 0" rpy="0 0 0"/>
  </joint>
  <link name="middle_base"/>
  <link name="middle_proximal"/>
  <link name="middle_medial"/>
  <link name="middle_distal"/>
  <link name="middle_tip"/>
  <joint name="middle_joint_0" type="revolute">
    <parent link="palm"/>
    <child link="middle_base"/>
    <origin xyz="0.102 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" velocity="6" effort="0.7"/>
  </joint>
  <joint name="middle_joint_1" type="revolute">
    <parent link="middle_base"/>
    <child link="middle_proximal"/>
    <origin xyz="0.0164 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" velocity="6" effort="0.7"/>
  </joint>
  <joint name="middle_joint_2" type="revolute">
    <parent link="middle_proximal"/>
    <child link="middle_medial"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" velocity="6" effort="0.7"/>
  </joint>
  <joint name="middle_joint_3" type="revolute">
    <parent link="middle_medial"/>
    <child link="middle_distal"/>
    <origin xyz="0.0384 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" velocity="6" effort="0.7"/>
  </joint>
  <joint name="middle_tip_joint" type="fixed">
    <parent link="middle_distal"/>
    <child link="middle_tip"/>
    <origin xyz="0.0424 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ring_base"/>
  <link name="ring_proximal"/>
  <link name="ring_medial"/>
  <link name="ring_distal"/>
  <link name="ring_tip"/>
  <joint name="ring_joint_0" type="revolute">
    <parent link="palm"/>
    <child link="ring_base"/>
    <origin xyz="0.087 -0.0435 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.47" upper="0.47" velocity="6" effort="0.7"/>
  </joint>
  <joint name="ring_joint_1" type="revolute">
    <parent link="ring_base"/>
    <child link="ring_proximal"/>
    <origin xyz="0.0164 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.196" upper="1.61" velocity="6" effort="0.7"/>
  </joint>
  <joint name="ring_joint_2" type="revolute">
    <parent link="ring_proximal"/>
    <child link="ring_medial"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.174" upper="1.709" velocity="6" effort="0.7"/>
  </joint>
  <joint name="ring_joint_3" type="revolute">
    <parent link="ring_medial"/>
    <child link="ring_distal"/>
    <origin xyz="0.0384 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.227" upper="1.618" velocity="6" effort="0.7"/>
  </joint>
  <joint name="ring_tip_joint" type="fixed">
    <parent link="ring_distal"/>
    <child link="ring_tip"/>
    <origin xyz="0.0424 0 0" rpy="0 0 0"/>
  </joint>
  <link name="thumb_base"/>
  <link name="thumb_proximal"/>
  <link name="thumb_medial"/>
  <link name="thumb_distal"/>
  <link name="thumb_tip"/>
  <joint name="thumb_joint_0" type="revolute">
    <parent link="palm"/>
    <child link="thumb_base"/>
    <origin xyz="0.03 0.03 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="1.396" velocity="6" effort="0.7"/>
  </joint>
  <joint name="thumb_joint_1" type="revolute">
    <parent link="thumb_base"/>
    <child link="thumb_proximal"/>
    <origin xyz="0 0.0177 0" rpy="0 0 1.45"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-0.105" upper="1.163" velocity="6" effort="0.7"/>
  </joint>
  <joint name="thumb_joint_2" type="revolute">
    <parent link="thumb_proximal"/>
    <child link="thumb_medial"/>
    <origin xyz="0.0514 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.189" upper="1.644" velocity="6" effort="0.7"/>
  </joint>
  <joint name="thumb_joint_3" type="revolute">
    <parent link="thumb_medial"/>
    <child link="thumb_distal"/>
    <origin xyz="0.0443 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.162" upper="1.719" velocity="6" effort="0.7"/>
  </joint>
  <joint name="thumb_tip_joint" type="fixed">
    <parent link="thumb_distal"/>
    <child link="thumb_tip"/>
    <origin xyz="0.0423 0 0" rpy="0 0 0"/>
  </joint>
</robot>
