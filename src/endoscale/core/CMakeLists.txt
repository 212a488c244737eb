endoscale_library(NAME core
  SRCS status.cc errors.cc statistics.cc threads.cc progress.cc camera.cc calibration_io.cc
       models.cc
  HDRS status.h errors.h statistics.h threads.h progress.h timing.h camera.h calibration_io.h
       models.h
  DEPS Eigen3::Eigen tl::expected opencv_core
  PRIVATE_DEPS opencv_calib3d)
target_compile_definitions(endoscale_core PRIVATE
  ENDOSCALE_INSTALLED_MODELS_DIR="${CMAKE_INSTALL_FULL_DATADIR}/endoscale/models"
  ENDOSCALE_SOURCE_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")

endoscale_test(NAME core_camera_test SRCS camera_test.cc DEPS endoscale::core)
endoscale_test(NAME core_calibration_io_test SRCS calibration_io_test.cc DEPS endoscale::core)
endoscale_test(NAME core_statistics_test SRCS statistics_test.cc DEPS endoscale::core)
