# The instrument pose solver (mask -> shaft edges -> axis, tip, uncertainty), its tip
# strategies (one per file), the silhouette check, and its record.
endoscale_library(NAME pose
  SRCS instrument_pose.cc rim_tip.cc edge_end_tip.cc finish_change_tip.cc silhouette_check.cc
       pose_record.cc
  HDRS instrument_pose.h rim_tip.h edge_end_tip.h finish_change_tip.h silhouette_check.h
       pose_record.h
  DEPS endoscale::core endoscale::geometry endoscale::perception endoscale::record opencv_core
  PRIVATE_DEPS opencv_imgproc)

endoscale_test(NAME pose_instrument_pose_test SRCS instrument_pose_test.cc
               DEPS endoscale::pose endoscale::synth endoscale::metrics opencv_imgproc
                    nlohmann_json::nlohmann_json)
