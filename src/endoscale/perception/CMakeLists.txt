endoscale_library(NAME perception
  SRCS instrument_mask.cc shaft_edges.cc edge_refine.cc color_segmenter.cc components.cc
       binary_morphology.cc
  HDRS instrument_mask.h shaft_edges.h edge_refine.h color_segmenter.h components.h
       binary_morphology.h
  DEPS endoscale::core endoscale::geometry opencv_core
  PRIVATE_DEPS opencv_imgproc)

endoscale_test(NAME perception_instrument_mask_test SRCS instrument_mask_test.cc
               DEPS endoscale::perception)
endoscale_test(NAME perception_binary_morphology_test SRCS binary_morphology_test.cc
               DEPS endoscale::perception opencv_imgproc)
endoscale_test(NAME perception_shaft_edges_test SRCS shaft_edges_test.cc
               DEPS endoscale::perception endoscale::synth)

# Segmentation back-ends behind one interface (links LibTorch for UNet11).
endoscale_library(NAME segmentation
  SRCS segmenter.cc unet11_network.cc lite_unet.cc
  HDRS segmenter.h unet11_network.h lite_unet.h
  DEPS endoscale::perception endoscale::checkpoint opencv_core
  PRIVATE_DEPS opencv_imgproc)

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME perception_make_unet11_fixture
           COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_unet11_fixture.py
                   ${CMAKE_CURRENT_BINARY_DIR}/unet11_fixture)
  set_tests_properties(perception_make_unet11_fixture PROPERTIES FIXTURES_SETUP unet11)
endif()
endoscale_test(NAME perception_segmenter_test SRCS segmenter_test.cc
               DEPS endoscale::segmentation endoscale::io endoscale::synth opencv_imgcodecs
               FIXTURE unet11
               DEFINITIONS ENDOSCALE_UNET11_FIXTURE="${CMAKE_CURRENT_BINARY_DIR}/unet11_fixture")
