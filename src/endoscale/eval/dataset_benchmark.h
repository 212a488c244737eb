#pragma once

// The pipeline run on a dataset split and evaluated against its ground truth, and the paper's
// three tables (Wei et al. 2024) re-made from such runs:
//   Table 1  depth metrics, median-scaled, with the scale factor median(gt) / median(pred) per
//            frame (mean and std), for the pipeline and its ablations;
//   Table 2  instrument pose errors per sequence;
//   Table 3  depth metrics by fusion resolution: low only, low + 640x512, low + 480x384.

#include <ostream>
#include <string>
#include <vector>

#include "endoscale/datasets/dataset_readers.h"
#include "endoscale/eval/depth_evaluation.h"
#include "endoscale/run/run_pipeline.h"

namespace endoscale {

// One configuration of the pipeline, run on every sequence of the split.
struct PipelineVariant {
  std::string name;         // short, for file names and table rows ("pipeline", "low_only")
  std::string description;  // for the tables
  RunOptions run;           // input, camera, output and mask are set per sequence
  bool true_masks = false;  // use the dataset's <stem>.mask.png instead of segmenting
  // The depth network alone: its relative depth (Monodepth2's depth units) written as
  // <stem>.depth.tiff for every frame, no instrument, no scale. Only its median-scaled metrics
  // mean anything: they measure the network apart from the scale recovery.
  bool network_only = false;
};

// The variants behind the three tables, from `base` (its weights and segmenter; its sizes are
// replaced): "pipeline" (320x256 fused with 480x384, the paper's), "low_only" (320x256),
// "network_only" (the depth network at 320x256 alone, median-scaled), "fuse_640" (320x256
// fused with 640x512), "least_squares" (the paper's closed-form scale fit
// instead of the robust one), "per_frame_scale" (no filtering over time), "lite_segmenter"
// (the shipped lite U-Net instead of the colour segmenter, when it is found and `base` does not
// use it already) and, when the dataset has part labels, "true_masks" (the true labels).
std::vector<PipelineVariant> PaperVariants(const RunOptions& base, bool dataset_has_masks);

struct DatasetBenchmarkOptions {
  std::string dataset_dir;
  std::string out_dir;  // OUT/data (a converted dataset), OUT/<variant>/<sequence>/ (run's output)
  std::string layout = "auto";  // auto, synth, scared, hamlyn
  std::string split = "test";   // of a synthetic dataset's splits.json ("all": every sequence)
  ConvertOptions convert;       // frame selection (also applied to synthetic sequences)
  double max_depth_mm = 150;
  // Write into a non-empty out_dir that eval did not write (io/output_folder.h).
  bool overwrite = false;
  void Check() const;  // throws InputError naming the field
};

struct SequenceEvaluation {
  std::string sequence;
  DepthEvaluation evaluation;
};

struct VariantResult {
  PipelineVariant variant;
  DepthEvaluation overall;
  std::vector<SequenceEvaluation> sequences;
  double ms_per_frame = 0;  // wall-clock time per frame of the frame loop (model load excluded)
  int frames = 0;
  std::string precision;  // the depth network's, resolved ("bf16" for auto on a bf16 CPU)
  int threads = 0;        // the depth network's intra-op threads, resolved
};

struct DatasetBenchmark {
  std::string gt_root;  // where the sequences (images, camera.yaml, ground truth) are
  std::vector<std::string> sequences;
  DatasetLayout layout = DatasetLayout::kSynth;
  std::vector<VariantResult> variants;
  std::string cpu;  // what the times were measured on (core/machine.h CpuModelName)
};

// Finds (or converts) the split's sequences, runs each variant on each and evaluates it with
// EvaluateDepth (eval/depth_evaluation.h). Progress to `log`. Throws InputError for bad options,
// an unknown layout, a split that is empty or a run that cannot start.
DatasetBenchmark RunDatasetBenchmark(const DatasetBenchmarkOptions& options,
                                     const std::vector<PipelineVariant>& variants,
                                     std::ostream& log);

// The tables as Markdown (what the README quotes), CSV and JSON. A frame that got no metric
// scale (run writes its map as <stem>.relative.tiff) has no depth to evaluate: the depth tables
// count "frames with depth" out of the frames run. Table 3 lists the variants
// low_only, fuse_640 and pipeline that are present; Table 2 uses the "pipeline" variant (the
// first one when absent). Table 3's title, in tables.md, names the CPU, the threads and the
// precision its times were measured with; tables.json has them too.
std::string Table1Markdown(const DatasetBenchmark& b);
std::string Table2Markdown(const DatasetBenchmark& b);
std::string Table3Markdown(const DatasetBenchmark& b);
std::string TablesJson(const DatasetBenchmark& b);

// Writes table1.md/.csv, table2.md/.csv, table3.md/.csv, tables.md (all three) and tables.json
// into `dir`. Throws InputError if it cannot write.
void WriteTables(const DatasetBenchmark& b, const std::string& dir);

}  // namespace endoscale
