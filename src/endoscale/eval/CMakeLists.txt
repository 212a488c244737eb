endoscale_library(NAME eval
  SRCS depth_evaluation.cc pose_protocol.cc dataset_benchmark.cc report.cc
  HDRS depth_evaluation.h pose_protocol.h dataset_benchmark.h report.h
  DEPS endoscale::core endoscale::metrics endoscale::pose endoscale::run endoscale::datasets
       endoscale::segmentation endoscale::synth Eigen3::Eigen
  PRIVATE_DEPS endoscale::io endoscale::record opencv_core opencv_imgcodecs opencv_imgproc opencv_videoio
               nlohmann_json::nlohmann_json)

endoscale_test(NAME eval_pose_protocol_test SRCS pose_protocol_test.cc DEPS endoscale::eval)
endoscale_test(NAME eval_dataset_benchmark_test SRCS dataset_benchmark_test.cc depth_evaluation_test.cc
               DEPS endoscale::eval endoscale::synth opencv_imgcodecs)
