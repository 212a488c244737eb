#pragma once

// The activation ranges an int8 Monodepth2 encoder is quantized with, and their file. Static
// quantization fixes each quantized tensor's scale and zero point before inference: from the
// smallest and largest value the fp32 encoder gave on calibration frames (PyTorch's MinMax
// observer). The file lies beside the weights, `int8_ranges.json`, and names the encoder file
// it was made for (its digest), so that ranges of other weights are refused. Light header.

#include <map>
#include <string>
#include <utility>

namespace endoscale {

// Activation name -> (smallest, largest) value. Names (monodepth2_network.h's encoder):
// "input" (after the normalisation), "conv1" (after its ReLU), and per basic block
// "layerL.B.conv1" (after its ReLU), "layerL.B.conv2" (before the sum), "layerL.B.downsample",
// "layerL.B.out" (after the sum's ReLU).
using ActivationRanges = std::map<std::string, std::pair<float, float>>;

struct Int8Calibration {
  ActivationRanges ranges;
  std::string encoder_digest;  // FileDigest of the encoder.pth the ranges were recorded on
  int images = 0;              // how many frames (and sizes) were seen
  std::string sizes;           // the network input sizes, "320x256,480x384"
  // The input normalisation the ranges were recorded under ("monodepth2" | "none"): the
  // input's range, and every range after it, depend on it.
  std::string normalization = "monodepth2";
};

inline constexpr const char* kInt8RangesFile = "int8_ranges.json";

// Reads `path`. Throws InputError naming the file for one that is missing, not JSON, of
// another format, or with a range whose smallest value exceeds its largest.
Int8Calibration ReadInt8Calibration(const std::string& path);

// Writes `calibration` to `path` (atomically). Throws InputError when it cannot be written.
void WriteInt8Calibration(const std::string& path, const Int8Calibration& calibration);

// Widens `into` to cover `range` under `name`.
void WidenRange(ActivationRanges& into, const std::string& name, float lo, float hi);

}  // namespace endoscale
