endoscale_library(NAME eval
  SRCS depth_metrics.cc depth_evaluation.cc pose_errors.cc pose_protocol.cc dataset_benchmark.cc
       report.cc
  HDRS depth_metrics.h depth_evaluation.h pose_errors.h pose_protocol.h dataset_benchmark.h
       report.h
  DEPS endoscale::core endoscale::pipeline endoscale::run endoscale::datasets endoscale::perception
       endoscale::segmentation endoscale::synth Eigen3::Eigen
  PRIVATE_DEPS endoscale::io opencv_core opencv_imgcodecs opencv_imgproc nlohmann_json::nlohmann_json)

endoscale_test(NAME eval_depth_metrics_test SRCS depth_metrics_test.cc DEPS endoscale::eval opencv_core)
endoscale_test(NAME eval_pose_errors_test SRCS pose_errors_test.cc DEPS endoscale::eval)
endoscale_test(NAME eval_pose_protocol_test SRCS pose_protocol_test.cc DEPS endoscale::eval)
endoscale_test(NAME eval_dataset_benchmark_test SRCS dataset_benchmark_test.cc
               DEPS endoscale::eval endoscale::synth opencv_imgcodecs)
