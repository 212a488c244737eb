endoscale_library(NAME geometry
  SRCS line2d.cc cylinder.cc scale_fit.cc axis_uncertainty.cc shaft_depth_profile.cc
  HDRS line2d.h cylinder.h scale_fit.h axis_uncertainty.h shaft_depth_profile.h
  DEPS endoscale::core Eigen3::Eigen)

endoscale_test(NAME geometry_line2d_test SRCS line2d_test.cc DEPS endoscale::geometry)
endoscale_test(NAME geometry_cylinder_test SRCS cylinder_test.cc DEPS endoscale::geometry)
endoscale_test(NAME geometry_scale_fit_test SRCS scale_fit_test.cc DEPS endoscale::geometry)
endoscale_test(NAME geometry_axis_uncertainty_test SRCS axis_uncertainty_test.cc
               DEPS endoscale::geometry)
endoscale_test(NAME geometry_shaft_depth_profile_test SRCS shaft_depth_profile_test.cc
               DEPS endoscale::geometry)
