#include "endoscale/eval/pose_protocol.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <tuple>

#include "endoscale/core/errors.h"
#include "endoscale/core/statistics.h"
#include "endoscale/core/timing.h"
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
  void AddFrame(const std::vector<TrueInstrument>& truths, const PoseEstimate& estimate,
                double solve_ms) {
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

void RenderedPoseProtocolOptions::Check() const {
  if (num_sequences < 1 || frames_per_sequence < 1 || frame_step < 1) {
    throw InputError("RenderedPoseProtocolOptions", "sequences, frames and step must be >= 1");
  }
  sequence.Check();
  pose.Check();
  color.Check();
}

PoseProtocolResult RunRenderedPoseProtocol(const RenderedPoseProtocolOptions& options) {
  options.Check();
  ProtocolAccumulator accumulator;
  std::unique_ptr<Segmenter> segmenter;
  if (options.masks == RenderedMaskSource::kSegmenter) segmenter = MakeSegmenter(options.segmenter);
  for (int s = 0; s < options.num_sequences; ++s) {
    const SynthSequence sequence(options.sequence, options.seed * 1000003 + s);
    const EndoscopeRenderer renderer(sequence);
    for (int f = 0; f < options.frames_per_sequence; ++f) {
      const int frame_index = f * options.frame_step;
      const RenderedFrame frame = renderer.Render(frame_index);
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
          mask = segmenter->Segment(frame.image).labels;
          break;
        case RenderedMaskSource::kColorSegmenter:
          mask = SegmentInstrumentsByColor(frame.image, options.color) / 255;
          break;
      }
      const PoseEstimate estimate = EstimateInstrumentPoses(
          mask, sequence.camera(), options.use_image ? frame.image : cv::Mat(), options.pose);
      std::vector<TrueInstrument> truths;
      for (const SynthInstrument& i : sequence.State(frame_index).instruments) {
        truths.push_back({i.axis_direction_cam, i.tip_cam});
      }
      accumulator.AddFrame(truths, estimate, MsSince(start));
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
