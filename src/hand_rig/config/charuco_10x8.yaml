# The ChArUco board of the benchmark and tests: 10 x 8 squares of 30 mm, 18 mm markers, 4x4 dictionary (40 markers).
# Print it at exactly this size (hand_rig.charuco.BoardSpec.board_image gives the image); measure the printed square.
squares_x: 10
squares_y: 8
square_length: 0.03
marker_length: 0.018
dictionary: DICT_4X4_50
legacy_pattern: false
