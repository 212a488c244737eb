endoscale_library(NAME train
  SRCS losses.cc seg_training.cc monodepth2_model.cc depth_training.cc epoch_data.cc
  HDRS losses.h seg_training.h monodepth2_model.h depth_training.h
  DEPS endoscale::core endoscale::datasets endoscale::depth torch opencv_core
  PRIVATE_DEPS endoscale::segmentation endoscale::checkpoint endoscale::metrics endoscale::io
               opencv_imgcodecs opencv_imgproc opencv_calib3d opencv_video opencv_videoio)

if(ENDOSCALE_BUILD_TESTS)
  # Reference values from PyTorch (python3-torch), generated at test time (a few kB, 1 s).
  set(losses_fixture ${CMAKE_CURRENT_BINARY_DIR}/losses_fixture)
  add_test(NAME train_make_losses_fixture
           COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_losses_fixture.py
                   ${losses_fixture})
  set_tests_properties(train_make_losses_fixture PROPERTIES FIXTURES_SETUP train_losses)
endif()
endoscale_test(NAME train_losses_test SRCS losses_test.cc
               DEPS endoscale::train endoscale::io
               FIXTURE train_losses
               DEFINITIONS ENDOSCALE_LOSSES_FIXTURE="${CMAKE_CURRENT_BINARY_DIR}/losses_fixture")
endoscale_test(NAME train_seg_training_test SRCS seg_training_test.cc
               DEPS endoscale::train endoscale::segmentation endoscale::synth opencv_imgcodecs)
endoscale_test(NAME train_depth_training_test SRCS depth_training_test.cc
               DEPS endoscale::train endoscale::depth endoscale::io endoscale::synth opencv_videoio
               DEFINITIONS ENDOSCALE_PYTHON3="${ENDOSCALE_PYTHON3}"
                           ENDOSCALE_REFERENCE_SCRIPT="${CMAKE_CURRENT_SOURCE_DIR}/testdata/monodepth2_reference.py")
