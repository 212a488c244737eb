endoscale_library(NAME core
  SRCS status.cc errors.cc statistics.cc threads.cc progress.cc camera.cc calibration_io.cc
       models.cc version.cc ordered_worker.cc nearest_name.cc machine.cc
  HDRS status.h errors.h statistics.h threads.h progress.h timing.h camera.h calibration_io.h
       models.h version.h ordered_worker.h nearest_name.h machine.h
  DEPS Eigen3::Eigen tl::expected opencv_core
  PRIVATE_DEPS opencv_calib3d Threads::Threads)
# The version recorded in outputs: git describe at configure time, else the project's version.
execute_process(COMMAND git describe --always --dirty --tags
                WORKING_DIRECTORY ${PROJECT_SOURCE_DIR} OUTPUT_VARIABLE endoscale_git_describe
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE endoscale_git_rc)
if(endoscale_git_rc EQUAL 0 AND endoscale_git_describe)
  set(endoscale_version "${PROJECT_VERSION}+${endoscale_git_describe}")
else()
  set(endoscale_version "${PROJECT_VERSION}")
endif()
set_source_files_properties(version.cc PROPERTIES
                            COMPILE_DEFINITIONS ENDOSCALE_VERSION="${endoscale_version}")
target_compile_definitions(endoscale_core PRIVATE
  ENDOSCALE_INSTALLED_MODELS_DIR="${CMAKE_INSTALL_FULL_DATADIR}/endoscale/models"
  ENDOSCALE_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")

endoscale_test(NAME core_camera_test SRCS camera_test.cc DEPS endoscale::core)
endoscale_test(NAME core_calibration_io_test SRCS calibration_io_test.cc DEPS endoscale::core)
endoscale_test(NAME core_statistics_test SRCS statistics_test.cc DEPS endoscale::core)
endoscale_test(NAME core_nearest_name_test SRCS nearest_name_test.cc DEPS endoscale::core)
endoscale_test(NAME core_ordered_worker_test SRCS ordered_worker_test.cc DEPS endoscale::core)
endoscale_test(NAME core_threads_test SRCS threads_test.cc DEPS endoscale::core)
endoscale_test(NAME core_machine_test SRCS machine_test.cc DEPS endoscale::core)
