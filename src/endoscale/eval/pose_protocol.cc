#include "endoscale/eval/pose_protocol.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <tuple>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"
#include "endoscale/core/timing.h"
#include "endoscale/io/files.h"
#include "endoscale/io/video_codec.h"
#include "endoscale/synth/endoscope_renderer.h"

namespace endoscale {
void PoseProtocolOptions::Check() const {
  if (num_scenes < 1) throw InputError("PoseProtocolOptions", "num_scenes must be >= 1");
  if (supersampling < 1) throw InputError("PoseProtocolOptions", "supersampling must be >= 1");
  scene.Check();
  pose.Check();
}

namespace {

struct TrueInstrument {
  Eigen::Vector3d axis_direction_cam, tip_cam;
};

// Collects the errors frame by frame, true instruments paired with solved estimates by nearest
// tips, and the means and medians at the end.
class ProtocolAccumulator {
 public:
  // `profiles`: empty, or one per estimated instrument (its shaft against the network's depth).
  void AddFrame(const std::vector<TrueInstrument>& truths, const PoseEstimate& estimate,
                double solve_ms,
                const std::vector<std::optional<ShaftDepthProfile>>& profiles = {}) {
    total_ms_ += solve_ms;
    ++frames_;
    // Globally nearest pairs first (truth tip, estimated tip), each used once: an instrument
    // left unsolved must not take its neighbour's estimate.
    std::vector<std::tuple<double, size_t, size_t>> pairs;
    for (size_t t = 0; t < truths.size(); ++t) {
      for (size_t k = 0; k < estimate.instruments.size(); ++k) {
        const InstrumentPose& p = estimate.instruments[k];
        if (p.status != Status::kOk || !p.tip_cam) continue;
        pairs.emplace_back((*p.tip_cam - truths[t].tip_cam).norm(), t, k);
      }
    }
    std::sort(pairs.begin(), pairs.end());
    result_.scenes += static_cast<int>(truths.size());
    std::vector<bool> truth_used(truths.size(), false),
        estimate_used(estimate.instruments.size(), false);
    for (const auto& [distance, t, k] : pairs) {
      if (truth_used[t] || estimate_used[k]) continue;
      truth_used[t] = estimate_used[k] = true;
      const TrueInstrument& truth = truths[t];
      const InstrumentPose& p = estimate.instruments[k];
      ++result_.solved;
      const PoseErrors e =
          ComputePoseErrors(p.axis.direction, *p.tip_cam, truth.axis_direction_cam, truth.tip_cam);
      result_.errors.push_back(e);
      result_.direction_std_deg.push_back(p.uncertainty.direction_std_deg);
      result_.tip_std_mm.push_back(p.uncertainty.point_std_mm);
      result_.poses.push_back(p);
      result_.true_tips_mm.push_back(truth.tip_cam);
      if (!profiles.empty()) result_.shaft_profiles.push_back(profiles[k]);
      angles_.push_back(e.angle_deg);
      tip_x_.push_back(e.tip_abs_mm.x());
      tip_y_.push_back(e.tip_abs_mm.y());
      tip_z_.push_back(e.tip_abs_mm.z());
      result_.mean_angle_deg += e.angle_deg;
      result_.mean_ori_x_deg += e.ori_x_deg;
      result_.mean_ori_y_deg += e.ori_y_deg;
      result_.mean_tip_abs_mm += e.tip_abs_mm;
    }
  }

  PoseProtocolResult Result() const {
    PoseProtocolResult r = result_;
    if (r.solved > 0) {
      r.mean_angle_deg /= r.solved;
      r.mean_ori_x_deg /= r.solved;
      r.mean_ori_y_deg /= r.solved;
      r.mean_tip_abs_mm /= r.solved;
      r.median_angle_deg = Median(angles_);
      r.median_tip_abs_mm = Eigen::Vector3d(Median(tip_x_), Median(tip_y_), Median(tip_z_));
    }
    r.mean_solve_ms = frames_ > 0 ? total_ms_ / frames_ : 0;
    return r;
  }

