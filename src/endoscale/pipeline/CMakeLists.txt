endoscale_library(NAME pipeline
  SRCS instrument_pose.cc pose_record.cc metric_depth.cc
  HDRS instrument_pose.h pose_record.h metric_depth.h
  DEPS endoscale::core endoscale::geometry endoscale::perception opencv_core
       nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_imgproc)

endoscale_test(NAME pipeline_instrument_pose_test SRCS instrument_pose_test.cc
               DEPS endoscale::pipeline endoscale::synth endoscale::eval)
endoscale_test(NAME pipeline_metric_depth_test SRCS metric_depth_test.cc
               DEPS endoscale::pipeline endoscale::synth endoscale::eval)
