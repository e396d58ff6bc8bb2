# Default parameters of the carver node (ros2 run hand_carver carver --ros-args --params-file this file);
# hand-carve --params accepts the same file.  See src/hand_carver/README.md for every parameter.
carver:
  ros__parameters:
    num_cameras: 8
    namespace: /hand
    rig_file: ""
    image_qos: sensor          # sensor (best effort) | reliable (lock-step replay)
    image_queue_depth: 50
    sync:
      mode: exact              # exact | approximate
      slop: 0.005
      timeout: 1.0
      queue_size: 30
    workspace:
      centre: [0.0, 0.0, 0.0]
      size: [0.256, 0.256, 0.256]
    leaf_size: 0.002
    max_misses: 0
    min_views: 2
    out_of_view: carve         # carve | ignore
    publish_surface: false
    silhouette:
      method: mask             # mask | background | color
      threshold: 127.0
      open_ksize: 0
      close_ksize: 0
      min_blob_area: 0
