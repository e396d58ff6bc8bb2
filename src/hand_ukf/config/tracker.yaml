# Default parameters of `hand_ukf tracker` (generated from hand_ukf.config.TrackerConfig; see src/hand_ukf/README.md).
# Use: ros2 run hand_ukf tracker --ros-args --params-file src/hand_ukf/config/tracker.yaml
hand_ukf_tracker:
  ros__parameters:
    profile: ""            # profile YAML path or built-in name; empty = wait for /hand/user_model
    profile_timeout: 5.0     # s: fail at start without a profile after this long
    frame_id: world
    publish_markers: true
    rig_file: ""           # rig YAML for observation: silhouette; empty = the camera_info/pose topics
    num_cameras: 8           # cameras to collect from the topics when rig_file is empty
    frequency: 30.0
    sensor_timeout: 0.5
    max_dt: 0.5
    jump_back: 1.0
    alpha: 0.1
    beta: 2.0
    kappa: 0.0
    q_translation: [1.0e-05, 0.001, 0.2]
    q_rotation: [0.0005, 0.05, 5.0]
    q_joints: [0.01, 0.3, 30.0]
    p0_translation: [0.0001, 0.001, 0.01]
    p0_rotation: [0.01, 0.05, 0.5]
    p0_joints: [0.02, 0.1, 1.0]
    jitter: 1.0e-12
    dof_set: default
    observation: silhouette
    model_samples: 100
    min_per_link: 10
    voxel_samples: 160
    k_links: 3
    grid_cell: 0.004
    grid_margin: 0.012
    max_distance: 0.02
    voxel_cap: 0.006
    voxel_source: all
    surface: capsules
    sigma_model: 0.004
    sigma_voxel: 0.004
    thesis_samples: 400
    silhouette_width: 200      # observation: silhouette (needs rig_file or the camera topics)
    silhouette_samples: 200
    silhouette_coverage: 250
    silhouette_cap: 100.0
    sigma_silhouette: 0.5
    silhouette_shrink: 1.0
    silhouette_source: grid
    nis_window: 30
    nis_threshold: 8.0
    init_min_voxels: 200
    seed: 0
