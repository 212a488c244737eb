endoscale_library(NAME depth
  SRCS relative_depth.cc monodepth2_layout.cc monodepth2_network.cc monodepth2_int8.cc
       int8_calibration.cc guided_fusion.cc depth_estimator.cc
  HDRS relative_depth.h monodepth2_layout.h monodepth2_network.h monodepth2_int8.h
       int8_calibration.h guided_fusion.h depth_estimator.h
  DEPS endoscale::core endoscale::checkpoint opencv_core
  PRIVATE_DEPS endoscale::io opencv_imgproc opencv_dnn opencv_ximgproc
               nlohmann_json::nlohmann_json)

if(ENDOSCALE_BUILD_TESTS)
  # Random Monodepth2 weights under the official names, both checkpoint formats, PyTorch's
  # outputs, TorchScript and ONNX exports: generated at test time (about 120 MB, 5 s).
  set(md2_fixture ${CMAKE_CURRENT_BINARY_DIR}/monodepth2_fixture)
  add_test(NAME depth_make_monodepth2_fixture
           COMMAND ${ENDOSCALE_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/testdata/make_monodepth2_fixture.py
                   ${md2_fixture})
  set_tests_properties(depth_make_monodepth2_fixture PROPERTIES FIXTURES_SETUP monodepth2)
endif()
endoscale_test(NAME depth_monodepth2_test SRCS monodepth2_network_test.cc
               DEPS endoscale::depth endoscale::io opencv_imgcodecs
               FIXTURE monodepth2
               DEFINITIONS ENDOSCALE_MONODEPTH2_FIXTURE="${CMAKE_CURRENT_BINARY_DIR}/monodepth2_fixture")
endoscale_test(NAME depth_guided_fusion_test SRCS guided_fusion_test.cc DEPS endoscale::depth)
