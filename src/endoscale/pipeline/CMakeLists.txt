endoscale_library(NAME pipeline
  SRCS instrument_pose.cc pose_record.cc metric_depth.cc
  HDRS instrument_pose.h pose_record.h metric_depth.h
  DEPS endoscale::core endoscale::geometry endoscale::perception opencv_core
       nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_imgproc)

endoscale_test(NAME pipeline_instrument_pose_test SRCS instrument_pose_test.cc
               DEPS endoscale::pipeline endoscale::synth endoscale::eval opencv_imgproc)
endoscale_test(NAME pipeline_metric_depth_test SRCS metric_depth_test.cc
               DEPS endoscale::pipeline endoscale::synth endoscale::eval)

# The whole per-frame / per-video pipeline (links the depth networks: LibTorch).
endoscale_library(NAME run
  SRCS frame_outputs.cc run_pipeline.cc
  HDRS frame_outputs.h run_pipeline.h
  DEPS endoscale::pipeline endoscale::depth endoscale::segmentation endoscale::io opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)
endoscale_test(NAME pipeline_run_test SRCS run_pipeline_test.cc
               DEPS endoscale::run endoscale::synth endoscale::eval opencv_imgcodecs opencv_videoio)
