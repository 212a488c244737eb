image_width:.inf
image_height: 512
camera_matrix:
  rows: 3
  cols: 3
  data: [500, 0, 320, 0, 500, 256, 0, 0, 1]
distortioN_model: plumb_bob
distoruion_coefficients:
  ro]
