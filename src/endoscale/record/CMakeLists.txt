# The per-frame record (docs/DESIGN.md "The frame record"): one typed schema with its JSON
# reader and writer, for every command that writes or reads records.
endoscale_library(NAME record
  SRCS frame_record.cc
  HDRS frame_record.h
  DEPS endoscale::core endoscale::geometry Eigen3::Eigen nlohmann_json::nlohmann_json)

endoscale_test(NAME record_frame_record_test SRCS frame_record_test.cc
               DEPS endoscale::record nlohmann_json::nlohmann_json)
