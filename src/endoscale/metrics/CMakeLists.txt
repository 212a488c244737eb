# Depth metrics and pose errors: a leaf, for evaluation and training alike.
endoscale_library(NAME metrics
  SRCS depth_metrics.cc pose_errors.cc
  HDRS depth_metrics.h pose_errors.h
  DEPS endoscale::core Eigen3::Eigen opencv_imgproc)

endoscale_test(NAME metrics_depth_metrics_test SRCS depth_metrics_test.cc
               DEPS endoscale::metrics opencv_core)
endoscale_test(NAME metrics_pose_errors_test SRCS pose_errors_test.cc DEPS endoscale::metrics)
