#include "cli_vocabulary.h"

#include <regex>

namespace endoscale::app {

cv::Size ParseSize(const std::string& text, const std::string& option) {
  std::smatch m;
  if (!std::regex_match(text, m, std::regex("(\\d{1,5})x(\\d{1,5})"))) {
    throw InputError(option, "'" + text + "' is not a size WxH (e.g. 480x384)");
  }
  return {std::stoi(m[1]), std::stoi(m[2])};
}

void ApplyPreset(const std::string& preset, std::string& size, std::string& fuse_size) {
  if (preset == "fast") return;  // the network's defaults: its training size, one pass
  if (preset != "paper") {
    throw InputError("--preset", "'" + preset + "' is not fast or paper");
  }
  if (size.empty()) size = "320x256";
  if (fuse_size.empty()) fuse_size = "480x384";
}

const std::vector<FieldFlag>& FieldFlags() {
  static const std::vector<FieldFlag> table = {
      // run (and eval --dataset, which runs it)
      {"RunOptions.input", "--input", {"run"}},
      {"RunOptions.camera_path", "--camera", {"run"}},
      {"RunOptions.output_dir", "--output", {"run"}},
      {"RunOptions.weights", "--weights", {"run", "eval"}},
      {"RunOptions.start", "--start", {"run"}},
      {"RunOptions.end", "--end", {"run"}},
      {"RunOptions.every", "--every", {"run"}},
      {"RunOptions.ply_stride", "--ply-stride", {"run"}},
      {"RunOptions.max_depth_mm", "--max-depth-mm", {"run"}},
      {"ply stride", "--ply-stride", {"run"}},
      {"ScaleTrackerOptions.time_constant_frames", "--scale-time-constant", {"run"}},
      {"ShaftDepthCheckOptions.max_log_disagreement", "--max-shaft-disagreement", {"run"}},
      {"ScaleTrackerOptions.map_log_std", "--map-log-std", {"run"}},
      {"DepthMetricsOptions.max_depth_mm", "--max-depth", {"eval"}},
      {"InstrumentPoseOptions.radius_mm", "--radius-mm", {"pose", "run", "synth"}},
      // segmentation
      {"SegmenterOptions.name", "--segmenter", {"segment", "pose", "run", "eval"}},
      {"SegmenterOptions.head", "--head", {"segment", "pose", "run"}},
      {"SegmenterOptions.weights", "--weights", {"segment"}},
      {"SegmenterOptions.weights", "--seg-weights", {"pose", "run", "eval"}},
      {"SegmenterOptions.threads", "--threads", {"segment"}},
      {"SegmenterOptions.device", "--device", {"segment"}},
      // the depth network
      {"RelativeDepthOptions.threads", "--threads", {"depth", "run"}},
      {"RelativeDepthOptions.device", "--device", {"depth", "run"}},
      {"RelativeDepthOptions.precision", "--precision", {"depth", "run", "eval"}},
      {"DepthEstimatorOptions.size", "--size", {"depth", "run", "eval"}},
      {"DepthEstimatorOptions.fuse_size", "--fuse-size", {"depth", "run", "eval"}},
      {"DepthEstimatorOptions.min_depth", "--min-depth", {"depth"}},
      {"min_depth", "--min-depth", {"depth"}},
      {"GuidedFusionOptions.radius", "--fusion-radius", {"depth"}},
      {"GuidedFusionOptions.eps", "--fusion-eps", {"depth"}},
      {"threads", "--threads", {"depth", "run", "segment", "synth", "train"}},
      // eval --dataset
      {"DatasetBenchmarkOptions.dataset_dir", "--dataset", {"eval"}},
      {"DatasetBenchmarkOptions.out_dir", "--out", {"eval"}},
      {"DatasetBenchmarkOptions.layout", "--layout", {"eval"}},
      {"DatasetBenchmarkOptions.split", "--split", {"eval"}},
      {"DatasetBenchmarkOptions.max_depth_mm", "--max-depth", {"eval"}},
      {"ConvertOptions.max_frames_per_sequence", "--max-frames", {"eval"}},
      {"ConvertOptions.every", "--every", {"eval"}},
      // synth
      {"SynthDatasetOptions.out_dir", "--out", {"synth"}},
      {"SynthDatasetOptions.sequences", "--sequences", {"synth"}},
      {"SynthDatasetOptions.frames", "--frames", {"synth"}},
      // train depth
      {"DepthTrainingOptions.data_dir", "--data", {"train"}},
      {"DepthTrainingOptions.out_dir", "--out", {"train"}},
      {"DepthTrainingOptions.epochs", "--epochs", {"train"}},
      {"DepthTrainingOptions.batch", "--batch", {"train"}},
      {"DepthTrainingOptions.size", "--size", {"train"}},
      {"DepthTrainingOptions.learning_rate", "--lr", {"train"}},
      {"DepthTrainingOptions.lr_step_epochs", "--lr-step", {"train"}},
      {"DepthTrainingOptions.warmup_steps", "--warmup-steps", {"train"}},
      {"DepthTrainingOptions.pose_learning_rate", "--pose-lr", {"train"}},
      {"DepthTrainingOptions.smoothness_weight", "--smoothness", {"train"}},
      {"DepthTrainingOptions.supervised_weight", "--supervised-weight", {"train"}},
      {"DepthTrainingOptions.pose_supervised_weight", "--pose-supervised-weight", {"train"}},
      {"DepthTrainingOptions.shaft_weight", "--shaft-weight", {"train"}},
      {"DepthTrainingOptions.anchor_weight", "--anchor-weight", {"train"}},
      {"DepthTrainingOptions.photometric_weight", "--photometric-weight", {"train"}},
      {"DepthTrainingOptions.mask_instruments", "--mask-instruments", {"train"}},
      {"DepthTrainingOptions.best_by", "--best-by", {"train"}},
      {"DepthTrainingOptions.batch_norm", "--batch-norm", {"train"}},
      {"DepthTrainingOptions.min_depth", "--min-depth", {"train"}},
      {"DepthTrainingOptions.max_gt_mm", "--max-gt", {"train"}},
      {"DepthTrainingOptions.threads", "--threads", {"train"}},
      {"DepthTrainingOptions.device", "--device", {"train"}},
      {"DepthTrainingOptions.precision", "--precision", {"train"}},
      {"DepthTrainingOptions.max_samples", "--max-samples", {"train"}},
      {"DepthTrainingOptions.min_flow_percent", "--min-flow", {"train"}},
      {"DepthTrainingOptions.freeze_depth", "--freeze-depth", {"train"}},
      {"TrainingSplitOptions.val_fraction", "--val-fraction", {"train"}},
      {"TrainingSplitOptions.val_file", "--val-split-file", {"train"}},
      {"TrainingSequences.calibration", "--calibration", {"train"}},
      {"DepthTrainingOptions.calibration", "--calibration", {"train"}},
      // train segmenter
      {"SegTrainingOptions.data_dir", "--data", {"train"}},
      {"SegTrainingOptions.out_dir", "--out", {"train"}},
      {"SegTrainingOptions.epochs", "--epochs", {"train"}},
      {"SegTrainingOptions.batch", "--batch", {"train"}},
      {"SegTrainingOptions.size", "--size", {"train"}},
      {"SegTrainingOptions.learning_rate", "--lr", {"train"}},
      {"SegTrainingOptions.lr_step_epochs", "--lr-step", {"train"}},
      {"SegTrainingOptions.max_frames", "--max-frames", {"train"}},
      {"SegTrainingOptions.threads", "--threads", {"train"}},
      {"SegTrainingOptions.device", "--device", {"train"}},
  };
  return table;
}

std::string FlagForField(const std::string& command, const std::string& field) {
  for (const FieldFlag& f : FieldFlags()) {
    if (f.field != field) continue;
    for (const std::string& c : f.commands) {
      if (c == command) return f.flag;
    }
  }
  return {};
}

std::string CommandLineMessage(const std::string& command, const OptionError& error) {
  const std::string flag = FlagForField(command, error.field());
  return flag.empty() ? error.what() : flag + ": " + error.problem();
}

}  // namespace endoscale::app
