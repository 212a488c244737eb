#include <unistd.h>

#include <CLI/CLI.hpp>
#include <filesystem>
#include <iostream>
#include <sstream>

#include "cli_vocabulary.h"
#include "commands.h"
#include "endoscale/core/errors.h"
#include "endoscale/datasets/dataset_readers.h"
#include "endoscale/datasets/training_sequences.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/eval/dataset_benchmark.h"
#include "endoscale/io/output_folder.h"
#include "endoscale/run/frame_source.h"
#include "endoscale/segmentation/segmenter.h"
#include "endoscale/train/depth_training.h"
#include "endoscale/train/seg_training.h"

namespace endoscale::app {
namespace {

struct TrainSegArgs {
  train::SegTrainingOptions options;
  std::string size = "320x256";
  std::string augmentation = "basic";
  bool quiet = false, overwrite = false;
};

int RunTrainSeg(TrainSegArgs& a) {
  const cv::Size size = ParseSize(a.size, "--size");
  a.options.size = size;
  a.options.augmentation = train::ParseSegAugmentation(a.augmentation, "--augmentation");
  if (a.options.out_dir.empty()) throw InputError("--out", "is required");
  PrepareOutputFolder(a.options.out_dir, "train seg", {a.options.data_dir}, a.overwrite);
  const train::SegTrainingResult r =
      train::TrainSegmenter(a.options, std::cerr, !a.quiet && isatty(STDERR_FILENO));
  if (r.epochs.empty()) {
    std::cout << "train seg: nothing to do (already at epoch " << a.options.epochs << ")\n";
    return 0;
  }
  const train::SegEpochLog& last = r.epochs.back();
  std::cout << "train seg: " << r.train_frames << " training / " << r.val_frames
            << " validation frames; last epoch " << last.epoch << ": val mIoU " << last.val_miou
            << ", " << last.samples_per_second << " samples/s; best weights " << r.weights
            << ", log " << a.options.out_dir << "/log.csv\n";
  return 0;
}

struct SegAdaptArgs {
  FrameSelection frames;
  std::string init;  // empty: the shipped lite U-Net
  std::string out;
  int max_frames = 200, batch = 8, threads = 0;
  bool overwrite = false;
};

int RunSegAdapt(const SegAdaptArgs& a) {
  namespace fs = std::filesystem;
  if (a.max_frames < 1) throw InputError("--max-frames", "must be >= 1");
  if (a.batch < 1) throw InputError("--batch", "must be >= 1");
  if (a.frames.every < 1) throw InputError("--every", "must be >= 1");
  const std::string init = a.init.empty() ? ShippedSegmenterWeights() : a.init;
  if (init.empty()) {
    throw InputError("--init",
                     "not given, and no shipped lite U-Net found (models/lite_unet_parts.pt)");
  }
  if (!fs::exists(init)) throw InputError(init, "segmenter weights not found");
  if (fs::exists(a.out) && !a.overwrite) {
    throw InputError(a.out, "exists (give --overwrite to replace it)");
  }
  if (fs::exists(a.out) && fs::equivalent(a.out, init)) {
    throw InputError("--out", "is the --init file; write the adapted weights to another file");
  }
  FrameSource source(a.frames);
  int given = 0, unreadable = 0;
  // The selected frames up to --max-frames, those that cannot be read skipped and named.
  auto next_frame = [&](cv::Mat& image) {
    std::string stem, error, where;
    while (given < a.max_frames && source.Next(stem, image, error, where)) {
      if (!image.empty()) {
        ++given;
        return true;
      }
      std::cerr << "train seg-adapt: skipped " << where << ": " << error << "\n";
      ++unreadable;
    }
    return false;
  };
  const int frames = train::AdaptSegmenterStatistics(init, next_frame, a.out, a.batch, a.threads);
  std::cout << "train seg-adapt: re-estimated the batch norm statistics of " << init << " on "
            << frames << " frames of " << a.frames.input;
  if (unreadable > 0) std::cout << " (" << unreadable << " unreadable, skipped)";
  std::cout << "; wrote " << a.out << " (use it with --segmenter lite --seg-weights " << a.out
            << ")\n";
  return 0;
}

// Adds `train seg-adapt`; `run` runs it once parsed.
CLI::App* AddSegAdapt(CLI::App& train, std::function<int()>& run) {
  CLI::App* adapt = train.add_subcommand(
      "seg-adapt",
      "adapt the lite U-Net to your endoscope's frames without labels: re-estimate its batch norm "
      "statistics on them (AdaBN), keeping its learnt weights");
  auto a = std::make_shared<SegAdaptArgs>();
  adapt->add_option("--input", a->frames.input, "an image, a folder of images, or a video")
      ->required();
  adapt->add_option(
      "--init", a->init,
      "the lite U-Net weights to adapt (default: the shipped models/lite_unet_parts.pt)");
  adapt->add_option("--out", a->out, "the adapted weights (a .pt file)")->required();
  adapt->add_option("--every", a->frames.every, "every N-th frame")->capture_default_str();
  adapt->add_option("--max-frames", a->max_frames, "at most N frames, >= 1")->capture_default_str();
  adapt->add_option("--batch", a->batch, "frames per batch of statistics, >= 1")
      ->capture_default_str();
  adapt->add_option("--threads", a->threads, "0 = all cores")->capture_default_str();
  adapt->add_flag("--overwrite", a->overwrite, "replace an existing --out file");
  run = [a] { return RunSegAdapt(*a); };
  return adapt;
}

struct DepthBlendArgs {
  std::string from, to, out;
  double weight = 0.5;
  bool float16 = false, overwrite = false;
};

int RunDepthBlend(const DepthBlendArgs& a) {
  if (!(a.weight >= 0 && a.weight <= 1)) {
    std::ostringstream got;
    got << a.weight;
    throw InputError("--weight", "must be in [0, 1] (0: --from, 1: --to), got " + got.str());
  }
  PrepareOutputFolder(a.out, "train depth-blend", {a.from, a.to}, a.overwrite);
  const train::Monodepth2Blend b = train::BlendMonodepth2(a.from, a.to, a.weight, a.out, a.float16);
  std::cout << "train depth-blend: wrote " << a.out << ": " << 1 - a.weight << " x " << a.from
            << " + " << a.weight << " x " << a.to << ", "
            << (b.pose == train::BlendedPose::kInterpolated ? "depth and pose networks"
                : b.pose == train::BlendedPose::kToOnly
                    ? "depth networks, and --to's pose networks (--from has none)"
                : b.pose == train::BlendedPose::kFromOnly
                    ? "depth networks, and --from's pose networks (--to has none)"
                    : "depth networks only (neither folder has a pose network)")
            << ", " << (a.float16 ? "float16" : "float32") << ", training size " << b.width << "x"
            << b.height << "; score it with `endoscale train depth --data VAL --init " << a.out
            << " --epochs 0 --out DIR` or `endoscale eval --weights " << a.out << "`\n";
  return 0;
}

// Adds `train depth-blend`; `run` runs it once parsed.
CLI::App* AddDepthBlend(CLI::App& train, std::function<int()>& run) {
  CLI::App* blend = train.add_subcommand(
      "depth-blend",
      "interpolate two Monodepth2 models' weights (WiSE-FT): a fine-tuned model and the one it "
      "started from, to keep what each is good at");
  auto a = std::make_shared<DepthBlendArgs>();
  blend->add_option("--from", a->from, "the weights at --weight 0 (the fine-tuning's start)")
      ->required();
  blend->add_option("--to", a->to, "the weights at --weight 1 (the fine-tuned model)")->required();
  blend->add_option("--weight", a->weight, "(1 - w) FROM + w TO, 0 <= w <= 1")
      ->capture_default_str();
  blend->add_option("--out", a->out, "the folder for the blended Monodepth2 files")->required();
  blend->add_flag("--float16", a->float16, "store float16 weights (as models/ ships them)");
  blend->add_flag("--overwrite", a->overwrite,
                  "write into a non-empty folder that train depth-blend did not write");
  run = [a] { return RunDepthBlend(*a); };
  return blend;
}

struct TrainDepthArgs {
  train::DepthTrainingOptions options;
  std::string size = "320x256";
  std::string layout = "auto";
  std::string best_by = "abs_rel";
  std::string metric_segmenter = "color";  // --best-by metric's pipeline
  std::string batch_norm = "auto";
  std::string precision = "fp32";
  bool no_augment = false;
  bool quiet = false, overwrite = false;
  int bench_steps = 0;
};

// "auto": the layout DetectDatasetLayout finds (synth, SCARED, Hamlyn), else the video layout
// when a calibration is given.
TrainingLayout ResolveLayout(const std::string& layout, const train::DepthTrainingOptions& o) {
  if (layout != "auto") return ParseTrainingLayout(layout, "--layout");
  if (!o.calibration.empty()) return TrainingLayout::kVideo;
  DatasetLayout found;
  try {
    found = DetectDatasetLayout(o.data_dir);
  } catch (const InputError& e) {
    throw InputError("--data", std::string(e.what()) +
                                   "; for videos or folders of frames give --layout video "
                                   "--calibration FILE");
  }
  switch (found) {
    case DatasetLayout::kSynth:
      return TrainingLayout::kSynth;
    case DatasetLayout::kScared:
      return TrainingLayout::kScared;
    case DatasetLayout::kHamlyn:
      return TrainingLayout::kHamlyn;
  }
  return TrainingLayout::kSynth;
}

// `train depth --epochs 0`: the starting weights' validation and the score best/ would be
// chosen by, to compare weights (a blend's, another training's) by the one rule.
int PrintValidationOnly(const train::DepthTrainingOptions& o, const train::DepthTrainingResult& r) {
  const train::DepthEpochLog& start = r.epochs.front();
  std::cout << "train depth: validated " << o.init_dir << " (--epochs 0: no training): ";
  if (r.val_frames > 0) {
    std::cout << "val Abs Rel " << start.val_abs_rel << " (median-scaled) over " << r.val_frames
              << " frames";
    if (start.val_shaft_frames > 0) {
      std::cout << ", shaft against tissue " << 100 * start.val_shaft_abs_bias
                << " % (mean size) over " << start.val_shaft_frames << " frames";
    }
    std::cout << ", ";
  }
  if (r.val_targets > 0) {
    std::cout << "held-out photometric " << start.val_photometric << " ("
              << r.val_photometric_unwarped << " not warped) over " << r.val_targets
              << " targets, ";
  }
  if (o.best_by == train::BestBy::kPipelineMetric)
    std::cout << "pipeline metric Abs Rel " << start.val_pipeline_abs_rel << ", ";
  std::cout << "score " << train::ValidationScore(start, o) << " (by --best-by "
            << train::ToString(o.best_by) << ", lower is better); log " << o.out_dir
            << "/log.csv\n";
  return 0;
}

// `--best-by metric`: the pipeline as `eval --dataset DATA --split val --precision fp32
// --segmenter SEGMENTER` runs it (run's defaults otherwise: --preset fast), on the synthetic
// dataset's validation sequences, with the weights in the folder it is given, on the training's
// device and threads. SEGMENTER is "color" (run's default) or "lite" (the shipped lite U-Net).
// Its runs go to OUT/pipeline_validation, removed after each score (a few hundred MB on a large
// validation split).
std::function<double(const std::string&)> PipelineScoreOnVal(const train::DepthTrainingOptions& o,
                                                             const std::string& segmenter) {
  if (o.layout != TrainingLayout::kSynth) {
    throw OptionError("DepthTrainingOptions.best_by",
                      "metric runs the pipeline on the validation sequences, which needs the "
                      "synth layout's cameras and ground truth");
  }
  // What does not change from epoch to epoch, made once: the split, the options, the sizes.
  DatasetBenchmarkOptions d;
  d.dataset_dir = o.data_dir;
  d.out_dir = (std::filesystem::path(o.out_dir) / "pipeline_validation").string();
  d.layout = "synth";
  d.split = "val";
  d.overwrite = true;  // this run's own scratch folder, rewritten each epoch
  PipelineVariant v;
  v.name = v.description = "pipeline";
  v.run.model.precision = InferencePrecision::kFloat32;  // the same score on every CPU
  v.run.model.threads = o.threads;
  v.run.model.device = o.device;  // the segmenter follows it
  v.run.segmenter.name = segmenter;
  v.run.verbosity = Verbosity::kQuiet;
  std::string size, fuse_size;
  ApplyPreset("fast", size, fuse_size);  // eval's and run's default
  if (!size.empty()) v.run.depth.size = ParseSize(size, "--size");
  if (!fuse_size.empty()) v.run.depth.fuse_size = ParseSize(fuse_size, "--fuse-size");
  return [d, v](const std::string& weights) {
    PipelineVariant with_weights = v;
    with_weights.run.weights = weights;
    std::ostringstream progress;  // per sequence: too much beside the training's own lines
    const DatasetBenchmark b = RunDatasetBenchmark(d, {with_weights}, progress);
    std::filesystem::remove_all(d.out_dir);
    const MetricsSummary& metric = b.variants.front().overall.metric;
    return metric.frames > 0 ? metric.mean.abs_rel : std::nan("");
  };
}

int RunTrainDepth(TrainDepthArgs& a) {
  a.options.size = ParseSize(a.size, "--size");
  a.options.layout = ResolveLayout(a.layout, a.options);
  a.options.best_by = train::ParseBestBy(a.best_by);
  if (a.options.best_by == train::BestBy::kPipelineMetric) {
    a.options.pipeline_score = PipelineScoreOnVal(a.options, a.metric_segmenter);
  } else if (a.metric_segmenter != "color") {
    throw InputError("--metric-segmenter", "applies to --best-by metric only");
  }
  a.options.batch_norm = train::ParseBatchNormMode(a.batch_norm);
  a.options.precision = train::ParseTrainingPrecision(a.precision, a.options.device);
  if (a.options.out_dir.empty()) throw InputError("--out", "is required");
  a.options.augment = !a.no_augment;
  a.options.Check();  // before the output folder is made
  PrepareOutputFolder(a.options.out_dir, "train depth", {a.options.data_dir}, a.overwrite);
  const train::DepthTrainingResult r =
      train::TrainDepth(a.options, std::cerr, !a.quiet && isatty(STDERR_FILENO));
  if (r.epochs.empty()) {
    std::cout << "train depth: nothing to do (already at epoch " << a.options.epochs << ")\n";
    return 0;
  }
  if (a.options.epochs == 0) return PrintValidationOnly(a.options, r);
  const train::DepthEpochLog& last = r.epochs.back();
  std::cout << "train depth: " << r.train_samples << " training samples (" << r.static_train_samples
            << " static skipped), " << r.val_frames << " validation frames with depth, "
            << r.val_targets << " validation targets; last epoch " << last.epoch << ": loss "
            << last.train_loss;
  if (r.val_frames > 0) std::cout << ", val Abs Rel " << last.val_abs_rel << " (median-scaled)";
  if (r.val_targets > 0) {
    std::cout << ", held-out photometric " << last.val_photometric << " (";
    if (r.epochs.front().epoch == 0)
      std::cout << r.epochs.front().val_photometric << " at the start, ";
    std::cout << r.val_photometric_unwarped << " with the neighbours not warped)";
  }
  if (last.val_pose_targets > 0) {
    std::cout << ", pose flow error " << last.val_pose_flow_error_px << " px (true flow "
              << last.val_true_flow_px << " px)";
  }
  std::cout << ", " << last.samples_per_second << " samples/s; best weights " << r.best_weights
            << ", log " << a.options.out_dir << "/log.csv\n";
  return 0;
}

// Adds `train depth` to `sub`; returns what runs it.
std::function<int()> AddTrainDepth(CLI::App& sub) {
  CLI::App* depth = sub.add_subcommand(
      "depth", "Monodepth2 self-supervised training (ResNet18 depth and pose networks)");
  auto a = std::make_shared<TrainDepthArgs>();
  train::DepthTrainingOptions& o = a->options;
  depth
      ->add_option("--data", o.data_dir,
                   "dataset folder: endoscale synth's layout, SCARED, Hamlyn, or videos and frame "
                   "folders (--layout video --calibration FILE)")
      ->required();
  depth
      ->add_option("--layout", a->layout,
                   "synth, scared, hamlyn, video, or auto (found from the folder; video when "
                   "--calibration is given)")
      ->capture_default_str();
  depth->add_option("--calibration", o.calibration,
                    "camera file of the video layout (OpenCV YAML as run reads; the frames' size)");
  depth->add_option("--split-file", o.split.train_file,
                    "training targets, one '<sequence> <frame> [l]' a line (AF-SfMLearner's "
                    "splits/endovis/train_files.txt format; SCARED frames 1-based); default: "
                    "splits.json (synth) or all but each sequence's held-out tail");
  depth->add_option("--val-split-file", o.split.val_file,
                    "validation frames in the same format (with --split-file)");
  depth
      ->add_option("--val-fraction", o.split.val_fraction,
                   "without split files (not synth): the last share of each sequence held out "
                   "for validation, in [0, 1) (at least 3 frames from 6 on)")
      ->capture_default_str();
  depth->add_option(
      "--init", o.init_dir,
      "start from Monodepth2-format weights (encoder.pth, depth.pth; pose_encoder.pth "
      "and pose.pth when there, else a random pose network), e.g. "
      "models/monodepth2_synth");
  depth->add_flag("--freeze-depth", o.freeze_depth,
                  "train the pose network only (needs --init): a control for fine-tuning");
  depth
      ->add_option("--batch-norm", a->batch_norm,
                   "auto, train or frozen: whether the depth encoder's batch norm statistics "
                   "follow the training batches (train) or stay the starting weights' (frozen, "
                   "which keeps a fine-tuned model's accuracy); auto: frozen with --init")
      ->capture_default_str();
  depth
      ->add_option("--min-flow", o.min_flow_percent,
                   "skip samples whose median optical flow to both neighbours is below this % of "
                   "the training width (a still camera; 0: keep all)")
      ->capture_default_str();
  depth->add_flag("--overwrite", a->overwrite,
                  "write into a non-empty folder that train depth did not write");
  depth->add_option("--out", o.out_dir, "output directory (checkpoint, log.csv, best/)")
      ->required();
  depth
      ->add_option("--epochs", o.epochs,
                   "passes over the training split; 0: only validate the --init weights")
      ->capture_default_str();
  depth->add_option("--batch", o.batch, "samples per step, >= 1")->capture_default_str();
  depth->add_option("--size", a->size, "training size WxH (multiples of 32, at least 64x64)")
      ->capture_default_str();
  depth
      ->add_option("--lr", o.learning_rate,
                   "Adam's learning rate (with --pose-lr, the depth networks'), > 0")
      ->capture_default_str();
  depth
      ->add_option("--lr-step", o.lr_step_epochs,
                   "multiply the learning rate by 0.1 every N epochs (0: never)")
      ->capture_default_str();
  depth
      ->add_option("--pose-lr", o.pose_learning_rate,
                   "the pose networks' learning rate (0: --lr), e.g. a higher one than the "
                   "depth's when fine-tuning")
      ->capture_default_str();
  depth
      ->add_option("--warmup-steps", o.warmup_steps,
                   "raise the learning rate linearly over the first N steps (0: off; for "
                   "fine-tuning with --init)")
      ->capture_default_str();
  depth->add_option("--smoothness", o.smoothness_weight, "edge-aware smoothness weight")
      ->capture_default_str();
  depth
      ->add_option("--photometric-weight", o.photometric_weight,
                   "weight of the photometric loss (0: supervised fine-tuning of the depth alone, "
                   "with --supervised-weight or --shaft-weight)")
      ->capture_default_str();
  depth
      ->add_option("--supervised-weight", o.supervised_weight,
                   "weight of a scale-invariant log loss on the ground-truth depth (0: off)")
      ->capture_default_str();
  depth
      ->add_option("--pose-supervised-weight", o.pose_supervised_weight,
                   "weight of an L1 loss on the true camera motion (synth layout: each frame's "
                   "world_from_cam), its translation in the depth's units (0: off)")
      ->capture_default_str();
  depth
      ->add_option("--shaft-weight", o.shaft_weight,
                   "weight of an L1 loss on how far the map puts the shaft from its tissue "
                   "(synth layout: its part labels and depth; 0: off)")
      ->capture_default_str();
  depth
      ->add_option("--anchor-weight", o.anchor_weight,
                   "weight of a scale-invariant log loss on the --init depth's own prediction, "
                   "its networks frozen: holds the map's shape while a fine-tuning adapts (0: "
                   "off; needs --init, on --resume too)")
      ->capture_default_str();
  depth->add_flag("--mask-instruments", o.mask_instruments,
                  "leave the instruments' pixels (synth's part labels) out of the photometric "
                  "loss: they move on their own");
  depth
      ->add_option("--best-by", a->best_by,
                   "what keeps OUT/best with ground truth: abs_rel (median-scaled), "
                   "abs_rel+shaft (plus the frames' mean |shaft bias against the tissue|, where "
                   "frames have part labels) or metric (the whole pipeline's metric Abs Rel on "
                   "the validation sequences, as eval --split val --precision fp32 gives it; "
                   "synth layout; about 0.1 s a frame more per epoch)")
      ->capture_default_str();
  depth
      ->add_option("--metric-segmenter", a->metric_segmenter,
                   "with --best-by metric: the segmenter its pipeline runs, color (run's "
                   "default) or lite (the shipped lite U-Net, as demo runs it)")
      ->check(CLI::IsMember({"color", "lite"}))
      ->capture_default_str();
  depth
      ->add_option("--min-depth", o.min_depth,
                   "Monodepth2's disparity-to-depth range, network units, > 0")
      ->capture_default_str();
  depth->add_option("--max-depth", o.max_depth, "(> --min-depth)")->capture_default_str();
  depth->add_option("--max-gt", o.max_gt_mm, "ground truth counted up to this depth, mm")
      ->capture_default_str();
  depth->add_option("--threads", o.threads, "0 = all cores")->capture_default_str();
  depth->add_option("--device", o.device, "cpu, cuda, cuda:N (a CUDA build of LibTorch)")
      ->capture_default_str();
  depth
      ->add_option("--precision", a->precision,
                   "the networks' forward passes: fp32, bf16 (autocast; weights, losses and "
                   "validation stay fp32) or auto (bf16 on a CPU with bf16 instructions)")
      ->capture_default_str();
  depth->add_option("--seed", o.seed, "initial weights and sample order (same seed, same run)")
      ->capture_default_str();
  depth
      ->add_option("--max-samples", o.max_samples, "use only the first N training samples (0: all)")
      ->capture_default_str();
  depth->add_option("--max-val-frames", o.max_val_frames, "validate on the first N frames (0: all)")
      ->capture_default_str();
  depth->add_flag("--no-augment", a->no_augment, "no colour or flip augmentation");
  depth->add_flag("--resume", o.resume, "continue from OUT/checkpoint.pt");
  depth->add_flag("--quiet", a->quiet, "no progress bar");
  return [a] { return RunTrainDepth(*a); };
}

}  // namespace

Command TrainCommand() {
  return {
      "train",
      "train the project's models (train seg: the lite U-Net segmenter, on a synthetic dataset; "
      "train seg-adapt: the lite U-Net adapted to your frames without labels; "
      "train depth: Monodepth2, on synthetic or real data, from scratch or fine-tuned; "
      "train depth-blend: a fine-tuned Monodepth2 blended with its start)",
      [](CLI::App& sub) -> std::function<int()> {
        sub.require_subcommand(1);
        CLI::App* seg = sub.add_subcommand("seg", "train the lite U-Net for the parts labels");
        auto a = std::make_shared<TrainSegArgs>();
        train::SegTrainingOptions& o = a->options;
        seg->add_option("--data", o.data_dir, "dataset in endoscale synth's layout")->required();
        seg->add_flag("--overwrite", a->overwrite,
                      "write into a non-empty folder that train seg did not write");
        seg->add_option("--out", o.out_dir, "output directory (checkpoint, log.csv, weights)")
            ->required();
        seg->add_option("--epochs", o.epochs, "passes over the training split, >= 1")
            ->capture_default_str();
        seg->add_option("--batch", o.batch, "samples per step, >= 1")->capture_default_str();
        seg->add_option("--size", a->size, "training size WxH (multiples of 16)")
            ->capture_default_str();
        seg->add_option("--lr", o.learning_rate, "Adam's learning rate, > 0")
            ->capture_default_str();
        seg->add_option("--lr-step", o.lr_step_epochs,
                        "halve the learning rate every N epochs (0: never)")
            ->capture_default_str();
        seg->add_option("--threads", o.threads, "0 = all cores")->capture_default_str();
        seg->add_option("--device", o.device, "cpu, cuda, cuda:N (a CUDA build of LibTorch)")
            ->capture_default_str();
        seg->add_option("--seed", o.seed, "initial weights and sample order (same seed, same run)")
            ->capture_default_str();
        seg->add_option("--max-frames", o.max_frames,
                        "use only the first N training frames (0: all)")
            ->capture_default_str();
        seg->add_flag("--resume", o.resume, "continue from OUT/checkpoint.pt");
        seg->add_option("--init", o.init_weights,
                        "start from these lite U-Net weights (fine-tuning), e.g. "
                        "models/lite_unet_parts.pt; ignored by --resume");
        seg->add_option("--augmentation", a->augmentation,
                        "basic (flips, brightness, contrast, gain, gamma) or heavy (also zoomed "
                        "crops, blur, saturation, noise, JPEG artefacts)")
            ->capture_default_str();
        seg->add_flag("--quiet", a->quiet, "no progress bar");
        std::function<int()> run_adapt, run_blend;
        CLI::App* adapt = AddSegAdapt(sub, run_adapt);
        CLI::App* blend = AddDepthBlend(sub, run_blend);
        const std::function<int()> run_depth = AddTrainDepth(sub);
        return [a, seg, adapt, run_adapt, blend, run_blend, run_depth] {
          if (seg->parsed()) return RunTrainSeg(*a);
          if (blend->parsed()) return run_blend();
          return adapt->parsed() ? run_adapt() : run_depth();
        };
      }};
}

}  // namespace endoscale::app
