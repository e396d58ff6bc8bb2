<?xml version="1.0"?>
<!-- A five-finger anthropomorphic hand with coupled distal joints, written for hand_retarget.
     Frame convention (= the human wrist frame hand_wrist): +x toward the fingertips, +y thumb side,
     +z dorsal (the palm faces -z).  Each finger has MCP abduction, MCP flexion and PIP actuated; the DIP
     follows the PIP through <mimic> (multiplier 0.8, a linkage-driven distal joint).  The thumb has
     CMC rotation (opposition), CMC abduction, MCP and IP flexion.  Sizes are ~1.1x an adult hand. -->
<robot name="five_finger">
  <link name="palm"/>
  <link name="index_knuckle"/>
  <link name="index_proximal"/>
  <link name="index_middle"/>
  <link name="index_distal"/>
  <link name="index_tip"/>
  <joint name="index_mcp_abd" type="revolute">
    <parent link="palm"/>
    <child link="index_knuckle"/>
    <origin xyz="0.088 0.028 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="0.3" velocity="5" effort="1"/>
  </joint>
  <joint name="index_mcp_flex" type="revolute">
    <parent link="index_knuckle"/>
    <child link="index_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.35" upper="1.57" velocity="5" effort="1"/>
  </joint>
  <joint name="index_pip" type="revolute">
    <parent link="index_proximal"/>
    <child link="index_middle"/>
    <origin xyz="0.046 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.75" velocity="5" effort="1"/>
  </joint>
  <joint name="index_dip" type="revolute">
    <parent link="index_middle"/>
    <child link="index_distal"/>
    <origin xyz="0.027 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.4" velocity="5" effort="1"/>
    <mimic joint="index_pip" multiplier="0.8" offset="0"/>
  </joint>
  <joint name="index_tip_joint" type="fixed">
    <parent link="index_distal"/>
    <child link="index_tip"/>
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
  </joint>
  <link name="middle_knuckle"/>
  <link name="middle_proximal"/>
  <link name="middle_middle"/>
  <link name="middle_distal"/>
  <link name="middle_tip"/>
  <joint name="middle_mcp_abd" type="revolute">
    <parent link="palm"/>
    <child link="middle_knuckle"/>
    <origin xyz="0.092 0.008 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="0.3" velocity="5" effort="1"/>
  </joint>
  <joint name="middle_mcp_flex" type="revolute">
    <parent link="middle_knuckle"/>
    <child link="middle_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.35" upper="1.57" velocity="5" effort="1"/>
  </joint>
  <joint name="middle_pip" type="revolute">
    <parent link="middle_proximal"/>
    <child link="middle_middle"/>
    <origin xyz="0.05 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.75" velocity="5" effort="1"/>
  </joint>
  <joint name="middle_dip" type="revolute">
    <parent link="middle_middle"/>
    <child link="middle_distal"/>
    <origin xyz="0.031 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.4" velocity="5" effort="1"/>
    <mimic joint="middle_pip" multiplier="0.8" offset="0"/>
  </joint>
  <joint name="middle_tip_joint" type="fixed">
    <parent link="middle_distal"/>
    <child link="middle_tip"/>
    <origin xyz="0.026 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ring_knuckle"/>
  <link name="ring_proximal"/>
  <link name="ring_middle"/>
  <link name="ring_distal"/>
  <link name="ring_tip"/>
  <joint name="ring_mcp_abd" type="revolute">
    <parent link="palm"/>
    <child link="ring_knuckle"/>
    <origin xyz="0.088 -0.012 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="0.3" velocity="5" effort="1"/>
  </joint>
  <joint name="ring_mcp_flex" type="revolute">
    <parent link="ring_knuckle"/>
    <child link="ring_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.35" upper="1.57" velocity="5" effort="1"/>
  </joint>
  <joint name="ring_pip" type="revolute">
    <parent link="ring_proximal"/>
    <child link="ring_middle"/>
    <origin xyz="0.047 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.75" velocity="5" effort="1"/>
  </joint>
  <joint name="ring_dip" type="revolute">
    <parent link="ring_middle"/>
    <child link="ring_distal"/>
    <origin xyz="0.029 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.4" velocity="5" effort="1"/>
    <mimic joint="ring_pip" multiplier="0.8" offset="0"/>
  </joint>
  <joint name="ring_tip_joint" type="fixed">
    <parent link="ring_distal"/>
    <child link="ring_tip"/>
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
  </joint>
  <link name="little_knuckle"/>
  <link name="little_proximal"/>
  <link name="little_middle"/>
  <link name="little_distal"/>
  <link name="little_tip"/>
  <joint name="little_mcp_abd" type="revolute">
    <parent link="palm"/>
    <child link="little_knuckle"/>
    <origin xyz="0.08 -0.031 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.3" upper="0.3" velocity="5" effort="1"/>
  </joint>
  <joint name="little_mcp_flex" type="revolute">
    <parent link="little_knuckle"/>
    <child link="little_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.35" upper="1.57" velocity="5" effort="1"/>
  </joint>
  <joint name="little_pip" type="revolute">
    <parent link="little_proximal"/>
    <child link="little_middle"/>
    <origin xyz="0.037 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.75" velocity="5" effort="1"/>
  </joint>
  <joint name="little_dip" type="revolute">
    <parent link="little_middle"/>
    <child link="little_distal"/>
    <origin xyz="0.022 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.4" velocity="5" effort="1"/>
    <mimic joint="little_pip" multiplier="0.8" offset="0"/>
  </joint>
  <joint name="little_tip_joint" type="fixed">
    <parent link="little_distal"/>
    <child link="little_tip"/>
    <origin xyz="0.023 0 0" rpy="0 0 0"/>
  </joint>
  <link name="thumb_metacarpal_base"/>
  <link name="thumb_metacarpal"/>
  <link name="thumb_proximal"/>
  <link name="thumb_distal"/>
  <link name="thumb_tip"/>
  <joint name="thumb_cmc_rot" type="revolute">
    <parent link="palm"/>
    <child link="thumb_metacarpal_base"/>
    <origin xyz="0.012 0.012 -0.01" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.2" upper="1.5" velocity="5" effort="1"/>
  </joint>
  <joint name="thumb_cmc_abd" type="revolute">
    <parent link="thumb_metacarpal_base"/>
    <child link="thumb_metacarpal"/>
    <origin xyz="0 0.008 0" rpy="0 0 1.3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="0" upper="1.1" velocity="5" effort="1"/>
  </joint>
  <joint name="thumb_mcp" type="revolute">
    <parent link="thumb_metacarpal"/>
    <child link="thumb_proximal"/>
    <origin xyz="0.046 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.3" velocity="5" effort="1"/>
  </joint>
  <joint name="thumb_ip" type="revolute">
    <parent link="thumb_proximal"/>
    <child link="thumb_distal"/>
    <origin xyz="0.034 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.2" upper="1.45" velocity="5" effort="1"/>
  </joint>
  <joint name="thumb_tip_joint" type="fixed">
    <parent link="thumb_distal"/>
    <child link="thumb_tip"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/>
  </joint>
</robot>
