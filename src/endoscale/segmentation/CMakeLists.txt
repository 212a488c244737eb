# Segmenters behind one interface: the colour segmenter, TernausNet UNet11 and the lite U-Net
# (links LibTorch for the networks).
endoscale_library(NAME segmentation
  SRCS segmenter.cc color_segmenter.cc ternaus_networks.cc lite_unet.cc
  HDRS segmenter.h color_segmenter.h ternaus_networks.h lite_unet.h
  DEPS endoscale::perception endoscale::checkpoint opencv_core
  PRIVATE_DEPS opencv_imgproc)

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME segmentation_make_ternaus_fixtures
           COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_ternaus_fixtures.py
                   ${CMAKE_CURRENT_BINARY_DIR}/ternaus_fixtures)
  set_tests_properties(segmentation_make_ternaus_fixtures PROPERTIES FIXTURES_SETUP ternaus)
endif()
endoscale_test(NAME segmentation_segmenter_test SRCS segmenter_test.cc
               DEPS endoscale::segmentation endoscale::io endoscale::synth opencv_imgcodecs
                    opencv_imgproc
               FIXTURE ternaus
               DEFINITIONS ENDOSCALE_TERNAUS_FIXTURES="${CMAKE_CURRENT_BINARY_DIR}/ternaus_fixtures")
endoscale_test(NAME segmentation_color_segmenter_test SRCS color_segmenter_test.cc
               DEPS endoscale::segmentation opencv_imgproc)
