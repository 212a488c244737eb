image_width: 1280
image_height: 1024
camera_name: scared_d1_left
camera_matrix:
  rows: 3
  cols: 3
  data: [1035.30811, 0, 596.955017, 0, 1035.08765, 520.410034, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [-0.000595157442, -0.000546629308, 0, 0, 0.00182959007]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1, 0, 0, 0, 1, 0, 0, 0, 1]
projection_matrix:
  rows: 3
  cols: 4
  data: [1035.30811, 0, 596.955017, 0, 0, 1035.08765, 520.410034, 0, 0, 0, 1, 0]
