endoscale_library(NAME checkpoint
  SRCS pickle.cc checkpoint.cc
  HDRS pickle.h checkpoint.h
  DEPS endoscale::core torch
  PRIVATE_DEPS ZLIB::ZLIB)

endoscale_test(NAME checkpoint_test SRCS checkpoint_test.cc
               DEPS endoscale::checkpoint nlohmann_json::nlohmann_json ZLIB::ZLIB)
