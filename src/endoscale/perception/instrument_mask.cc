#include "endoscale/perception/instrument_mask.h"

#include <algorithm>
#include <array>
#include <opencv2/imgproc.hpp>
#include <set>

#include "endoscale/core/errors.h"

namespace endoscale {

LabelMask InterpretMask(const cv::Mat& raw, const std::string& source) {
  if (raw.empty()) throw InputError(source, "mask is empty");
  if (raw.depth() != CV_8U) throw InputError(source, "mask must be 8-bit");
  cv::Mat single;
  if (raw.channels() == 1) {
    single = raw;
  } else if (raw.channels() == 3 || raw.channels() == 4) {
    std::vector<cv::Mat> channels;
    cv::split(raw, channels);
    for (int c = 1; c < 3; ++c) {
      if (cv::countNonZero(channels[0] != channels[c]) > 0) {
        throw InputError(source, "mask has colour channels that differ: expected a label image");
      }
    }
    single = channels[0];
  } else {
    throw InputError(source, "mask must have 1 or 3 channels");
  }
  std::array<int, 256> histogram{};
  for (int v = 0; v < single.rows; ++v) {
    const uint8_t* row = single.ptr<uint8_t>(v);
    for (int u = 0; u < single.cols; ++u) ++histogram[row[u]];
  }
  std::vector<int> values;
  for (int i = 0; i < 256; ++i) {
    if (histogram[i] > 0) values.push_back(i);
  }
  const auto only = [&](std::set<int> allowed) {
    return std::all_of(values.begin(), values.end(), [&](int v) { return allowed.count(v) > 0; });
  };
  LabelMask out;
  if (only({0, 1, 2, 3}) && (histogram[2] > 0 || histogram[3] > 0)) {
    out.labels = single.clone();
    out.kind = MaskKind::kPartLabels;
  } else if (only({0, 1}) || only({0, 255})) {
    out.labels = (single > 0) / 255;
    out.kind = MaskKind::kBinary;
  } else {
    std::string listed;
    for (size_t i = 0; i < values.size() && i < 8; ++i) {
      listed += (i ? ", " : "") + std::to_string(values[i]);
    }
    throw InputError(source, "mask values {" + listed + (values.size() > 8 ? ", ..." : "") +
                                 "} are neither part labels (0-3) nor binary (0/255 or 0/1)");
  }
  return out;
}

std::vector<InstrumentMask> SplitInstruments(const LabelMask& mask, int min_shaft_area,
                                             int max_instruments) {
  ENDOSCALE_CHECK(mask.labels.type() == CV_8U, "labels must be CV_8U");
  const cv::Mat tool = mask.labels > 0;
  cv::Mat components;
  const int n = cv::connectedComponents(tool, components, 8, CV_32S);
  const cv::Mat shaft_all = mask.labels == 1;
  std::vector<InstrumentMask> out;
  for (int c = 1; c < n; ++c) {
    InstrumentMask inst;
    inst.kind = mask.kind;
    inst.labels = mask.labels;
    inst.tool = components == c;
    inst.shaft = inst.tool & shaft_all;
    inst.shaft_area = cv::countNonZero(inst.shaft);
    if (inst.shaft_area >= min_shaft_area) out.push_back(std::move(inst));
  }
  std::sort(out.begin(), out.end(), [](const InstrumentMask& a, const InstrumentMask& b) {
    return a.shaft_area > b.shaft_area;
  });
  if (static_cast<int>(out.size()) > max_instruments) out.resize(max_instruments);
  return out;
}

}  // namespace endoscale
