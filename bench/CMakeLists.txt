add_executable(pose_bench pose_bench.cc)
target_link_libraries(pose_bench PRIVATE endoscale::eval endoscale::pipeline endoscale::synth
                      benchmark::benchmark)

add_executable(depth_bench depth_bench.cc)
target_link_libraries(depth_bench PRIVATE endoscale::depth benchmark::benchmark)
