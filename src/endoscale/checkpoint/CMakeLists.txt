endoscale_library(NAME checkpoint
  SRCS pickle.cc checkpoint.cc device.cc
  HDRS pickle.h checkpoint.h device.h
  DEPS endoscale::core torch
  PRIVATE_DEPS ZLIB::ZLIB)

endoscale_test(NAME checkpoint_test SRCS checkpoint_test.cc device_test.cc
               DEPS endoscale::checkpoint nlohmann_json::nlohmann_json ZLIB::ZLIB)
