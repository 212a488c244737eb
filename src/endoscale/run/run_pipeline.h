#pragma once

// `endoscale run`: metric depth for every frame of an image, a folder of images or a video.
// Per frame (named by its stem) it writes <stem>.depth.tiff (float32 mm, 0 unknown),
// <stem>.depth.png (colour map), <stem>.overlay.png, <stem>.json (the record of docs/DESIGN.md with
// "scale" and the scale filter's state) and optionally <stem>.ply; the JSON is written last, so
// a frame is complete when its JSON exists (what --resume checks). Per run: summary.json and
// summary.csv. A frame without any scale gets <stem>.relative.tiff instead of a depth in mm.

#include <iosfwd>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "endoscale/depth/depth_estimator.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/perception/field_stop.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/metric_depth.h"
#include "endoscale/segmentation/segmenter.h"

namespace endoscale {

enum class Verbosity { kQuiet, kNormal, kVerbose };

struct RunOptions {
  std::string input;        // an image, a folder of images, or a video file
  std::string camera_path;  // calibration (core/calibration_io.h formats)
  std::string output_dir;
  std::string mask;            // FILE or DIR: known instrument masks (matched by stem)...
  SegmenterOptions segmenter;  // ...else each frame is segmented (the colour one by default)
  std::string relative_depth;  // FILE or DIR: relative maps from another network (by stem)
  RelativeDepthKind relative_kind = RelativeDepthKind::kDisparity;
  // The built-in network, used when relative_depth is empty; when this is empty too, the
  // shipped depth model (core/models.h ShippedDepthWeights).
  std::string weights;
  // The depth network's options; its device is the run's, the lite segmenter's too
  // (FrameSegmenterOptions; Check refuses segmenter.device set apart from "cpu" and from it).
  RelativeDepthOptions model;
  DepthEstimatorOptions depth;  // network sizes and fusion (its output kind is ignored)
  FrameScaleOptions frame;
  ScaleTrackerOptions tracker;
  bool refine_edges_on_image = false;  // always on when the masks come from the segmenter
  // The lens's field stop, detected once on the first frame: pixels outside it get no depth. The
  // run's one set of field stop options: the segmenter and the pose take them too, for the field
  // stop they find on each frame (their own field_stop options are replaced: FrameStep; Check
  // refuses theirs when set apart from the defaults and from this).
  FieldStopOptions field_stop;
  int start = 0, end = -1, every = 1;  // frame selection: indices [start, end), every n-th
  // A folder's subfolders too (run/frame_source.h): outputs mirror them, and the scale filter
  // starts afresh in each.
  bool recursive = false;
  bool ply = false;
  int ply_stride = 2;
  bool resume = false;
  // Write into a non-empty folder that run did not write; an input folder is refused even so
  // (io/output_folder.h).
  bool overwrite = false;
  double max_depth_mm = 300;
  Verbosity verbosity = Verbosity::kNormal;
  // Throws InputError naming the option: missing input / calibration / output, no
  // relative-depth source, a bad frame range, bad segmenter options.
  void Check() const;
  // What Check() checks but the files and the frame selection: the options of the per-frame
  // work alone (run/frame_pipeline.h's).
  void CheckProcessing() const;
};

struct RunFrameRow {
  std::string frame;
  FrameStatus status = FrameStatus::kOk;
  std::string reason;
  ScaleSource scale_source = ScaleSource::kNone;
  std::optional<ScaleModel> scale_model;  // the applied scale's (none without a scale)
  double eta = 0, gamma = 0;
  double log_std = 0;         // the applied scale's standard deviation in log(eta)
  int samples = 0;            // this frame's scale samples...
  int scale_instruments = 0;  // ...from this many instruments (0: no fit of its own)
  int instruments_ok = 0;
  double median_depth_mm = 0;  // over the pixels with a metric depth (0: none)
  double total_ms = 0;
  bool resumed = false;  // taken from a previous run's record
};

struct RunSummary {
  std::vector<RunFrameRow> rows;
  int frames_with_scale = 0, frames_carried = 0, frames_without_scale = 0, frames_failed = 0;
  // Over the frames processed in this run. The stages overlap (a frame is written while the
  // next is computed), so their sum is not the run's time per frame...
  std::map<std::string, double> mean_stage_ms;
  double frames_wall_ms = 0;  // ...this is: the frame loop's wall-clock time, the load excluded
  std::map<std::string, int> skipped_files;  // an input folder's non-frames, by reason
  std::string field_stop;                    // what DetectFieldStop found on the first frame
  // Why a video gave fewer frames than --end or its container declares; empty when it did not.
  std::string input_ended_early;
};

// Runs the pipeline; progress and per-frame problems go to `log`. A frame that fails (an
// unreadable image, a missing mask, a map of the wrong size) is reported with its name and
// reason and the run goes on. Throws InputError only for problems with the run itself (the
// options, the calibration, an input that does not exist, an output folder that cannot be
// made, holds an input, or holds files run did not write without options.overwrite), and when an
// output cannot be written (a full disk): the run then stops at that frame, naming the file and
// the reason; the frames before it are complete. With options.resume, the temporary files a
// killed run left (*.tmp) are removed first.
RunSummary RunPipeline(const RunOptions& options, std::ostream& log);

// The depth network's precision that `name` (auto, fp32, bf16, int8) gives under `options`
// (their device and scale model, which must be set first). auto is bf16 on a CPU that runs it
// natively (CpuHasFastBfloat16) and fp32 elsewhere, and fp32 under the affine scale model: its
// fit on one shaft's short depth range magnifies bf16's change of the map fourfold (results/'
// metric Abs Rel +1.10 % where the proportional rows moved by -0.12 to +0.42 %,
// docs/results.md). Throws InputError naming `option` for any other name.
InferencePrecision ResolvePrecision(const std::string& name, const std::string& option,
                                    const RunOptions& options);

}  // namespace endoscale
