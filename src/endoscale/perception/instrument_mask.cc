#include "endoscale/perception/instrument_mask.h"

#include <algorithm>
#include <array>
#include <climits>
#include <cstdint>
#include <cstring>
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

// For each pixel, the component of `core_labels` (CV_32S, 0 where no core) nearest to it:
// distanceTransform labels the connected zero regions of its input, here the cores, and which
// label is which core is read off the core pixels themselves.
cv::Mat NearestCore(const cv::Mat& core_labels) {
  const cv::Mat cores = core_labels > 0;
  cv::Mat distance, nearest;
  cv::distanceTransform(~cores, distance, nearest, cv::DIST_L2, cv::DIST_MASK_5,
                        cv::DIST_LABEL_CCOMP);
  double max_label = 0;
  cv::minMaxLoc(nearest, nullptr, &max_label);
  std::vector<int> core_of_label(static_cast<size_t>(max_label) + 1, 0);
  for (int v = 0; v < cores.rows; ++v) {
    const uint8_t* s = cores.ptr<uint8_t>(v);
    const int* comp = core_labels.ptr<int>(v);
    const int* l = nearest.ptr<int>(v);
    for (int u = 0; u < cores.cols; ++u) {
      if (s[u]) core_of_label[l[u]] = comp[u];
    }
  }
  for (int v = 0; v < nearest.rows; ++v) {
    int* l = nearest.ptr<int>(v);
    for (int u = 0; u < nearest.cols; ++u) l[u] = core_of_label[l[u]];
  }
  return nearest;
}

// One instrument per core `c` of `cores`: the tool pixels whose nearest core (`nearest`, over
// region's roi) is c. `shaft_of(c, tool)` gives that instrument's shaft.
template <typename ShaftOf>
std::vector<InstrumentMask> InstrumentsByCore(const InstrumentMask& region, const cv::Mat& nearest,
                                              const std::vector<int>& cores, ShaftOf&& shaft_of) {
  std::vector<InstrumentMask> out;
  for (int c : cores) {
    // Fresh masks: assigning an expression to a copy of region's headers would write into
    // region's own pixels.
    InstrumentMask inst;
    inst.kind = region.kind;
    inst.roi = region.roi;
    inst.image_size = region.image_size;
    inst.tool = cv::Mat(region.tool.size(), CV_8U, cv::Scalar(0));
    for (int v = 0; v < region.tool.rows; ++v) {
      const uint8_t* t = region.tool.ptr<uint8_t>(v);
      const int* l = nearest.ptr<int>(v);
      uint8_t* o = inst.tool.ptr<uint8_t>(v);
      for (int u = 0; u < region.tool.cols; ++u) {
        if (t[u] && l[u] == c) o[u] = 255;
      }
    }
    inst.shaft = shaft_of(c, inst.tool);
    inst.shaft_area = cv::countNonZero(inst.shaft);
    out.push_back(std::move(inst));
  }
  return out;
}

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
  return InstrumentsByCore(region, NearestCore(shaft_components), large,
                           [&](int c, const cv::Mat&) { return cv::Mat(shaft_components == c); });
}

