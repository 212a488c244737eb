#pragma once

// `run`'s per-frame work as an object that is handed one frame at a time (a robot's loop, a
// Python script) and keeps the scale filter between frames: the same metric map and record as
// `endoscale run` gives over the same frames, without files.

#include <opencv2/core/mat.hpp>
#include <optional>
#include <string>

#include "endoscale/core/camera.h"
#include "endoscale/perception/field_stop.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/frame_step.h"
#include "endoscale/run/metric_depth.h"
#include "endoscale/run/run_pipeline.h"

namespace endoscale {

struct FramePipelineResult {
  // CV_32F mm at the frame's size, 0 where unknown or outside the field stop; all 0 when the
  // frame has no scale (record.scale->source is none): then only `relative` is known.
  cv::Mat depth_mm;
  // The relative map the scale was fitted on (the network's is a disparity); a given map's
  // data is shared, not copied.
  cv::Mat relative;
  RelativeDepthKind relative_kind = RelativeDepthKind::kDisparity;
  PoseEstimate poses;
  // `run`'s record of the frame (its "settings" have an empty "input"; timings of this call).
  FrameRecord record;
};

class FramePipeline {
 public:
  // `options` as for RunPipeline, less its files: input, output_dir, mask, relative_depth and
  // the frame selection are ignored (masks and maps are handed to Process). The segmenter and
  // the depth model (options.weights, else the shipped one) are loaded here.
  // options.camera_path, when set, names the calibration in messages and in the records.
  // Throws InputError naming the option, or a model that cannot be loaded.
  FramePipeline(RunOptions options, Camera camera);
  ~FramePipeline();
  FramePipeline(const FramePipeline&) = delete;  // its step refers to its options and camera
  FramePipeline& operator=(const FramePipeline&) = delete;

  // The next frame of the sequence: `image` BGR (CV_8UC3) at the calibration's size; a mask or
  // relative map in `given` is used instead of segmenting or predicting one. `stem` names the
  // frame in its record and messages (empty: "frame_000000", "frame_000001", ... as a video's
  // frames are named). The field stop is found on the first frame after construction or Reset.
  // Throws InputError for a frame of another size than the calibration, or a given mask / map
  // of the wrong type or size; the filter is then unchanged.
  FramePipelineResult Process(const cv::Mat& image, const FrameGivenInputs& given = {},
                              const std::string& stem = "");

  // Starts a new sequence: the scale filter forgets, the field stop is found again.
  void Reset();

  const RunOptions& options() const { return options_; }
  const Camera& camera() const { return camera_; }
  int frames_processed() const { return frames_; }
  // What the field stop's detection found (empty before the first frame).
  const std::string& field_stop_note() const { return field_stop_note_; }

 private:
  RunOptions options_;
  Camera camera_;
  std::string weights_;  // the depth model's, as recorded
  std::unique_ptr<FrameStep> step_;
  ScaleTracker tracker_;
  std::optional<cv::Mat> outside_field_stop_;  // set on the first frame
  std::string field_stop_note_;
  int frames_ = 0;
};

}  // namespace endoscale
