# The instrument pose solver (mask -> shaft edges -> axis, tip, uncertainty) and its record.
endoscale_library(NAME pose
  SRCS instrument_pose.cc pose_record.cc
  HDRS instrument_pose.h pose_record.h
  DEPS endoscale::core endoscale::geometry endoscale::perception opencv_core
       nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_imgproc)

endoscale_test(NAME pose_instrument_pose_test SRCS instrument_pose_test.cc
               DEPS endoscale::pose endoscale::synth endoscale::metrics opencv_imgproc)
