image_width: 640
image_height: 512
camera_name: wide
camera_matrix:
  rows: 3
  cols: 3
  data: [420, 0, 319.5, 0, 420, 255.5, 0, 0, 1]
distortion_model: equidistant
distortion_coefficients:
  rows: 1
  cols: 4
  data: [-0.05, 0.01, -0.002, 0.0004]
