#include "endoscale/run/frame_pipeline.h"

#include <chrono>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/models.h"
#include "endoscale/core/timing.h"
#include "endoscale/run/frame_writer.h"
#include "endoscale/run/run_settings.h"

namespace endoscale {
namespace {

RunOptions Checked(RunOptions options) {
  options.input.clear();  // frames come from the caller: "input" is recorded empty
  options.output_dir.clear();
  options.mask.clear();
  options.relative_depth.clear();
  options.CheckProcessing();
  return options;
}

std::string DefaultStem(int index) {
  char name[32];
  std::snprintf(name, sizeof(name), "frame_%06d", index);
  return name;
}

}  // namespace

FramePipeline::FramePipeline(RunOptions options, Camera camera)
    : options_(Checked(std::move(options))),
      camera_(std::move(camera)),
      weights_(options_.weights.empty() ? ShippedDepthWeights() : options_.weights),
      tracker_(options_.tracker) {
  step_ = std::make_unique<FrameStep>(options_, camera_, weights_,
                                      RunSettingsJson(options_, weights_).dump());
}

FramePipeline::~FramePipeline() = default;

void FramePipeline::Reset() {
  tracker_ = ScaleTracker(options_.tracker);
  outside_field_stop_.reset();
  field_stop_note_.clear();
  frames_ = 0;
}

FramePipelineResult FramePipeline::Process(const cv::Mat& image, const FrameGivenInputs& given,
                                           const std::string& stem) {
  const std::string name = stem.empty() ? DefaultStem(frames_) : stem;
  if (image.empty() || image.type() != CV_8UC3) {
    throw InputError(name, "image: must be a BGR image (8-bit, 3 channels)");
  }
  // A failed frame (a size the calibration does not have, a misfit mask or map: Compute's
  // InputError) must leave the filter as it was: compute with a copy.
  ScaleTracker tracker = tracker_;
  ComputedFrame frame;
  frame.stem = name;
  step_->Compute(name, image, name, tracker, frame, given);
  // The field stop of `run`: found on the sequence's first frame (CheckFirstFrame).
  const bool first = !outside_field_stop_;
  auto t = std::chrono::steady_clock::now();
  if (first) {
    const FieldStop field_stop = DetectFieldStop(image, options_.field_stop);
    outside_field_stop_ = field_stop.inside == 0;
    field_stop_note_ = field_stop.note;
  }
  const double field_stop_ms = MsSince(t);
  tracker_ = tracker;
  ++frames_;

  FramePipelineResult result;
  result.relative = frame.relative;
  result.relative_kind =
      given.relative.empty() ? RelativeDepthKind::kDisparity : given.relative_kind;
  t = std::chrono::steady_clock::now();
  result.depth_mm = FrameMetricDepth(frame, options_.max_depth_mm, *outside_field_stop_);
  FrameRecord& record = frame.record;
  if (result.depth_mm.empty()) {
    result.depth_mm = cv::Mat::zeros(image.size(), CV_32F);
  } else {
    record.depth_mm = DepthStats(result.depth_mm);
  }
  // What FrameWriter's "write" is to run: the map's own time, added to the frame's total.
  record.timings_ms["metric_depth"] = MsSince(t);
  if (first) record.timings_ms["field_stop"] = field_stop_ms;
  record.timings_ms["total"] += record.timings_ms["metric_depth"] + (first ? field_stop_ms : 0);
  result.poses = std::move(frame.poses);
  result.record = std::move(record);
  return result;
}

}  // namespace endoscale
