# The dataset layout of the project (synth_layout.h), the converters of SCARED and Hamlyn to it,
# and the sequences and splits a depth training reads from each layout.
endoscale_library(NAME datasets
  SRCS synth_layout.cc dataset_readers.cc layout_files.cc training_sequences.cc
  HDRS synth_layout.h dataset_readers.h training_sequences.h
  DEPS endoscale::core opencv_core
  PRIVATE_DEPS endoscale::io opencv_imgcodecs opencv_videoio nlohmann_json::nlohmann_json)

endoscale_test(NAME datasets_dataset_readers_test SRCS dataset_readers_test.cc
               DEPS endoscale::datasets opencv_imgcodecs opencv_videoio)
endoscale_test(NAME datasets_training_sequences_test SRCS training_sequences_test.cc
               DEPS endoscale::datasets opencv_imgcodecs opencv_videoio)
