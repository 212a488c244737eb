#include "endoscale/run/frame_step.h"

#include <chrono>

#include "endoscale/core/errors.h"
#include "endoscale/core/timing.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/pose/pose_record.h"
#include "endoscale/run/frame_inputs.h"

namespace endoscale {
namespace {

using Clock = std::chrono::steady_clock;

ScaleRecord ToScaleRecord(const TrackedScale& t, const FrameScale& fs) {
  ScaleRecord r;
  r.source = t.source;
  r.applied = t.fit;
  r.samples = static_cast<int>(fs.samples.size());
  r.instruments = fs.fit ? fs.fit->instruments : 0;
  r.frame_fit = fs.fit;
  r.innovation_sigmas = t.innovation_sigmas;
  r.residual = fs.fit ? fs.fit->residual : 0.0;
  r.outlier_rejected = t.outlier;
  if (!fs.fit) r.failure = fs.failure;
  return r;
}

// The record of a computed frame: its poses, and what the scale made of them.
FrameRecord ComputedRecord(const std::string& stem, const FrameScale& frame_scale,
                           const TrackedScale& tracked, const ScaleTrackerState& filter_state,
                           const std::map<std::string, double>& ms,
                           const std::string& settings_json) {
  FrameRecord record = PoseFrameRecord(stem, frame_scale.poses, ms);
  if (tracked.source == ScaleSource::kNone) {
    if (frame_scale.poses.status == Status::kOk) record.status = FrameStatus::kNoScale;
    record.reason = frame_scale.failure;
  } else if (!frame_scale.fit) {
    record.reason = frame_scale.failure + " (scale carried from an earlier frame)";
  }
  record.scale = ToScaleRecord(tracked, frame_scale);
  record.filter_state = filter_state;
  record.settings_json = settings_json;
  return record;
}

// A given mask or map: of `type` and the frame's size.
void CheckGivenMap(const cv::Mat& map, int type, const char* name, const cv::Size& frame_size,
                   const std::string& where) {
  if (map.type() != type) {
    throw InputError(where, std::string(name) + ": has OpenCV type " +
                                cv::typeToString(map.type()) + ", not " + cv::typeToString(type));
  }
  if (map.size() != frame_size) {
    throw InputError(where, std::string(name) + ": is " + SizeText(map.cols, map.rows) +
                                ", the frame " + SizeText(frame_size.width, frame_size.height));
  }
}

}  // namespace

SegmenterOptions FrameSegmenterOptions(const RunOptions& options) {
  SegmenterOptions s = options.segmenter;
  if (s.name == "lite" && options.model.precision == InferencePrecision::kBFloat16)
    s.bfloat16 = true;
  s.field_stop = options.field_stop;
  s.device = options.model.device;  // one device for the run's networks
  return s;
}

FrameScaleOptions FrameScaleOptionsOf(const RunOptions& options) {
  FrameScaleOptions frame = options.frame;
  frame.pose.field_stop = options.field_stop;
  return frame;
}

FrameStep::FrameStep(const RunOptions& options, const Camera& camera, const std::string& weights,
                     std::string settings_json)
    : options_(options),
      frame_options_(FrameScaleOptionsOf(options)),
      camera_(camera),
      settings_json_(std::move(settings_json)) {
  if (options.mask.empty()) segmenter_ = MakeSegmenter(FrameSegmenterOptions(options));
  if (options.relative_depth.empty()) model_ = LoadRelativeDepthModel(weights, options.model);
}

FrameStep::~FrameStep() = default;

void FrameStep::Compute(const std::string& stem, const cv::Mat& image, const std::string& where,
                        ScaleTracker& tracker, ComputedFrame& out,
                        const FrameGivenInputs& given) const {
  const auto frame_start = Clock::now();
  std::map<std::string, double> ms;
  const std::string size_problem =
      CalibrationSizeProblem(image.size(), camera_, options_.camera_path, where);
  if (!size_problem.empty()) throw InputError(size_problem);
  auto t = Clock::now();
  cv::Mat mask;
  cv::Mat field_stop;  // the segmenter's, which the pose takes rather than look again
  bool segmented = false;
  if (!given.mask.empty()) {
    CheckGivenMap(given.mask, CV_8UC1, "mask", image.size(), where);
    mask = given.mask;
    ms["read"] = MsSince(t);
  } else if (segmenter_) {
    ms["read"] = MsSince(t);
    t = Clock::now();
    const Segmentation segmentation = segmenter_->Segment(image);
    mask = PoseMask(segmentation);
    field_stop = segmentation.field_stop;
    ms["segmentation"] = MsSince(t);
    segmented = true;
  } else {
    mask = ReadFrameMask(options_, stem, image.size());
    ms["read"] = MsSince(t);
  }
  // A predicted mask's boundary is biased where the tool's shading meets the tissue (a pixel or
  // so on the darker side): its edges are then refined on the image.
  const bool refine_edges = options_.refine_edges_on_image || segmented;

  t = Clock::now();
  bool is_disparity = true;
  cv::Mat scale_reference;  // the map the scale is fitted on, when not out.relative
  if (!given.relative.empty()) {
    CheckGivenMap(given.relative, CV_32FC1, "relative", image.size(), where);
    out.relative = given.relative;
    is_disparity = given.relative_kind == RelativeDepthKind::kDisparity;
  } else if (model_) {
    DepthEstimatorOptions depth = options_.depth;
    depth.output_kind = RelativeDepthKind::kDisparity;
    const DepthEstimate e = EstimateRelativeDepth(*model_, image, depth);
    out.relative = e.values;
    scale_reference = e.scale_reference;
    ms["fusion"] = e.fusion_ms;
  } else {
    out.relative = ReadFrameRelative(options_, stem, image.size());
    is_disparity = options_.relative_kind == RelativeDepthKind::kDisparity;
  }
  ms["relative_depth"] = MsSince(t);

  t = Clock::now();
  // With fusion the scale is fitted on the low-resolution pass, whose tool pixels agree with
  // its scene, and carried to the fused map through the scene (TransferScaleToMap). Not under
  // the affine model: an affine-invariant network's two passes may differ by a shift too,
  // which a ratio does not carry (results/: metric Abs Rel 0.130 -> 0.154 when it was).
  if (frame_options_.fit.model != ScaleModel::kScale) scale_reference = cv::Mat();
  FrameScale frame_scale =
      SolveFrameScale(mask, refine_edges ? image : cv::Mat(),
                      scale_reference.empty() ? out.relative : scale_reference,
                      is_disparity ? DepthSpace::kInverseDepth : DepthSpace::kDepth, camera_,
                      frame_options_, field_stop);
  if (frame_scale.fit && !scale_reference.empty()) {
    frame_scale.fit = TransferScaleToMap(*frame_scale.fit, scale_reference, out.relative, mask);
    if (!frame_scale.fit) {
      frame_scale.failure =
          "no scene pixels to carry the low-resolution pass's scale to the "
          "fused map (the mask covers the frame)";
    }
  }
  ms["pose_and_scale"] = MsSince(t);
  const TrackedScale tracked = tracker.Update(frame_scale.fit);
  out.image = image.clone();           // the source reuses its buffer for the next frame
  ms["total"] = MsSince(frame_start);  // the writer adds its own time
  out.record = ComputedRecord(stem, frame_scale, tracked, tracker.state(), ms, settings_json_);
  out.poses = std::move(frame_scale.poses);
}

}  // namespace endoscale
