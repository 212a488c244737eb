%YAML:1.0
---
# A pinhole camera for the 320x256 test images of the network fixtures.
image_width: 320
image_height: 256
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 280., 0., 159.5, 0., 280., 127.5, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
