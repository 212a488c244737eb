# The frame pipeline: metric depth from poses and relative depth, the scale filter, the run over
# images / folders / videos and its outputs (links the depth networks: LibTorch).
endoscale_library(NAME run
  SRCS metric_depth.cc frame_outputs.cc frame_source.cc frame_inputs.cc run_settings.cc
       frame_step.cc frame_writer.cc run_summary.cc run_pipeline.cc frame_pipeline.cc
       option_names.cc
  HDRS metric_depth.h frame_outputs.h frame_source.h frame_inputs.h run_settings.h frame_step.h
       frame_writer.h run_summary.h run_pipeline.h frame_pipeline.h option_names.h
  DEPS endoscale::pose endoscale::depth endoscale::segmentation endoscale::io opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)

endoscale_test(NAME run_metric_depth_test SRCS metric_depth_test.cc
               DEPS endoscale::run endoscale::synth endoscale::metrics)
endoscale_test(NAME run_pipeline_test SRCS run_pipeline_test.cc
               DEPS endoscale::run endoscale::synth endoscale::metrics opencv_imgcodecs
                    opencv_imgproc opencv_videoio)
endoscale_test(NAME run_frame_outputs_test SRCS frame_outputs_test.cc
               DEPS endoscale::run endoscale::synth opencv_imgcodecs opencv_imgproc)
