# ROS params for the whole graph: hand-launch and hand-eval start every node with
#   --ros-args --params-file src/hand_eval/config/graph.yaml   (installed: share/hand_eval/config/graph.yaml)
# Keys use the `/**/<node>` wildcard so the file also works under `hand-launch --namespace NS`.
# Values here are the live-camera defaults; hand-eval adds `-p use_sim_time:=true` and `carver image_qos:=reliable`
# for replay.  The full parameter tables are in each package's README (and the top README).

/**/carver:
  ros__parameters:
    num_cameras: 8
    namespace: /hand
    rig_file: ""                 # empty: take intrinsics/extrinsics from camera_info and the latched pose topics
    sync.mode: exact             # exact | approximate stamp matching of the camera images
    sync.slop: 0.005             # s, approximate mode
    sync.timeout: 1.0            # s before an incomplete set is dropped
    sync.queue_size: 30
    image_qos: sensor            # sensor (best effort, live cameras) | reliable (replay)
    image_queue_depth: 50
    workspace.centre: [0.0, 0.0, 0.0]
    workspace.size: [0.256, 0.256, 0.256]
    leaf_size: 0.002             # m, octree leaf edge
    max_misses: 0
    min_views: 2
    out_of_view: carve
    publish_surface: false
    diagnostics_period_s: 1.0

/**/hand_ukf_tracker:            # the `tracker` console script's node name
  ros__parameters:
    profile: user1               # built-in name, `generic`, or a profile YAML path (hand-eval --profile sets it)
    profile_timeout: 5.0         # s to wait for /hand/user_model when `profile` is empty
    frame_id: world
    publish_markers: true
    frequency: 30.0              # Hz, nominal input rate (process model dt)
    sensor_timeout: 0.5          # s without voxels before tracking_ok goes false
    dof_set: default             # default (16 local angles) | thesis (12) | comma list of joint names
    observation: silhouette      # silhouette (needs the rig: camera_info + pose topics, or rig_file) | ours | thesis
    model_samples: 100
    voxel_samples: 160
    sigma_model: 0.004
    sigma_voxel: 0.004
    init_min_voxels: 200
    seed: 0

/**/retargeter:
  ros__parameters:
    robot: allegro_like          # allegro_like | five_finger (src/hand_retarget/config/*.yaml)
    mode: ""                     # empty: the robot config's mode (joint_map | vector)
    profile: user1               # vector mode: the hand profile
    backend: lm
    publish_trajectory: false

/**/calibrator:                  # started only with `hand-launch --with-calibrator`; services ~/start ~/finish ~/cancel
  ros__parameters:
    voxels_topic: /hand/voxels
    user_model_topic: /hand/user_model
    profile_dir: profiles
    profile_name: user
    overwrite: false
    rate_hz: 15.0
    max_session_frames: 3000
    diagnostics_period_s: 1.0
