add_executable(endoscale main.cc pose_command.cc demo_command.cc)
target_link_libraries(endoscale PRIVATE endoscale::pipeline endoscale::eval endoscale::synth
                      endoscale::io endoscale::core CLI11::CLI11 nlohmann_json::nlohmann_json
                      opencv_imgcodecs opencv_imgproc)
target_compile_options(endoscale PRIVATE -Wall -Wextra)
install(TARGETS endoscale RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
