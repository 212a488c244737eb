# Segmenters behind one interface: the colour segmenter, TernausNet UNet11 and the lite U-Net
# (links LibTorch for the networks).
endoscale_library(NAME segmentation
  SRCS segmenter.cc color_segmenter.cc unet11_network.cc lite_unet.cc
  HDRS segmenter.h color_segmenter.h unet11_network.h lite_unet.h
  DEPS endoscale::perception endoscale::checkpoint opencv_core
  PRIVATE_DEPS opencv_imgproc)

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME segmentation_make_unet11_fixture
           COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_unet11_fixture.py
                   ${CMAKE_CURRENT_BINARY_DIR}/unet11_fixture)
  set_tests_properties(segmentation_make_unet11_fixture PROPERTIES FIXTURES_SETUP unet11)
endif()
endoscale_test(NAME segmentation_segmenter_test SRCS segmenter_test.cc
               DEPS endoscale::segmentation endoscale::io endoscale::synth opencv_imgcodecs
               FIXTURE unet11
               DEFINITIONS ENDOSCALE_UNET11_FIXTURE="${CMAKE_CURRENT_BINARY_DIR}/unet11_fixture")
endoscale_test(NAME segmentation_color_segmenter_test SRCS color_segmenter_test.cc
               DEPS endoscale::segmentation opencv_imgproc)
