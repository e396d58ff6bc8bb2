# Parameters of the camera node, generated from hand_rig.config by scripts/params.py (make params);
# do not edit: change the config dataclass and regenerate.  Use:
#   ros2 run hand_rig camera --ros-args --params-file src/hand_rig/config/camera.params.yaml
/**/camera:
  ros__parameters:
    # Path of the rig YAML (hand-rig-calib's, with a ``device`` key per camera); required.
    rig: ''
    # Image encoding published: ``mono8`` or ``bgr8``. One of: mono8, bgr8.
    encoding: bgr8
    # Hz. Capture sets per second (grab all, stamp, retrieve all). (0, 1000]
    rate_hz: 30.0
    # s. A camera that has not grabbed within this is missing from the set. (0, 60]
    grab_timeout_s: 0.5
    # s. First wait before reopening a failed device (doubling up to ``retry_max_s``). (0, 3600]
    retry_initial_s: 0.5
    # s. Longest wait between reopening attempts (at least ``retry_initial_s``). (0, 3600]
    retry_max_s: 10.0
    # Rewind a video file at its end instead of reporting it finished.
    loop_video: true
    # Namespace of the camera topics (absolute).
    namespace: /hand
    # s. Period of the /diagnostics message. (0, 60]
    diagnostics_period_s: 1.0
