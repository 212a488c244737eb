#include "endoscale/perception/instrument_mask.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cstdint>
#include <cstring>
#include <map>
#include <opencv2/imgproc.hpp>
#include <set>

#include "endoscale/core/errors.h"
#include "endoscale/perception/components.h"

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
  // Four interleaved histograms: one would serialise on its own increments.
  std::array<std::array<int, 256>, 4> partial{};
  for (int v = 0; v < single.rows; ++v) {
    const uint8_t* row = single.ptr<uint8_t>(v);
    int u = 0;
    for (; u + 4 <= single.cols; u += 4) {
      ++partial[0][row[u]];
      ++partial[1][row[u + 1]];
      ++partial[2][row[u + 2]];
      ++partial[3][row[u + 3]];
    }
    for (; u < single.cols; ++u) ++partial[0][row[u]];
  }
  std::array<int, 256> histogram{};
  for (int i = 0; i < 256; ++i) {
    histogram[i] = partial[0][i] + partial[1][i] + partial[2][i] + partial[3][i];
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
    cv::threshold(single, out.labels, 0, 1, cv::THRESH_BINARY);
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

namespace {

// Instruments whose wrists or jaws touch (tips together, as in surgery) form one connected
// tool region, but their shafts stay apart: with part labels, one instrument per shaft
// component of at least min_shaft_area pixels, each wrist / jaw pixel going to the nearest
// shaft. A region with one shaft is returned as it is.
std::vector<InstrumentMask> SplitTouchingInstruments(const InstrumentMask& region,
                                                     int min_shaft_area) {
  cv::Mat shaft_components;
  const int n = cv::connectedComponents(region.shaft, shaft_components, 8, CV_32S);
  const std::vector<int> area = ComponentAreas(shaft_components, n);
  std::vector<int> large;
  for (int c = 1; c < n; ++c) {
    if (area[c] >= min_shaft_area) large.push_back(c);
  }
  if (large.size() <= 1) return {region};
  // For each pixel, the label of the nearest shaft region (distanceTransform labels the
  // connected zero regions of its input, here the shaft); which label is which component is
  // read off the shaft pixels themselves.
  cv::Mat distance, nearest;
  cv::distanceTransform(~region.shaft, distance, nearest, cv::DIST_L2, cv::DIST_MASK_5,
                        cv::DIST_LABEL_CCOMP);
  std::map<int, int> component_of_label;
  for (int v = 0; v < region.shaft.rows; ++v) {
    const uint8_t* s = region.shaft.ptr<uint8_t>(v);
    const int* comp = shaft_components.ptr<int>(v);
    const int* l = nearest.ptr<int>(v);
    for (int u = 0; u < region.shaft.cols; ++u) {
      if (s[u]) component_of_label[l[u]] = comp[u];
    }
  }
  std::vector<InstrumentMask> out;
  for (int c : large) {
    // Fresh masks: assigning an expression to a copy of region's headers would write into
    // region's own pixels.
    InstrumentMask inst;
    inst.kind = region.kind;
    inst.roi = region.roi;
    inst.image_size = region.image_size;
    inst.shaft = shaft_components == c;
    inst.tool = cv::Mat(region.tool.size(), CV_8U, cv::Scalar(0));
    for (int v = 0; v < region.tool.rows; ++v) {
      const uint8_t* t = region.tool.ptr<uint8_t>(v);
      const int* l = nearest.ptr<int>(v);
      uint8_t* o = inst.tool.ptr<uint8_t>(v);
      for (int u = 0; u < region.tool.cols; ++u) {
        if (!t[u]) continue;
        const auto it = component_of_label.find(l[u]);
        o[u] = it != component_of_label.end() && it->second == c ? 255 : 0;
      }
    }
    inst.shaft_area = area[c];
    out.push_back(std::move(inst));
  }
  return out;
}

}  // namespace

std::vector<InstrumentMask> SplitInstruments(const LabelMask& mask, int min_shaft_area,
                                             int max_instruments) {
  ENDOSCALE_CHECK(mask.labels.type() == CV_8U, "labels must be CV_8U");
  const cv::Mat tool = mask.labels > 0;
  cv::Mat components;
  // connectedComponentsWithStats costs four times as much as the labelling itself: the
  // bounding boxes are collected in one pass of our own.
  const int n = cv::connectedComponents(tool, components, 8, CV_32S);
  std::vector<std::array<int, 4>> extent(n, {INT_MAX, INT_MAX, -1, -1});  // u0, v0, u1, v1
  for (int v = 0; v < components.rows; ++v) {
    const int* row = components.ptr<int>(v);
    const uint8_t* tool_row = tool.ptr<uint8_t>(v);
    for (int u = 0; u < components.cols; ++u) {
      // Skip eight background pixels at a time: most of a frame is not tool.
      uint64_t eight = 0;
      if (u + 8 <= components.cols) std::memcpy(&eight, tool_row + u, 8);
      if (u + 8 <= components.cols && eight == 0) {
        u += 7;
        continue;
      }
      if (!row[u]) continue;
      auto& e = extent[row[u]];
      e[0] = std::min(e[0], u);
      e[1] = std::min(e[1], v);
      e[2] = std::max(e[2], u);
      e[3] = std::max(e[3], v);
    }
  }
  const cv::Rect image_rect(0, 0, mask.labels.cols, mask.labels.rows);
  // The margin keeps every outside neighbour of a tool pixel inside the crop.
  constexpr int kMarginPx = 2;
  std::vector<InstrumentMask> out;
  for (int c = 1; c < n; ++c) {
    InstrumentMask inst;
    inst.kind = mask.kind;
    inst.image_size = mask.labels.size();
    const auto& e = extent[c];
    inst.roi = cv::Rect(cv::Point(e[0] - kMarginPx, e[1] - kMarginPx),
                        cv::Point(e[2] + 1 + kMarginPx, e[3] + 1 + kMarginPx)) &
               image_rect;
    inst.tool = components(inst.roi) == c;
    inst.shaft = inst.tool & (mask.labels(inst.roi) == 1);
    inst.shaft_area = cv::countNonZero(inst.shaft);
    if (inst.shaft_area < min_shaft_area) continue;
    if (mask.kind == MaskKind::kPartLabels) {
      std::vector<InstrumentMask> parts = SplitTouchingInstruments(inst, min_shaft_area);
      for (InstrumentMask& part : parts) out.push_back(std::move(part));
    } else {
      out.push_back(std::move(inst));
    }
  }
  std::sort(out.begin(), out.end(), [](const InstrumentMask& a, const InstrumentMask& b) {
    return a.shaft_area > b.shaft_area;
  });
  if (static_cast<int>(out.size()) > max_instruments) out.resize(max_instruments);
  return out;
}

}  // namespace endoscale
