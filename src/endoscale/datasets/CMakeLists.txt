# The dataset layout of the project (synth_layout.h) and the converters of SCARED and Hamlyn to it.
endoscale_library(NAME datasets
  SRCS synth_layout.cc dataset_readers.cc
  HDRS synth_layout.h dataset_readers.h
  DEPS endoscale::core
  PRIVATE_DEPS endoscale::io opencv_core opencv_imgcodecs opencv_videoio
               nlohmann_json::nlohmann_json)

endoscale_test(NAME datasets_dataset_readers_test SRCS dataset_readers_test.cc
               DEPS endoscale::datasets opencv_imgcodecs opencv_videoio)