// The same for a binary mask, which has no shaft label: the shafts are the region's thick
// parts. At distance-transform levels rising by a quarter from 1.5 px, the pixels at least that
// far inside the region are labelled; at the first level where two or more of their components
// have min_shaft_area pixels and reach the image border (every shaft enters the view from
// outside: a jaw or clevis cut off by the threshold does not), each such core is one
// instrument and every other pixel goes to the nearest. Crossing shafts stay one region.
std::vector<InstrumentMask> SplitTouchingBinary(const InstrumentMask& region, int min_shaft_area,
                                                int border_margin_px) {
  // At half resolution (a quarter of the pixels: at full resolution the search cost 7-30 ms
  // a frame); the nearest-core map is brought back to full resolution for the assignment.
  const int rows = (region.tool.rows + 1) / 2, cols = (region.tool.cols + 1) / 2;
  cv::Mat tool_half, inside_half;
  cv::resize(region.tool, tool_half, cv::Size(cols, rows), 0, 0, cv::INTER_NEAREST);
  // Outside the image counts as inside the tool here: a shaft cut by the border keeps its width.
  cv::distanceTransform(tool_half, inside_half, cv::DIST_L2, cv::DIST_MASK_5);
  inside_half *= 2;  // full-resolution pixels
  double deepest = 0;
  cv::minMaxLoc(inside_half, nullptr, &deepest);
  const int min_core_area = std::max(1, min_shaft_area / 4);
  // Which of the half-resolution rows and columns lie within the margin of the image's edge.
  const int m = border_margin_px;
  const auto halved = [](int px) { return (std::max(0, px) + 1) / 2; };
  const int top = halved(m - region.roi.y), left = halved(m - region.roi.x);
  const int bottom = halved(region.roi.br().y - (region.image_size.height - m));
  const int right = halved(region.roi.br().x - (region.image_size.width - m));
  // Labelling alone and the areas by runs: connectedComponentsWithStats at every level cost
  // four times as much.
  for (double level = 1.5; level < deepest; level *= 1.25) {
    cv::Mat labels;
    const int n = cv::connectedComponents(inside_half >= level, labels, 8, CV_32S);
    const std::vector<int> area = ComponentAreas(labels, n);
    std::vector<uint8_t> reaches_border(n, 0);
    const auto mark_rows = [&](int from, int to) {
      for (int v = from; v < to; ++v) {
        const int* l = labels.ptr<int>(v);
        for (int u = 0; u < cols; ++u) reaches_border[l[u]] = 1;
      }
    };
    const auto mark_columns = [&](int from, int to) {
      for (int v = 0; v < rows; ++v) {
        const int* l = labels.ptr<int>(v);
        for (int u = from; u < to; ++u) reaches_border[l[u]] = 1;
      }
    };
    mark_rows(0, std::min(top, rows));
    mark_rows(std::max(0, rows - bottom), rows);
    mark_columns(0, std::min(left, cols));
    mark_columns(std::max(0, cols - right), cols);
    std::vector<int> shafts;
    bool any_large = false;
    for (int c = 1; c < n; ++c) {
      if (area[c] < min_core_area) continue;
      any_large = true;
      if (reaches_border[c]) shafts.push_back(c);
    }
    if (shafts.size() >= 2) {
      cv::Mat nearest;
      cv::resize(NearestCore(labels), nearest, region.tool.size(), 0, 0, cv::INTER_NEAREST);
      return InstrumentsByCore(region, nearest, shafts,
                               [](int, const cv::Mat& tool) { return tool.clone(); });
    }
    if (!any_large) break;  // deeper levels only shrink the cores further
  }
  return {region};
}

}  // namespace

std::vector<InstrumentMask> SplitInstruments(const LabelMask& mask, int min_shaft_area,
                                             int max_instruments, BinarySplit binary_split) {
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
  // A core this close to the image's edge reaches the border (ShaftEdgeOptions' default).
  constexpr int kBorderMarginPx = 2;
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
    std::vector<InstrumentMask> parts;
    if (mask.kind == MaskKind::kPartLabels) {
      parts = SplitTouchingInstruments(inst, min_shaft_area);
    } else if (binary_split == BinarySplit::kByThickParts) {
      parts = SplitTouchingBinary(inst, min_shaft_area, kBorderMarginPx);
    } else {
      parts = {inst};
    }
    for (InstrumentMask& part : parts) {
      if (part.shaft_area >= min_shaft_area) out.push_back(std::move(part));
    }
  }
  std::sort(out.begin(), out.end(), [](const InstrumentMask& a, const InstrumentMask& b) {
    return a.shaft_area > b.shaft_area;
  });
  if (static_cast<int>(out.size()) > max_instruments) out.resize(max_instruments);
  return out;
}

}  // namespace endoscale
