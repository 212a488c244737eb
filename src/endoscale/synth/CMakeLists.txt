endoscale_library(NAME synth
  SRCS analytic_scene.cc
  HDRS analytic_scene.h
  DEPS endoscale::core Eigen3::Eigen opencv_core)

endoscale_test(NAME synth_analytic_scene_test SRCS analytic_scene_test.cc
               DEPS endoscale::synth endoscale::geometry)
