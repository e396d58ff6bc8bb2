# Robot hand config for the Fourier 12-DoF dexterous hand, left (URDF from fourier-robot-descriptions).
# Schema: hand_retarget/config.py.
# The model comes from a pinned PyPI package (requirements-assets.txt) by package:// locator.
schema_version: 1
name: fourier_hand_left
description: >-
  Fourier 12-DoF dexterous hand, left (fourier-robot-descriptions URDF), 12 commanded joints, driven by the right
  human hand mirrored; the URDF writes velocity="0" (not given), so safety.v_max_default applies.
model: package://fourier_robot_descriptions/assets/urdf/fourier_left_hand_12dof.urdf
mode: vector

# Keypoint pairs: robot (task - origin) ~ scale * R (human b - human a).  human_to_robot_rpy maps the human wrist
# frame (x to the fingertips, y to the thumb side, z dorsal) onto the robot root frame; it and the scale are the
# rotation and size that best match the human's open-hand fingertip vectors to the robot's at joint zero
# (hand_retarget.fitting.fit_frame; see docs/robot_hands.md, "Frame and scale");
# a left hand, driven by the right human hand mirrored (human_mirror: true; fitted with mirror=True).
vector:
  human_to_robot_rpy: [2.9271, 1.4737, -1.7933]
  human_mirror: true
  start: mid
  smoothness: 1.0e-4
  max_nfev: 40
  pairs:
    - {origin: L_hand_base_link, task: L_index_tip_link, human: [wrist, index_tip], scale: 0.967}
    - {origin: L_hand_base_link, task: L_middle_tip_link, human: [wrist, middle_tip], scale: 0.967}
    - {origin: L_hand_base_link, task: L_ring_tip_link, human: [wrist, ring_tip], scale: 0.967}
    - {origin: L_hand_base_link, task: L_pinky_tip_link, human: [wrist, pinky_tip], scale: 0.967}
    - {origin: L_hand_base_link, task: L_thumb_tip_link, human: [wrist, thumb_tip], scale: 0.967}
    - {origin: L_thumb_tip_link, task: L_index_tip_link, human: [thumb_tip, index_tip], scale: 0.967, weight: 1.5}
    - {origin: L_thumb_tip_link, task: L_middle_tip_link, human: [thumb_tip, middle_tip], scale: 0.967, weight: 1.5}
    - {origin: L_thumb_tip_link, task: L_ring_tip_link, human: [thumb_tip, ring_tip], scale: 0.967, weight: 1.5}
    - {origin: L_thumb_tip_link, task: L_pinky_tip_link, human: [thumb_tip, pinky_tip], scale: 0.967, weight: 1.5}

safety:
  safe_pose: {}
  v_max: {}
  v_max_default: 4.0
  v_max_scale: 1.0
  input_timeout: 0.25
  safe_pose_after: 1.0
  ramp_speed: 0.25
  max_dt: 0.1
  rate_hz: 50.0
