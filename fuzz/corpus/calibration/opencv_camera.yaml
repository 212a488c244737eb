%YAML:1.0
---
# Left camera of SCARED dataset 1 (values from scared_stereo_calib.json), as an OpenCV
# calibration tool writes a monocular result.
image_width: 1280
image_height: 1024
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1035.30811, 0., 596.955017, 0., 1035.08765, 520.410034, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -5.95157442e-04, -5.46629308e-04, 0., 0., 1.82959007e-03 ]
