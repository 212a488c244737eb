# The PSM meshes are compiled into the library, so that `endoscale synth` needs no data files.
set(psm_mesh_files
  ${CMAKE_CURRENT_SOURCE_DIR}/meshes/tool_roll_link.STL
  ${CMAKE_CURRENT_SOURCE_DIR}/meshes/tool_gripper1_link_wide.obj
  ${CMAKE_CURRENT_SOURCE_DIR}/meshes/tool_gripper2_link_wide.obj)
set(psm_embedded ${CMAKE_CURRENT_BINARY_DIR}/psm_meshes_embedded.cc)
string(REPLACE ";" "|" psm_mesh_arg "${psm_mesh_files}")  # a list would split the command
add_custom_command(OUTPUT ${psm_embedded}
  COMMAND ${CMAKE_COMMAND} -DOUTPUT=${psm_embedded} -DFUNCTION=EmbeddedPsmFile
          "-DFILES=${psm_mesh_arg}" -P ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  DEPENDS ${psm_mesh_files} ${PROJECT_SOURCE_DIR}/cmake/EmbedFiles.cmake
  COMMENT "Embedding the PSM meshes" VERBATIM)

find_package(embree 3 REQUIRED)

endoscale_library(NAME synth
  SRCS analytic_scene.cc ray_cylinder.cc mesh.cc tissue.cc psm_meshes.cc ${psm_embedded}
       shaft_look.cc synth_sequence.cc endoscope_renderer.cc synth_dataset.cc
  HDRS analytic_scene.h ray_cylinder.h mesh.h tissue.h psm_meshes.h shaft_look.h synth_sequence.h
       endoscope_renderer.h synth_dataset.h
  DEPS endoscale::core endoscale::datasets Eigen3::Eigen opencv_core
  PRIVATE_DEPS embree opencv_imgproc endoscale::io endoscale::record nlohmann_json::nlohmann_json)

endoscale_test(NAME synth_analytic_scene_test SRCS analytic_scene_test.cc
               DEPS endoscale::synth endoscale::geometry)

# sqrt/exp without errno: lets the compiler inline them in the per-pixel shading (no change in
# results: the renderer never relies on errno).
set_source_files_properties(endoscope_renderer.cc PROPERTIES COMPILE_OPTIONS "-fno-math-errno")

endoscale_test(NAME synth_mesh_test SRCS mesh_test.cc DEPS endoscale::synth)
endoscale_test(NAME synth_tissue_test SRCS tissue_test.cc DEPS endoscale::synth opencv_core)
endoscale_test(NAME synth_shaft_look_test SRCS shaft_look_test.cc DEPS endoscale::synth)
endoscale_test(NAME synth_endoscope_renderer_test SRCS endoscope_renderer_test.cc
               DEPS endoscale::synth)
endoscale_test(NAME synth_dataset_test SRCS synth_dataset_test.cc
               DEPS endoscale::synth nlohmann_json::nlohmann_json opencv_imgcodecs)
