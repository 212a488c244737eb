endoscale_library(NAME io
  SRCS files.cc
  HDRS files.h
  DEPS endoscale::core opencv_core
  PRIVATE_DEPS opencv_imgcodecs)

endoscale_test(NAME io_files_test SRCS files_test.cc DEPS endoscale::io)
