# Parameters of the carver node, generated from hand_carver.config by scripts/params.py (make params);
# do not edit: change the config dataclass and regenerate.  Use:
#   ros2 run hand_carver carver --ros-args --params-file src/hand_carver/config/carver.yaml
/**/carver:
  ros__parameters:
    # Cameras cam0..cam{N-1}. [1, 64]
    num_cameras: 8
    # Namespace of the camera topics and of the voxel output.
    namespace: /hand
    # Rig YAML (hand_msgs_py.camera) to use instead of the camera_info/pose topics; empty: the topics.
    rig_file: ''
    # YAML with a per-camera ``silhouettes: {cam2: {method: color, ...}}`` section; empty: none.
    config_file: ''
    # QoS of the image and camera_info subscriptions: ``sensor`` (best effort, live cameras) or ``reliable`` (lock-
    # step replay). One of: sensor, reliable.
    image_qos: sensor
    # Subscription depth of the image and camera_info topics. [1, 1000]
    image_queue_depth: 50
    # ``raw``: sensor_msgs/Image on ``{namespace}/cam{i}/image_raw``; ``compressed``: sensor_msgs/CompressedImage
    # (lossless PNG or run-length mono8, hand_carver.transport) on ``{namespace}/cam{i}/image_raw/compressed``. One
    # of: raw, compressed.
    image_transport: raw
    # ``exact``: frames join a set with exactly their stamp; ``approximate``: within ``slop`` of each other. One of:
    # exact, approximate.
    sync.mode: exact
    # s. Approximate mode: the largest spread of one set's stamps (a spread of exactly ``slop`` still joins; the
    # set's stamp is its oldest frame's). [0, 1]
    sync.slop: 0.005
    # s. An incomplete set is dropped this long after its first frame (wall clock live, bag time offline). (0, 60]
    sync.timeout: 1.0
    # Most incomplete sets pending at once; the oldest is dropped beyond. [1, 1000]
    sync.queue_size: 30
    # m. Centre of the carving box in ``world``.
    workspace.centre: [0.0, 0.0, 0.0]
    # m. Edges of the carving box along x, y, z (one number: a cube). (0, 10]
    workspace.size: [0.256, 0.256, 0.256]
    # m. Edge of the octree's leaf voxels (the voxel edge of every cloud). (0, 0.05]
    leaf_size: 0.002
    # Tolerance: a voxel survives outside at most this many silhouettes. [0, 64]
    max_misses: 0
    # A voxel must be seen by at least this many cameras. [1, 64]
    min_views: 2
    # A camera that does not see a voxel (outside its image or closer than ``near``): ``carve`` counts it as a miss
    # (strict visual hull), ``ignore`` leaves it out of the vote. One of: carve, ignore.
    out_of_view: carve
    # m. A voxel closer than this in front of a camera is not seen by it. (0, 1]
    near: 0.01
    # px. Safety margin of the octant rectangles of distorted (plumb_bob) cameras. [0, 50]
    distortion_margin_px: 2.0
    # ``mask``: the image is a silhouette (gray > ``threshold``); ``background``: subtraction against a learned or
    # loaded background; ``color``: a skin or chroma range. One of: mask, background, color.
    silhouette.method: mask
    # ``mask``: a gray value above this is hand. [0, 65535]
    silhouette.threshold: 127.0
    # ``background``: frames to learn the background from (the hand must be absent). [1, 10000]
    silhouette.bg_frames: 10
    # ``background``: a background image file instead of learning one; empty: learn.
    silhouette.bg_file: ''
    # ``std``: hand where ``|x - mean| > max(bg_k * std, bg_threshold)`` in any channel; ``absdiff``: where it
    # exceeds ``bg_threshold``. One of: std, absdiff.
    silhouette.bg_mode: std
    # ``background``, ``std`` mode: multiple of the per-pixel standard deviation. (0, 100]
    silhouette.bg_k: 3.0
    # ``background``: smallest difference from the background that counts as hand. [0, 65535]
    silhouette.bg_threshold: 25.0
    # ``color``: ``hsv`` (OpenCV ranges, H 0-179; a lower H above the upper H wraps around red) or ``ycrcb``. One
    # of: hsv, ycrcb.
    silhouette.color_space: hsv
    # ``color``: inclusive lower bound per channel. [0, 255]
    silhouette.lower: [0, 40, 60]
    # ``color``: inclusive upper bound per channel. [0, 255]
    silhouette.upper: [25, 255, 255]
    # px. Elliptical morphological opening kernel (0 = off). [0, 101]
    silhouette.open_ksize: 0
    # px. Elliptical morphological closing kernel, after the opening (0 = off). [0, 101]
    silhouette.close_ksize: 0
    # px. 8-connected blobs smaller than this are removed (0 = keep all). [0, 10000000]
    silhouette.min_blob_area: 0
    # px. ``[x, y, width, height]``: pixels outside are cleared; empty: the whole image. Declared as [0] (empty).
    silhouette.roi: [0]
    # One silhouette method per camera, overriding ``silhouette.method``; empty: every camera uses it. Declared as
    # [''] (empty).
    silhouette.methods: ['']
    # One background image per camera, overriding ``silhouette.bg_file``; empty: every camera uses it. Declared as
    # [''] (empty).
    silhouette.bg_files: ['']
    # Also publish the surface voxels (at least one empty face neighbour) on ``{namespace}/voxels_surface``.
    publish_surface: false
    # s. One warning per drop reason per this long (every drop is counted in /diagnostics). [0, 3600]
    warn_throttle_s: 5.0
    # s. Period of the /diagnostics message. (0, 60]
    diagnostics_period_s: 1.0
