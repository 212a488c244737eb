endoscale_library(NAME datasets SRCS dataset_readers.cc HDRS dataset_readers.h DEPS
                      endoscale::core PRIVATE_DEPS endoscale::io endoscale::synth opencv_core
                          opencv_imgcodecs opencv_videoio)

    endoscale_test(NAME datasets_dataset_readers_test SRCS dataset_readers_test.cc DEPS
                       endoscale::datasets opencv_imgcodecs opencv_videoio)
