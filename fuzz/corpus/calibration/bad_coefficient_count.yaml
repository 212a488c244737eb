image_width: 640
image_height: 512
camera_matrix:
  rows: 3
  cols: 3
  data: [500, 0, 320, 0, 500, 256, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 3
  data: [0.1, 0.01, 0.001]
