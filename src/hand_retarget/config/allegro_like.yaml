# Robot hand config for the 16-joint Allegro-like hand (allegro_like.urdf).  Schema: hand_retarget/config.py.
schema_version: 1
name: allegro_like
description: Three fingers plus an opposable thumb, four joints each; root link `palm` uses the human wrist axes.
urdf: allegro_like.urdf
mode: vector

# joint_map: robot joint = sum(scale * human joint) + offset.  The human ring drives the robot ring; the pinky is unused.
joint_map:
  index_joint_0: {human: {index_mcp_abd: 1.0}}
  index_joint_1: {human: {index_mcp_flex: 1.0, index_cmc_flex: 1.0}}
  index_joint_2: {human: {index_pip: 1.0}}
  index_joint_3: {human: {index_dip: 1.0}}
  middle_joint_0: {human: {middle_mcp_abd: 1.0}}
  middle_joint_1: {human: {middle_mcp_flex: 1.0, middle_cmc_flex: 1.0}}
  middle_joint_2: {human: {middle_pip: 1.0}}
  middle_joint_3: {human: {middle_dip: 1.0}}
  ring_joint_0: {human: {ring_mcp_abd: 1.0}}
  ring_joint_1: {human: {ring_mcp_flex: 1.0, ring_cmc_flex: 1.0}}
  ring_joint_2: {human: {ring_pip: 1.0}}
  ring_joint_3: {human: {ring_dip: 1.0}}
  # Thumb rows: least-squares fit of the vector-mode solutions over hand_sim random motions (seeds 0-5, profile
  # user1), rounded; the thumb kinematics differ too much from the human's for a one-to-one map.
  thumb_joint_0: {human: {thumb_cmc_flex: 1.16, thumb_cmc_abd: 0.69, thumb_mcp_flex: 0.42, thumb_mcp_abd: -1.77,
                          thumb_ip: 0.06}, offset: 0.10}
  thumb_joint_1: {human: {thumb_cmc_flex: -0.07, thumb_cmc_abd: -0.84, thumb_mcp_flex: 0.21, thumb_mcp_abd: 0.38,
                          thumb_ip: 0.11}, offset: 0.93}
  thumb_joint_2: {human: {thumb_cmc_flex: 0.66, thumb_cmc_abd: -0.06, thumb_mcp_flex: 0.39, thumb_mcp_abd: 2.66,
                          thumb_ip: 0.40}, offset: 0.0}
  thumb_joint_3: {human: {thumb_cmc_flex: -0.88, thumb_cmc_abd: 0.12, thumb_mcp_flex: -0.02, thumb_mcp_abd: -2.31,
                          thumb_ip: -0.12}, offset: 1.14}

vector:
  human_to_robot_rpy: [0.0, 0.0, 0.0]
  smoothness: 1.0e-4
  max_nfev: 40
  pairs:
    - {origin: palm, task: index_tip, human: [wrist, index_tip], scale: 1.2}
    - {origin: palm, task: middle_tip, human: [wrist, middle_tip], scale: 1.2}
    - {origin: palm, task: ring_tip, human: [wrist, ring_tip], scale: 1.2}
    - {origin: palm, task: thumb_tip, human: [wrist, thumb_tip], scale: 1.2}
    - {origin: thumb_tip, task: index_tip, human: [thumb_tip, index_tip], scale: 1.2, weight: 1.5}
    - {origin: thumb_tip, task: middle_tip, human: [thumb_tip, middle_tip], scale: 1.2, weight: 1.5}
    - {origin: thumb_tip, task: ring_tip, human: [thumb_tip, ring_tip], scale: 1.2, weight: 1.5}

safety:
  safe_pose: {index_joint_1: 0.2, index_joint_2: 0.2, index_joint_3: 0.2, middle_joint_1: 0.2, middle_joint_2: 0.2,
              middle_joint_3: 0.2, ring_joint_1: 0.2, ring_joint_2: 0.2, ring_joint_3: 0.2, thumb_joint_0: 0.5,
              thumb_joint_1: 0.3, thumb_joint_2: 0.2, thumb_joint_3: 0.2}
  v_max: {}
  v_max_scale: 1.0
  lowpass_cutoff_hz: 0.0
  input_timeout: 0.25
  safe_pose_after: 1.0
  ramp_speed: 0.25
  max_dt: 0.1
  rate_hz: 50.0
