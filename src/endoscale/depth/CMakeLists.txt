endoscale_library(NAME depth
  SRCS relative_depth.cc monodepth2_network.cc guided_fusion.cc
  HDRS relative_depth.h monodepth2_network.h guided_fusion.h
  DEPS endoscale::core endoscale::checkpoint opencv_core
  PRIVATE_DEPS opencv_imgproc opencv_dnn opencv_ximgproc spdlog::spdlog)
