# Masks, shaft edges and binary morphology: what the pose solver reads from a mask.
endoscale_library(NAME perception
  SRCS instrument_mask.cc shaft_edges.cc edge_refine.cc components.cc binary_morphology.cc
       field_stop.cc
  HDRS instrument_mask.h shaft_edges.h edge_refine.h components.h binary_morphology.h
       field_stop.h
  DEPS endoscale::core endoscale::geometry opencv_core
  PRIVATE_DEPS opencv_imgproc)

endoscale_test(NAME perception_instrument_mask_test SRCS instrument_mask_test.cc
               DEPS endoscale::perception)
endoscale_test(NAME perception_binary_morphology_test SRCS binary_morphology_test.cc
               DEPS endoscale::perception opencv_imgproc)
endoscale_test(NAME perception_shaft_edges_test SRCS shaft_edges_test.cc
               DEPS endoscale::perception endoscale::synth)
endoscale_test(NAME perception_field_stop_test SRCS field_stop_test.cc
               DEPS endoscale::perception opencv_imgproc)
