add_executable(endoscale main.cc pose_command.cc demo_command.cc)
target_link_libraries(endoscale PRIVATE endoscale::pipeline endoscale::eval endoscale::synth
                      endoscale::io endoscale::core CLI11::CLI11 nlohmann_json::nlohmann_json
                      opencv_imgcodecs opencv_imgproc)
target_compile_options(endoscale PRIVATE -Wall -Wextra)
install(TARGETS endoscale RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(ENDOSCALE_BUILD_TESTS)
  add_test(NAME cli_help COMMAND endoscale --help)
  set_tests_properties(cli_help PROPERTIES PASS_REGULAR_EXPRESSION "pose.*demo|demo.*pose")
  add_test(NAME cli_pose_missing_mask
           COMMAND endoscale pose --mask missing.png
                   --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/opencv_camera.yaml)
  set_tests_properties(cli_pose_missing_mask PROPERTIES
                       PASS_REGULAR_EXPRESSION "endoscale pose: error: missing.png: file not found")
  add_test(NAME cli_pose_bad_calibration
           COMMAND endoscale pose --mask missing.png
                   --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/bad_negative_fx.yaml)
  set_tests_properties(cli_pose_bad_calibration PROPERTIES
                       PASS_REGULAR_EXPRESSION "camera_matrix: fx must be positive, got -3")
  add_test(NAME cli_pose_bad_radius
           COMMAND endoscale pose --mask missing.png --radius-mm -1
                   --camera ${PROJECT_SOURCE_DIR}/src/endoscale/core/testdata/opencv_camera.yaml)
  set_tests_properties(cli_pose_bad_radius PROPERTIES
                       PASS_REGULAR_EXPRESSION "--radius-mm: must be a positive number")
endif()
