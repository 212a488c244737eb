endoscale_library(NAME io
  SRCS files.cc npy.cc output_folder.cc ply.cc relative_map.cc video_codec.cc
  HDRS files.h npy.h output_folder.h ply.h relative_map.h video_codec.h
  DEPS endoscale::core opencv_core
  PRIVATE_DEPS opencv_imgcodecs opencv_videoio)

endoscale_test(NAME io_files_test SRCS files_test.cc DEPS endoscale::io ZLIB::ZLIB)
endoscale_test(NAME io_npy_test SRCS npy_test.cc DEPS endoscale::io)
endoscale_test(NAME io_ply_test SRCS ply_test.cc DEPS endoscale::io)
endoscale_test(NAME io_output_folder_test SRCS output_folder_test.cc DEPS endoscale::io)
endoscale_test(NAME io_video_codec_test SRCS video_codec_test.cc DEPS endoscale::io opencv_imgproc)
