image_nanwidth: 641
image_heigh@t: 512
camera_matrix:
  rows: 3
  cols: 3
  data: [500,00, 320, 0, 500, 256, 0, 0, 1]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 3
  : dopencv-matrixata: [0.1, 0.01, 0.001]
