add_executable(pose_bench pose_bench.cc)
target_link_libraries(pose_bench PRIVATE endoscale::eval endoscale::pose endoscale::synth
                      benchmark::benchmark)

add_executable(depth_bench depth_bench.cc)
target_link_libraries(depth_bench PRIVATE endoscale::depth benchmark::benchmark)

add_executable(pipeline_bench pipeline_bench.cc)
target_link_libraries(pipeline_bench PRIVATE endoscale::run endoscale::synth opencv_imgcodecs)

add_executable(segment_quality segment_quality.cc)
target_link_libraries(segment_quality PRIVATE endoscale::segmentation endoscale::pose
                      opencv_imgcodecs)

add_executable(segment_bench segment_bench.cc)
target_link_libraries(segment_bench PRIVATE endoscale::segmentation benchmark::benchmark)

add_executable(synth_bench synth_bench.cc)
target_link_libraries(synth_bench PRIVATE endoscale::synth endoscale::io benchmark::benchmark)

add_executable(rendered_pose_table rendered_pose_table.cc)
target_link_libraries(rendered_pose_table PRIVATE endoscale::eval)

add_executable(segment_dataset_quality segment_dataset_quality.cc)
target_link_libraries(segment_dataset_quality PRIVATE endoscale::segmentation endoscale::synth
                      endoscale::pose opencv_imgcodecs)

add_executable(train_depth_bench train_depth_bench.cc)
target_link_libraries(train_depth_bench PRIVATE endoscale::train CLI11::CLI11)

add_executable(color_segmenter_bench color_segmenter_bench.cc)
target_link_libraries(color_segmenter_bench PRIVATE endoscale::segmentation endoscale::synth
                      opencv_imgcodecs opencv_imgproc)

add_executable(scale_sample_bias scale_sample_bias.cc)
target_link_libraries(scale_sample_bias PRIVATE endoscale::depth endoscale::synth
                      endoscale::record opencv_imgcodecs opencv_imgproc)

add_executable(pose_uncertainty_coverage pose_uncertainty_coverage.cc)
target_link_libraries(pose_uncertainty_coverage PRIVATE endoscale::eval)
