#pragma once

// One frame of a run computed, before anything is written: its mask (segmented, or the given
// one), its relative map (the network's, or the given one), the instruments' poses and the
// frame's scale through the filter, and the frame's record.

#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

#include "endoscale/core/camera.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/pose/instrument_pose.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/metric_depth.h"
#include "endoscale/run/run_pipeline.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale {

// A frame as computed, for the writer (run/frame_writer.h).
struct ComputedFrame {
  std::string stem;  // the frame's name, with its subfolder in a --recursive run
  std::string base;  // <output>/<stem>: the outputs' path without their suffixes
  // `row` is final (a resumed frame, or one that failed): nothing to write.
  bool done = false;
  RunFrameRow row;
  cv::Mat image;     // BGR, the frame's own copy
  cv::Mat relative;  // the relative map (a disparity for the network's), the frame's size
  PoseEstimate poses;
  // The frame's record, complete but for what writing adds: "depth_mm" and the write time.
  FrameRecord record;
};

// A frame's mask and relative map handed in by the caller (FramePipeline, the Python module)
// instead of read from RunOptions' files or computed: an empty one is computed (segmented,
// predicted) or read as usual.
struct FrameGivenInputs {
  cv::Mat mask;      // CV_8U, the frame's size: labels or binary (docs/FORMATS.md)
  cv::Mat relative;  // CV_32F, the frame's size
  RelativeDepthKind relative_kind = RelativeDepthKind::kDisparity;  // what `relative` holds
};

// The segmenter a run makes from `options`: its segmenter options, with the lite U-Net in bf16
// when the depth network runs in bf16 (so `--precision fp32` keeps the whole run reproducible),
// the run's field stop options (RunOptions.field_stop: one field stop for the whole run), and
// the depth network's device (RunOptions.model.device: one device for the run's networks).
SegmenterOptions FrameSegmenterOptions(const RunOptions& options);
// The per-frame pose and scale options of a run: options.frame, with the run's field stop
// options for the pose's (what the silhouette fill counts as seen).
FrameScaleOptions FrameScaleOptionsOf(const RunOptions& options);

class FrameStep {
 public:
  // Loads what the run computes with: the segmenter (when options.mask is empty) and the depth
  // model `weights` (when options.relative_depth is empty). `settings_json` goes into every
  // record. Throws InputError for a model or segmenter that cannot be loaded.
  FrameStep(const RunOptions& options, const Camera& camera, const std::string& weights,
            std::string settings_json);
  ~FrameStep();

  // Computes frame `stem` (`image`, BGR; `where` names it in messages) into `out`, feeding its
  // scale fit to `tracker`. The stage times go to out.record.timings_ms. `image` must not be
  // empty (an unreadable frame is the caller's to report). Throws InputError for the frame's own
  // bad input (a size the calibration does not have, a missing or misfit mask or map): the
  // caller records the frame as failed and goes on. A mask in `given` is used as a --mask
  // file's would be (its edges refined on the image only with options.refine_edges_on_image).
  void Compute(const std::string& stem, const cv::Mat& image, const std::string& where,
               ScaleTracker& tracker, ComputedFrame& out, const FrameGivenInputs& given = {}) const;

  // Whether frames without a given mask / map can be computed (a segmenter, a model loaded).
  bool has_segmenter() const { return segmenter_ != nullptr; }
  bool has_model() const { return model_ != nullptr; }

 private:
  const RunOptions& options_;
  const FrameScaleOptions frame_options_;  // FrameScaleOptionsOf(options_)
  const Camera& camera_;
  std::string settings_json_;
  std::unique_ptr<Segmenter> segmenter_;
  std::unique_ptr<RelativeDepthModel> model_;
};

}  // namespace endoscale
