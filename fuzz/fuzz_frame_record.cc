// The frame record `run --resume` and `eval` read back (record/frame_record.h), and synth's
// ground-truth record, from any bytes: JSON parsing, then the typed reader.

#include <cstdint>
#include <nlohmann/json.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/record/frame_record.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = endoscale::fuzz::WriteInput(data, size, "000000.json");
  try {
    const endoscale::FrameRecord record = endoscale::ReadFrameRecord(path);
    endoscale::RecordText(record);  // what was read can be written back
  } catch (const endoscale::InputError&) {
  }
  try {
    endoscale::ReadFrameTruthRecord(path);
  } catch (const endoscale::InputError&) {
  }
  return 0;
}