 private:
  PoseProtocolResult result_;
  std::vector<double> angles_, tip_x_, tip_y_, tip_z_;
  double total_ms_ = 0;
  int frames_ = 0;
};

}  // namespace

PoseProtocolResult RunPoseProtocol(const PoseProtocolOptions& options) {
  options.Check();
  ProtocolAccumulator accumulator;
  for (int i = 0; i < options.num_scenes; ++i) {
    const AnalyticScene scene = RandomAnalyticScene(options.scene, options.seed * 100003 + i);
    RenderOptions render;
    render.render_image = options.use_image;
    render.supersampling = options.supersampling;
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const cv::Mat mask = options.binary_mask ? cv::Mat((frame.labels > 0) / 255) : frame.labels;
    const auto start = std::chrono::steady_clock::now();
    const PoseEstimate estimate =
        EstimateInstrumentPoses(mask, scene.camera, frame.image, options.pose);
    std::vector<TrueInstrument> truths;
    for (const InstrumentModel& m : scene.instruments)
      truths.push_back({m.axis_direction_cam, m.tip_cam});
    accumulator.AddFrame(truths, estimate, MsSince(start));
  }
  return accumulator.Result();
}

double PoseProtocolResult::AxisCoverage(double k) const {
  if (errors.empty()) return 0;
  int within = 0;
  for (size_t i = 0; i < errors.size(); ++i) {
    within += errors[i].angle_deg <= k * direction_std_deg[i];
  }
  return static_cast<double>(within) / errors.size();
}

double PoseProtocolResult::TipCoverage(double k) const {
  if (errors.empty()) return 0;
  int within = 0;
  for (size_t i = 0; i < errors.size(); ++i) {
    for (int a = 0; a < 3; ++a) within += errors[i].tip_abs_mm[a] <= k * tip_std_mm[i][a];
  }
  return static_cast<double>(within) / (3.0 * errors.size());
}

namespace {

// The frames of `sequence` the protocol uses, rendered, after `codec`.
std::vector<RenderedFrame> RenderThroughCodec(const EndoscopeRenderer& renderer,
                                              const RenderedPoseProtocolOptions& o,
                                              const std::string& work_name) {
  std::vector<RenderedFrame> frames;
  for (int f = 0; f < o.frames_per_sequence; ++f)
    frames.push_back(renderer.Render(f * o.frame_step));
  if (o.codec == FrameCodec::kJpeg) {
    for (RenderedFrame& frame : frames) frame.image = ThroughJpeg(frame.image, o.jpeg_quality);
  } else if (o.codec == FrameCodec::kH264) {
    std::vector<cv::Mat> images;
    for (const RenderedFrame& frame : frames) images.push_back(frame.image);
    // A scratch file of this call's own: runs of the protocol at once (two seeds side by side)
    // shared one name, removed each other's video and aborted.
    ThroughH264(images, UniqueTemporaryPath(work_name, ".mp4"));
    for (size_t i = 0; i < frames.size(); ++i) frames[i].image = images[i];
  }
  return frames;
}

}  // namespace

void RenderedPoseProtocolOptions::Check() const {
  if (num_sequences < 1 || frames_per_sequence < 1 || frame_step < 1) {
    throw InputError("RenderedPoseProtocolOptions", "sequences, frames and step must be >= 1");
  }
  if (jpeg_quality < 1 || jpeg_quality > 100) {
    throw InputError("RenderedPoseProtocolOptions", "jpeg_quality must be in [1, 100]");
  }
  sequence.Check();
  pose.Check();
  color.Check();
  depth.Check();
  sampling.Check();
  shaft_check.Check();
}

PoseProtocolResult RunRenderedPoseProtocol(const RenderedPoseProtocolOptions& options) {
  options.Check();
  ProtocolAccumulator accumulator;
  std::unique_ptr<Segmenter> segmenter;
  if (options.masks == RenderedMaskSource::kSegmenter) segmenter = MakeSegmenter(options.segmenter);
  std::unique_ptr<RelativeDepthModel> depth_model;
  if (!options.depth_model.empty()) {
    depth_model = LoadRelativeDepthModel(options.depth_model, RelativeDepthOptions{});
  }
  for (int s = 0; s < options.num_sequences; ++s) {
    const SynthSequence sequence(options.sequence, options.seed * 1000003 + s);
    const EndoscopeRenderer renderer(sequence);
    const std::vector<RenderedFrame> frames = RenderThroughCodec(
        renderer, options,
        "endoscale_protocol_" + std::to_string(options.seed) + "_" + std::to_string(s));
    for (int f = 0; f < options.frames_per_sequence; ++f) {
      const int frame_index = f * options.frame_step;
      const RenderedFrame& frame = frames[f];
      const auto start = std::chrono::steady_clock::now();
      cv::Mat mask;
      switch (options.masks) {
        case RenderedMaskSource::kTrueLabels:
          mask = frame.labels;
          break;
        case RenderedMaskSource::kTrueBinary:
          mask = (frame.labels > 0) / 255;
          break;
        case RenderedMaskSource::kSegmenter:
          mask = PoseMask(segmenter->Segment(frame.image));
          break;
        case RenderedMaskSource::kColorSegmenter:
          mask = SegmentInstrumentsByColor(frame.image, options.color) / 255;
          break;
      }
      PoseEstimate estimate = EstimateInstrumentPoses(
          mask, sequence.camera(), options.use_image ? frame.image : cv::Mat(), options.pose);
      std::vector<TrueInstrument> truths;
      for (const SynthInstrument& i : sequence.State(frame_index).instruments) {
        truths.push_back({i.axis_direction_cam, i.tip_cam});
      }
      const double solve_ms = MsSince(start);  // the depth network is not the solver's time
      std::vector<std::optional<ShaftDepthProfile>> profiles;
      if (depth_model) {
        const DepthEstimate depth = EstimateRelativeDepth(*depth_model, frame.image, options.depth);
        const DepthSpace space = depth.kind == RelativeDepthKind::kDisparity
                                     ? DepthSpace::kInverseDepth
                                     : DepthSpace::kDepth;
        std::vector<ScaleSample> samples =
            SampleShaftDepths(estimate, sequence.camera(), depth.values, options.sampling);
        profiles = RefuseInconsistentShafts(estimate, samples, space, options.shaft_check);
      }
      accumulator.AddFrame(truths, estimate, solve_ms, profiles);
    }
  }
  return accumulator.Result();
}

std::string FormatPoseProtocolTable(
    const std::vector<std::pair<std::string, PoseProtocolResult>>& rows) {
  std::string out =
      // No "|" inside a cell: it would end the cell.
      "| input | solved | within 5 deg and 5 mm | median angle (deg) | Ori X (deg) | Ori Y (deg) | "
      "tip dx | tip dy | tip dz (mm, mean of abs) | tip dx / dy / dz (mm, median of abs) | "
      "ms/frame |\n"
      "|---|---|---|---|---|---|---|---|---|---|---|\n";
  char line[512];
  for (const auto& [label, r] : rows) {
    // Solved instruments whose pose a robot could use: a wrong pose reported as solved is
    // worse than none, and the means above hide how many there are.
    const auto close = std::count_if(r.errors.begin(), r.errors.end(), [](const PoseErrors& e) {
      return e.angle_deg < 5 && e.tip_abs_mm.norm() < 5;
    });
    std::snprintf(line, sizeof(line),
                  "| %s | %d/%d | %d | %.3f | %.3f | %.3f | %.3f | %.3f | %.3f | %.2f / %.2f / "
                  "%.2f | %.3f |\n",
                  label.c_str(), r.solved, r.scenes, static_cast<int>(close), r.median_angle_deg,
                  r.mean_ori_x_deg, r.mean_ori_y_deg, r.mean_tip_abs_mm.x(), r.mean_tip_abs_mm.y(),
                  r.mean_tip_abs_mm.z(), r.median_tip_abs_mm.x(), r.median_tip_abs_mm.y(),
                  r.median_tip_abs_mm.z(), r.mean_solve_ms);
    out += line;
  }
  return out;
}

}  // namespace endoscale
