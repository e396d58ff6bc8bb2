# ROS parameters of `ros2 run hand_rig camera --ros-args --params-file camera.params.yaml`.
camera:
  ros__parameters:
    rig: rig.yaml            # rig YAML from hand-rig-calib, with a `device` key per camera
    encoding: bgr8           # mono8 | bgr8
    rate_hz: 30.0
    grab_timeout_s: 0.5
    retry_initial_s: 0.5
    retry_max_s: 10.0
    loop_video: true
    namespace: /hand
    diagnostics_period_s: 1.0
