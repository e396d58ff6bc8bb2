# Robot hand config for the five-finger anthropomorphic hand (five_finger.urdf).  Schema: hand_retarget/config.py.
# The DIPs are <mimic> joints of the PIPs in the URDF, so they are not configured here.
schema_version: 1
name: five_finger
description: Five fingers, 16 actuated joints, distal joints coupled to the PIPs; root link `palm` uses the wrist axes.
urdf: five_finger.urdf
mode: vector

joint_map:
  index_mcp_abd: {human: {index_mcp_abd: 1.0}}
  index_mcp_flex: {human: {index_mcp_flex: 1.0, index_cmc_flex: 1.0}}
  index_pip: {human: {index_pip: 1.0}}
  middle_mcp_abd: {human: {middle_mcp_abd: 1.0}}
  middle_mcp_flex: {human: {middle_mcp_flex: 1.0, middle_cmc_flex: 1.0}}
  middle_pip: {human: {middle_pip: 1.0}}
  ring_mcp_abd: {human: {ring_mcp_abd: 1.0}}
  ring_mcp_flex: {human: {ring_mcp_flex: 1.0, ring_cmc_flex: 1.0}}
  ring_pip: {human: {ring_pip: 1.0}}
  little_mcp_abd: {human: {pinky_mcp_abd: 1.0}}
  little_mcp_flex: {human: {pinky_mcp_flex: 1.0, pinky_cmc_flex: 1.0}}
  little_pip: {human: {pinky_pip: 1.0}}
  # Thumb rows: least-squares fit of the vector-mode solutions over hand_sim random motions (seeds 0-5, profile
  # user1), rounded.
  thumb_cmc_rot: {human: {thumb_cmc_flex: 1.05, thumb_cmc_abd: 0.48, thumb_mcp_flex: 0.28, thumb_mcp_abd: -0.30},
                  offset: -0.04}
  thumb_cmc_abd: {human: {thumb_cmc_flex: 0.27, thumb_cmc_abd: -0.60, thumb_mcp_flex: 0.36, thumb_mcp_abd: -0.32,
                          thumb_ip: 0.18}, offset: 0.65}
  thumb_mcp: {human: {thumb_cmc_flex: 0.53, thumb_cmc_abd: 0.57, thumb_mcp_flex: 0.25, thumb_mcp_abd: 1.05,
                      thumb_ip: 0.16}, offset: 0.05}
  thumb_ip: {human: {thumb_cmc_flex: -0.23, thumb_cmc_abd: -0.39, thumb_mcp_flex: 0.41, thumb_mcp_abd: -1.15,
                     thumb_ip: 0.42}, offset: 0.67}

vector:
  human_to_robot_rpy: [0.0, 0.0, 0.0]
  smoothness: 1.0e-4
  max_nfev: 40
  pairs:
    - {origin: palm, task: index_tip, human: [wrist, index_tip], scale: 0.93}
    - {origin: palm, task: middle_tip, human: [wrist, middle_tip], scale: 0.93}
    - {origin: palm, task: ring_tip, human: [wrist, ring_tip], scale: 0.93}
    - {origin: palm, task: little_tip, human: [wrist, pinky_tip], scale: 0.93}
    - {origin: palm, task: thumb_tip, human: [wrist, thumb_tip], scale: 0.93}
    - {origin: thumb_tip, task: index_tip, human: [thumb_tip, index_tip], scale: 0.93, weight: 1.5}
    - {origin: thumb_tip, task: middle_tip, human: [thumb_tip, middle_tip], scale: 0.93, weight: 1.5}
    - {origin: thumb_tip, task: ring_tip, human: [thumb_tip, ring_tip], scale: 0.93, weight: 1.5}
    - {origin: thumb_tip, task: little_tip, human: [thumb_tip, pinky_tip], scale: 0.93, weight: 1.5}

safety:
  safe_pose: {index_mcp_flex: 0.2, index_pip: 0.2, middle_mcp_flex: 0.2, middle_pip: 0.2, ring_mcp_flex: 0.2,
              ring_pip: 0.2, little_mcp_flex: 0.2, little_pip: 0.2, thumb_cmc_rot: 0.5, thumb_cmc_abd: 0.3,
              thumb_mcp: 0.2, thumb_ip: 0.2}
  v_max: {}
  v_max_scale: 0.93
  lowpass_cutoff_hz: 0.0
  input_timeout: 0.25
  safe_pose_after: 1.0
  ramp_speed: 0.25
  max_dt: 0.1
  rate_hz: 50.0
