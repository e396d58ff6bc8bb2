# Parameters of the hand_ukf_tracker node, generated from hand_ukf.config by scripts/params.py (make params);
# do not edit: change the config dataclass and regenerate.  Use:
#   ros2 run hand_ukf tracker --ros-args --params-file src/hand_ukf/config/tracker.yaml
/**/hand_ukf_tracker:
  ros__parameters:
    # A profile YAML path or a built-in name (user1, user2, user3, child); empty: the latched /hand/user_model.
    profile: ''
    # s. Without a profile from either source for this long the node fails at start, (0, 3600].
    profile_timeout: 5.0
    # Frame of the published wrist pose and markers.
    frame_id: world
    # Publish /hand/markers (skeleton LINE_LIST and keypoint SPHERE_LIST).
    publish_markers: true
    # A rig YAML (hand_msgs_py.camera.load_rig) for an observation that needs the cameras; empty: assemble the rig
    # from /hand/cam{i}/camera_info and the latched /hand/cam{i}/pose.
    rig_file: ''
    # Cameras to assemble from the topics when rig_file is empty, [1, 64].
    num_cameras: 8
    # m. Voxels farther than this outside the contract's workspace box are dropped before the estimator (counted as
    # points_outside_workspace), [0, 10].
    workspace_margin: 0.064
    # ``silhouette`` (default: rationed model samples against the voxels + silhouette coverage in every camera;
    # needs the camera rig), ``ours`` (rationed samples + the voxel -> model term: voxels only, no rig) or
    # ``thesis`` (the thesis's fixed surface sample, for the ablation). One of: silhouette, ours, thesis.
    observation: silhouette
    # Model surface samples shared out over the links by area (the per-link floor, doubled fingertips and tip caps
    # add to it: 310 samples with the defaults and the capsule model), [20, 5000].
    model_samples: 100
    # Samples every link gets at least, [1, 100].
    min_per_link: 10
    # Voxels drawn per frame for the voxel -> model term of ``ours`` (0 disables it; ``silhouette`` replaces this
    # term by its coverage term), [0, 5000].
    voxel_samples: 160
    # Candidate capsules per drawn voxel or silhouette coverage pixel (its nearest at the predicted mean), [1, 24].
    k_links: 3
    # m. Cell of the per-frame distance field (at least the voxel size), [0.001, 0.02].
    grid_cell: 0.004
    # m. Margin of the distance field around the cloud, [0, 0.2].
    grid_margin: 0.012
    # m. Soft cap c of every model -> voxel distance (c tanh(d / c)), [0.002, 0.2].
    max_distance: 0.02
    # m. Soft cap of the voxel -> model distances (small: phantom hull volume must not pull), [0.001, 0.2].
    voxel_cap: 0.006
    # Where the voxel term draws its voxels: ``medial`` (ridge of the hull's inside distance) or ``all``. One of:
    # medial, all.
    voxel_source: all
    # Model samples on ``capsules`` (from the profile's link lengths and girths) or on the profile's calibrated
    # surface (``profile``, when it has one). One of: capsules, profile.
    surface: capsules
    # m. Measurement noise std of one model-sample distance, (0, 0.1].
    sigma_model: 0.004
    # m. Measurement noise std of one voxel distance, (0, 0.1].
    sigma_voxel: 0.004
    # Samples of the thesis observation (400 with the calibrated model, thesis Sec. 4.5.2), [20, 5000].
    thesis_samples: 400
    # px. Width of the downsampled silhouette images of the ``silhouette`` observation, [16, 4096].
    silhouette_width: 200
    # Model samples (an even subset of the model term's) projected into every camera (0 disables the model ->
    # silhouette part), [0, 5000].
    silhouette_samples: 200
    # Silhouette pixels per camera per frame that a projected capsule must cover (0 disables), [0, 1000].
    silhouette_coverage: 250
    # px. Soft cap of the silhouette distances; large by default: a silhouette pixel far from every capsule is a
    # finger the model has not followed, and a capped distance would have no gradient to pull it back, [0.5, 1000].
    silhouette_cap: 100.0
    # px. Measurement noise std of one silhouette distance, (0, 100].
    sigma_silhouette: 0.5
    # Where the silhouette term's model samples sit between the capsule axis (0) and its surface (1): below 1 a
    # calibrated girth that is too big does not push them outside the true silhouettes, [0, 1].
    silhouette_shrink: 1.0
    # What is projected to form the hull's silhouettes: the surface ``voxels`` of the cloud, or the surface cells of
    # the distance field's ``grid`` (``grid_cell``: fewer points, silhouettes up to half a cell fatter). One of:
    # voxels, grid.
    silhouette_source: grid
    # Seed of the per-frame voxel and pixel draws and of the initialization (deterministic replays), [0,
    # 2147483647].
    seed: 0
    # Hz. Expected voxel rate: the dt of the very first prediction, (0, 1000].
    frequency: 30.0
    # s, on the node clock (wall time live, /clock with use_sim_time). Without voxels for this long the node
    # publishes tracking_ok = false (its watchdog checks four times per sensor_timeout), (0, 60].
    sensor_timeout: 0.5
    # s. A forward gap between stamps longer than this ends the motion model: a prediction over it is meaningless,
    # so the filter restarts (see ``restart_gap``), (0, 10].
    max_dt: 0.5
    # s. A gap longer than ``max_dt`` but not longer than this restarts the filter at its last pose (rates zero,
    # covariance P0; the loss test re-initializes if the hand is no longer there) instead of searching the cloud
    # again: the gaps that a busy machine makes (frames dropped while an initialization ran) cost one update, not
    # another initialization that makes the next gap. A longer gap, or 0, re-initializes from the cloud. Range [0,
    # 3600].
    restart_gap: 3.0
    # s. A stamp older than the last by more than this is a time jump (a bag looping): the filter resets. Older by
    # less (or equal, a duplicate) is an out-of-order input: ignored and counted. Range [0, 3600].
    jump_back: 1.0
    # Sigma-point spread, (0, 1].
    alpha: 0.1
    # Prior-distribution parameter (2 for a Gaussian), [0, 10].
    beta: 2.0
    # Secondary scaling (n + kappa must be > 0), [-1000, 1000].
    kappa: 0.0
    # Process noise of the wrist position: (position m^2/s, velocity (m/s)^2/s, acceleration (m/s^2)^2/s), each in
    # [0, 1e6]. Range [0, 1000000].
    q_translation: [1.0e-05, 0.001, 0.2]
    # Process noise of roll, pitch, yaw: (rad^2/s, (rad/s)^2/s, (rad/s^2)^2/s), each in [0, 1e6]. Range [0,
    # 1000000].
    q_rotation: [0.0005, 0.05, 5.0]
    # Process noise of the joint angles: (rad^2/s, (rad/s)^2/s, (rad/s^2)^2/s), each in [0, 1e6]. Range [0,
    # 1000000].
    q_joints: [0.01, 0.3, 30.0]
    # Initial variance of the wrist position, velocity, acceleration (m^2, (m/s)^2, (m/s^2)^2), each in (0, 1e6].
    # Range (0, 1000000].
    p0_translation: [0.0001, 0.001, 0.01]
    # Initial variance of roll, pitch, yaw and their rates (rad^2, ...), each in (0, 1e6]. Range (0, 1000000].
    p0_rotation: [0.01, 0.05, 0.5]
    # Initial variance of the joint angles and their rates (rad^2, ...), each in (0, 1e6]. Range (0, 1000000].
    p0_joints: [0.02, 0.1, 1.0]
    # Added to P's diagonal after every step (keeps it strictly PD), [0, 1e-6]. Range [0, 1e-06].
    jitter: 1.0e-12
    # ``default`` (6 + 16), ``thesis`` (roll/pitch/yaw + 12), ``full`` (6 + 25) or a comma-separated list of names.
    dof_set: default
    # Frames in the NIS window of the divergence test, [1, 10000].
    nis_window: 30
    # Divergence when the window's mean NIS / m exceeds this, (0, 1e6]. Range (0, 1000000].
    nis_threshold: 8.0
    # Voxels a cloud needs to (re-)initialize from, [10, 1e7]. Range [10, 10000000].
    init_min_voxels: 200
    # The (re-)initialization also tries a closed fist (besides the open hand) and then, at the wrist found, every
    # combination of open and closed digits, keeping the pose that fits the cloud best: a hand that comes into view
    # in a fist or a counting gesture starts folded. False: open hand only (and the last joints held when re-
    # initializing).
    init_closed: true
    # Voxels a cloud needs to update the filter; a smaller (but non-empty) cloud cannot be a hand in view and is
    # used for prediction only (not ok, counted as ``implausible_clouds``), [1, 1e7]. Range [1, 10000000].
    min_update_voxels: 50
    # m^3. A cloud carving more volume than this (a hand's hull is well under 1 litre, a forearm in view adds about
    # 0.6) is not a hand: prediction only, counted as ``implausible_clouds``, (0, 1].
    max_cloud_volume: 0.004
    # m. The forearm crop (:mod:`hand_ukf.forearm`): once a forearm is in view, voxels more than this behind the
    # predicted wrist along the hand's proximal direction (the plane moved forward when the cloud reaches beyond the
    # model distally) are dropped before the observation (voxel and silhouette terms) and the (re-)initialization:
    # the hand model has no forearm. Small: a longer stub of forearm pulls the wrist toward the arm (chosen on the
    # population's tune split); 0 keeps every voxel, [0, 0.2].
    forearm_cut: 0.003
    # Post-fit residual (mean of residual^2 / R at the updated mean) above which a frame is updated again as an
    # iterated update from the prediction, with the ``maneuver_rates`` covariance added: the first update's
    # linearization at the prediction could not follow a fast motion, (0, 1e6]. Range (0, 1000000].
    iterate_gate: 0.3
    # Steps of the iterated update (each uses R x steps, so together they weigh the frame once; the candidates are
    # chosen again at each step's mean), [1, 20].
    iterate_steps: 4
    # Unknown velocity change over one frame that the iterated update allows (std): wrist position m/s, wrist
    # rotation rad/s, joints rad/s, each in [0, 1e3]. Range [0, 1000].
    maneuver_rates: [0.3, 3.0, 3.0]
    # Post-fit residual above which the estimate does not explain its cloud: tracking_ok is false for that frame
    # (status ``inconsistent``), [0.001, 1e6]. Range [0.001, 1000000].
    loss_gate: 1.0
    # Consecutive inconsistent frames after which the filter re-initializes (reset reason ``inconsistent``), [1,
    # 1000].
    loss_frames: 3
    # Factor on the filter's joint std in the published std. The filter weighs every residual as independent, but
    # neighbouring samples and pixels see the same hull error, so the effective number of observations is far
    # smaller and the posterior far too narrow (calibrated on a tune set of motions: see README), [1, 100].
    sigma_scale: 3.0
    # rad. Floor added in quadrature to every published joint std (model error the filter cannot see: the hull's
    # inflation, a calibrated profile off the true hand), [0, 1].
    sigma_floor: 0.0873
    # m. A wrist estimate this far outside the workspace box (the contract's capture volume) is a lost track: the
    # filter re-initializes (reset reason ``left_workspace``) instead of publishing it, [0, 1].
    wrist_workspace_margin: 0.064
