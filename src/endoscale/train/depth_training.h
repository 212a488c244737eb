#pragma once

#include <cstdint>
#include <functional>
#include <opencv2/core/types.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "endoscale/datasets/training_sequences.h"

namespace endoscale::train {

// Monodepth2's self-supervised monocular training (Godard et al., ICCV 2019) on the sequences
// of a dataset in any training layout (datasets/training_sequences.h: endoscale synth's, SCARED,
// Hamlyn, or videos and frame folders with one calibration), from random weights or from
// Monodepth2-format weights (`init_dir`: fine-tuning).
//
// A sample is a frame t with its neighbours t - 1 and t + 1 of the same sequence. The depth
// network sees frame t, the pose network the pairs (t - 1, t) and (t, t + 1) in time order
// (the first pose inverted). Per scale s = 0..3 the disparity is upsampled to the training
// size, mapped to depth 1 / (1/max_depth + (1/min_depth - 1/max_depth) disp), and the two
// neighbours are warped into frame t with the intrinsics of the sequence's calibration;
//   L_s = photometric_weight
//           * mean_pixels min(pe(warped_-1), pe(warped_+1), pe(I_-1), pe(I_+1))  (auto-masking)
//       + smoothness_weight / 2^s * EdgeAwareSmoothness(disp_s / mean(disp_s), I_t at s)
// with pe = 0.85 (1 - SSIM) / 2 + 0.15 L1 (train/losses.h); L = mean_s L_s, plus, when
// supervised_weight > 0 (synth layout only), supervised_weight * SILog(depth_0, gt) with, per
// image,
//   SILog = sqrt(mean d^2 - (mean d)^2), d = ln depth - ln gt over 0 < gt <= max_gt_mm
// (Eigen et al.'s loss with lambda = 1, fully scale-invariant: the output stays relative); plus,
// when pose_supervised_weight > 0 (synth layout only: its frames' world_from_cam), for the
// samples whose three frames have true poses and whose target has ground-truth depth,
//   pose_supervised_weight * mean_pairs (|a - a_true|_1 + |t - s t_true|_1)
// where (a, t) is the pose network's output for a pair (earlier, later): axis-angle (rad) and
// translation of cam_later_from_cam_earlier; a_true and t_true (mm) the true motion, mirrored
// with the images when they are flipped; s = median over the target's ground-truth pixels of
// depth_0 / gt (not differentiated), the true translation in the depth network's units, which is
// what the warps need; plus, when shaft_weight > 0 (synth layout only: its part labels), per
// image whose target has ground truth and at least 50 pixels each of shaft (label 1) and
// tissue (label 0), each more than 2 px from the other labels,
//   shaft_weight * | iqm_shaft d - iqm_tissue d |,  d = ln depth_0 - ln gt
// (iqm: the interquartile mean; ShaftToTissueLoss, train/losses.h), averaged over those
// images: how far the map puts the shaft from its tissue, which SILog over the whole image
// barely sees (the shaft is a few % of the pixels) and which the instruments' scale fit passes
// on to the whole map (ShaftToTissueLogBias, metrics/depth_metrics.h, is its median form);
// plus, when anchor_weight > 0, the anchor to the starting weights' depth (anchor_weight below).
// With mask_instruments (synth layout only), the target's instrument pixels (any part label
// > 0) are left out of the photometric term: the instruments move on their own, and the warps
// assume a rigid scene. On rendered frames the sensor noise dominates the photometric error
// (the neighbours shifted by half a pixel, no geometry, score better than the true depth and
// poses: bench/photometric_floor.py, docs/results.md), so the photometric loss alone does not
// teach the motion there; the true-pose term teaches it directly. Networks see
// colour-augmented images (brightness, contrast, saturation +-20 %, hue +-0.1 turn, with
// probability 1/2), the losses the originals; both are flipped horizontally with probability
// 1/2 (cx mirrored). Calibrations with distortion are undistorted to their pinhole K first.
//
// Static samples are skipped: a camera that does not move gives the photometric loss nothing
// to learn depth from (auto-masking then masks the whole image). The test: the median, over
// the pixels, of the optical flow's magnitude (OpenCV's DIS flow on the grey images at the
// training size) from t to t - 1 and from t to t + 1; a sample whose two medians are both
// below min_flow_percent of the training width is skipped (0.2 %: 0.64 px at 320x256; chosen
// on rendered sequences, whose samples all move by 0.98 px or more at 320x256, and on the real
// EndoNeRF video of a still camera, whose samples move by 0.29 px in the median (p10 0.14, max
// 2.58); checked on the moving EndoVis 2017 clip, all kept). A fraction of the width, not
// pixels, so that the test does not depend on the training size. The median, not the mean, so
// that a tool moving in front of a still camera does not count as camera motion. Each sample's
// two medians (px) and whether it was kept go to out_dir/motion.csv.
//
// What keeps best/ where validation frames have ground truth (DepthTrainingOptions.best_by):
//   kAbsRel: the depth's median-scaled Abs Rel;
//   kAbsRelPlusShaftBias: that plus the shaft's mean bias against its tissue (true labels);
//   kPipelineMetric: the whole pipeline's metric Abs Rel (segmenter, poses, scale from the
//                    shafts) on the validation frames, by DepthTrainingOptions.pipeline_score.
//                    The one of the three that ranked candidate models as the product figures
//                    did (docs/results.md, "Averaging run G's epochs").
enum class BestBy { kAbsRel, kAbsRelPlusShaftBias, kPipelineMetric };
std::string ToString(BestBy best_by);         // "abs_rel", "abs_rel+shaft", "metric"
BestBy ParseBestBy(const std::string& name);  // throws OptionError naming the field

// What the depth encoder's batch norm layers do while training (the depth decoder has none).
//   kTrain: as PyTorch's train(): a batch is normalised by its own statistics, and the running
//           statistics the layer keeps for inference move towards them (momentum 0.1), as
//           Monodepth2 trains from scratch.
//   kFrozen: every batch is normalised by the running statistics the weights came with, which
//           stay as they were (the layers' scale and shift still learn). For fine-tuning: at a
//           batch of 8 the running statistics follow the new data within an epoch, whatever the
//           learning rate, and that alone costs a trained model its accuracy (docs/results.md,
//           "Batch norm in fine-tuning": 0.058 -> 0.059 Abs Rel at a rate of 1e-12 on its own
//           training data, 0.071 on other scenes).
//   kAuto: kFrozen when starting from weights (init_dir), else kTrain; on resume, the checkpoint's
//          mode (a mode given otherwise is refused, naming the checkpoint).
// The pose encoder's batch norm always trains: held at its statistics, the pose network learnt
// worse (docs/results.md, "Fine-tuning rates and the pose network").
enum class BatchNormMode { kAuto, kTrain, kFrozen };
std::string ToString(BatchNormMode mode);                   // "auto", "train", "frozen"
BatchNormMode ParseBatchNormMode(const std::string& name);  // throws OptionError naming the field

// The precision of the networks' forward passes in training (their backward follows). The
// weights, the optimiser, the losses (warps, SSIM, smoothness) and validation stay in fp32:
// pixel coordinates in bf16 (8 bits of mantissa) would be off by a pixel at 320 wide.
//   kFloat32: fp32 throughout (bit-reproducible on one machine).
//   kBFloat16: the networks under LibTorch's autocast to bf16 (convolutions and linear layers
//              in bf16, the rest as autocast decides), as torch.autocast does. Fast on CPUs with
//              AVX512-BF16 or AMX (CpuHasFastBfloat16) and on CUDA GPUs that have bf16; slow
//              elsewhere.
enum class TrainingPrecision { kFloat32, kBFloat16 };
std::string ToString(TrainingPrecision precision);  // "fp32", "bf16"
// "fp32", "bf16", or "auto" (AutoPicksBfloat16, as for inference). Throws OptionError naming
// DepthTrainingOptions.precision for another name, or for bf16 where CheckBfloat16Runs refuses
// it.
TrainingPrecision ParseTrainingPrecision(const std::string& name, const std::string& device);

struct DepthTrainingOptions {
  std::string data_dir, out_dir;
  TrainingLayout layout = TrainingLayout::kSynth;
  std::string calibration;     // the video layout's camera file (ignored by the others)
  TrainingSplitOptions split;  // split files, or the held-out tail of each sequence
  // Monodepth2-format weights to start from: encoder.pth and depth.pth, with pose_encoder.pth and
  // pose.pth when there (else, as from the shipped depth-only model, the pose encoder starts
  // from the depth encoder: InitialisePoseEncoderFromDepthEncoder; the pose decoder from random
  // weights). Empty: random weights. Ignored on resume (the checkpoint has them).
  std::string init_dir;
  bool freeze_depth = false;  // train the pose network only (depth encoder and decoder fixed)
  BatchNormMode batch_norm = BatchNormMode::kAuto;
  double min_flow_percent = 0.2;  // the motion test's threshold, % of the training width (0: off)
  // Passes over the training samples. 0: validate the starting weights (init_dir) and stop:
  // the training frames are not read, log.csv gets their epoch-0 row and motion.csv the
  // validation targets' motion, nothing else is written (how a blend's weight is chosen,
  // BlendMonodepth2).
  int epochs = 20;
  int batch = 8;
  cv::Size size{320, 256};  // training size, sides multiples of 32
  double learning_rate = 1e-4;
  int lr_step_epochs = 15;  // multiply the learning rate by 0.1 every this many epochs (0: never)
  // Linear warm-up: step k (0-based, counted over the whole run, so a resume continues it)
  // trains at learning_rate * (k + 1) / warmup_steps until k + 1 = warmup_steps. For
  // fine-tuning: Adam's first steps move every weight by about the full rate whatever its
  // gradient (m / sqrt(v) = sign(g) at step 1), which knocks a trained model off its optimum
  // (docs/results.md, "Fine-tuning rates and the pose network"). 0: off.
  int warmup_steps = 0;
  // The pose networks' own learning rate (scheduled as learning_rate is), for fine-tuning: a
  // trained depth network wants a small rate (1e-5; 1e-4 degrades it, docs/results.md), at which
  // a pose decoder that starts from random weights learns nothing. 0: learning_rate.
  double pose_learning_rate = 0;
  double smoothness_weight = 1e-3;
  // Weight of the photometric (minimum reprojection) term. 0: a supervised fine-tuning of the
  // depth alone (synth), the pose network neither run nor changed unless the true-pose term is
  // on; needs a supervised term.
  double photometric_weight = 1;
  double supervised_weight = 0;       // weight of the SILog term on ground-truth depth (0: off)
  double pose_supervised_weight = 0;  // weight of the true-pose term (0: off; synth only)
  double shaft_weight = 0;            // weight of the shaft-to-tissue term (0: off; synth only)
  bool mask_instruments = false;      // instrument pixels out of the photometric term (synth only)
  // Weight of the anchor to the starting weights (0: off; needs init_dir, also on resume, where
  // it must name the weights the run started from: the checkpoint keeps a fingerprint of them
  // and refuses others, and a resume with the anchor off or on where the run had it on or off):
  // per image,
  //   anchor_weight * SILog(depth_0, depth_init)
  // where depth_init is the depth of init_dir's depth networks, frozen (batch norm at its
  // running statistics, no gradient), on the target as the losses see it (flipped with it, not
  // colour-augmented). Scale-invariant, as SILog above: the map's shape is held, not its scale,
  // which the instruments fix. Learning without forgetting (Li and Hoiem, 2016) for a
  // self-supervised fine-tuning, whose photometric loss kept falling on rendered frames while
  // the depth drifted (docs/results.md, "Anchoring a fine-tuning to its start"). Any layout.
  double anchor_weight = 0;
  // What validation keeps as "best" (with ground truth; see TrainDepth): the median-scaled Abs
  // Rel, or that plus val_shaft_abs_bias where frames have part labels. A frame's scale fitted on
  // the shaft is off by about its bias, so the metric Abs Rel the pipeline gets is near the sum.
  // Keep it on resume: the checkpoint's best score is by the run's rule.
  BestBy best_by = BestBy::kAbsRel;
  // For BestBy::kPipelineMetric (needed there, unused otherwise): the pipeline's metric Abs Rel
  // on the validation frames of weights in `weights_dir` (Monodepth2's encoder.pth and
  // depth.pth, float32; the folder is rewritten for each call), lower is better; NaN where no
  // frame got a metric depth. Called after each epoch's validation, and for epoch 0. An
  // InputError it throws for epoch 0 stops the run; after an epoch it is logged as a warning and
  // the epoch scored NaN, so that the epoch's checkpoint is still written. The CLI
  // runs eval's pipeline on the synthetic layout's val split; this library does not link the
  // pipeline, so it takes the scoring as a function.
  std::function<double(const std::string& weights_dir)> pipeline_score;
  double min_depth = 0.1, max_depth = 100;  // Monodepth2's disparity-to-depth range
  double max_gt_mm = 150;                   // ground truth counted up to this depth
  int threads = 0;                          // 0: all cores
  // Where the networks train and validate: "cpu", "cuda", "cuda:N" (with a CUDA build of
  // LibTorch, CheckDevice). Frames are read, augmented and batched on the CPU, then moved.
  // last/ and best/ hold CPU tensors; checkpoint.pt is read onto the run's device whatever
  // device wrote it, so a run resumes on either. The auto-masking noise is drawn from the
  // device's generator: a CUDA run does not repeat a CPU run's steps bit for bit.
  std::string device = "cpu";
  TrainingPrecision precision = TrainingPrecision::kFloat32;
  uint64_t seed = 1;
  int max_samples = 0;     // 0: every training sample; else the first N (quick runs)
  int max_val_frames = 0;  // 0: every validation frame
  bool augment = true;
  bool resume = false;  // continue from out_dir/checkpoint.pt at its epoch boundary
  void Check() const;   // throws InputError naming the option
};

struct DepthEpochLog {
  int epoch = 0;
  double train_loss = 0;         // mean total loss over the epoch's steps
  double train_photometric = 0;  // mean of the reprojection part alone (scale 0)
  double train_pose = 0;         // mean of the true-pose term, unweighted (0: off)
  double train_shaft = 0;        // mean of the shaft-to-tissue term, unweighted (0: off)
  double train_anchor = 0;       // mean of the anchor term, unweighted (0: off)
  // Validation at the training size: depth metrics, median-scaled per frame, over the
  // validation frames with ground truth (val_frames of them); and the held-out photometric
  // error over the validation targets (val_targets of them): per pixel the smaller pe of the two
  // warped neighbours (no auto-masking: the error of the depth and pose), averaged.
  double val_abs_rel = 0, val_sq_rel = 0, val_rmse = 0, val_a1 = 0;
  int val_frames = 0;
  double val_photometric = 0;
  int val_targets = 0;
  // The pose's error where the validation targets have true poses and depth (synth): per target
  // and neighbour, the mean over the target's ground-truth pixels of the distance (px) between
  // where the predicted and the true motion move the pixel, the predicted translation brought
  // to mm by the depth's s (above); and the mean true motion of the pixels, for scale (a pose
  // of no motion errs by about that much).
  double val_pose_flow_error_px = 0, val_true_flow_px = 0;
  int val_pose_targets = 0;
  // Where the validation frames have part labels (synth): the median over those frames of
  // ShaftToTissueLogBias (metrics/depth_metrics.h) of the predicted depth, as a fraction
  // (exp(bias) - 1). The instruments' scale fit inherits it and median scaling cannot see it:
  // a map can have a low val_abs_rel and a shaft off its tissue.
  double val_shaft_bias = 0;
  // The mean over those frames of |exp(ShaftToTissueLogBias) - 1|: how far, typically, a
  // frame's shaft-fitted scale is off its tissue's (the median above can be 0 with every frame
  // off, half one way and half the other).
  double val_shaft_abs_bias = 0;
  int val_shaft_frames = 0;
  // Under BestBy::kPipelineMetric: pipeline_score's value for the epoch's weights (NaN where no
  // frame got a metric depth); 0 otherwise.
  double val_pipeline_abs_rel = 0;
  // The rates of the epoch's last step (ScheduledLearningRate): the depth networks', the pose's.
  double learning_rate = 0, pose_learning_rate = 0;
  double seconds = 0, samples_per_second = 0;
};

struct DepthTrainingResult {
  // This run's epochs (after a resume: the new ones); a fresh run's first row is epoch 0, the
  // starting weights' validation (the "before" of a fine-tuning), and with epochs = 0 its only.
  std::vector<DepthEpochLog> epochs;
  std::vector<double> step_losses;  // every step's loss, in order (this run's)
  std::string best_weights;         // out_dir/best: the best validation epoch, float16 ("" at 0)
  int train_samples = 0, val_frames = 0, val_targets = 0;
  int static_train_samples = 0, static_val_targets = 0;  // skipped by the motion test
  // The validation targets' photometric error with the neighbours not warped at all (per pixel
  // the smaller pe of the two): what a depth and pose must beat.
  double val_photometric_unwarped = 0;
  bool pose_initialised = false;  // init_dir held the pose network too
};

// Adam on the loss above, with the order of samples and the augmentation drawn from
// (seed, epoch) and the auto-masking noise from (seed, step), so that a run resumed at an
// epoch boundary continues exactly as an uninterrupted one. After each epoch: validation
// metrics, a row of out_dir/log.csv, out_dir/checkpoint.pt (networks, optimiser, epoch: what
// --resume reads, a LibTorch archive), the four networks in Monodepth2's files under
// out_dir/last (encoder.pth, depth.pth, pose_encoder.pth, pose.pth; float32, loadable by
// Monodepth2's PyTorch code) and, when validation improved, the same under out_dir/best in
// float16. Validation decides "best": the depth metrics where validation frames have ground
// truth (by best_by), else the held-out photometric error, else the training loss; with
// freeze_depth, whose depth metrics cannot change, the pose's flow error where targets have
// true poses, else the held-out photometric error, else the training loss (ValidationScore).
// Progress to `log`. Throws InputError for bad options, a dataset without (moving) samples
// (with epochs = 0: without validation frames with depth or validation targets),
// unreadable files or init weights that are not Monodepth2's networks.
DepthTrainingResult TrainDepth(const DepthTrainingOptions& options, std::ostream& log,
                               bool progress_bar);

// The score an epoch's validation keeps out_dir/best by (lower is better), TrainDepth's rule:
// under BestBy::kPipelineMetric, val_pipeline_abs_rel (infinite where it is NaN); else without
// freeze_depth and with validation frames with ground truth, val_abs_rel, plus
// val_shaft_abs_bias under BestBy::kAbsRelPlusShaftBias where frames had part labels; with
// freeze_depth and targets with true poses, the pose's flow error; else the held-out
// photometric error; else the training loss (infinite for epoch 0, which has none).
double ValidationScore(const DepthEpochLog& epoch, const DepthTrainingOptions& options);

// The learning rate of the run's step `step` (0-based, over the whole run) in `epoch` (1-based):
// learning_rate, times 0.1 per lr_step_epochs completed epochs, times the warm-up's
// min(1, (step + 1) / warmup_steps).
double ScheduledLearningRate(const DepthTrainingOptions& options, int epoch, int64_t step);
// The same for the pose networks: pose_learning_rate (or learning_rate) on the same schedule.
double ScheduledPoseLearningRate(const DepthTrainingOptions& options, int epoch, int64_t step);

// Throughput of the training step alone on random tensors of `size` (no data loading):
// samples per second over `steps` steps after one warm-up step, with `threads` threads, on
// `device` (CheckDevice's names; a CUDA step is timed to its end, synchronised), in `precision`;
// with `anchored`, the step also runs the anchor term's frozen depth networks
// (DepthTrainingOptions.anchor_weight; random weights, which cost what trained ones do).
double MeasureDepthTrainingThroughput(cv::Size size, int batch, int steps, int threads,
                                      const std::string& device = "cpu",
                                      TrainingPrecision precision = TrainingPrecision::kFloat32,
                                      bool anchored = false);

// Where the blend's pose networks came from.
enum class BlendedPose {
  kInterpolated,  // both folders had them: blended as the depth networks are
  kToOnly,        // only `to` had them (a fine-tuning of a depth-only model): copied from it
  kFromOnly,      // only `from` had them: copied from it
  kNone,          // neither: the blend is depth-only too
};
std::string ToString(BlendedPose pose);  // "interpolated", "to's", "from's", "none"

// What BlendMonodepth2 wrote.
struct Monodepth2Blend {
  BlendedPose pose = BlendedPose::kNone;
  int width = 0, height = 0;  // the training size both encoder.pth files record (0: none)
};

// The weight-space interpolation of two Monodepth2 models (WiSE-FT: Wortsman et al., "Robust
// fine-tuning of zero-shot models", CVPR 2022): every floating-point parameter and buffer, the
// batch norm running statistics included,
//   theta = (1 - weight) theta_from + weight theta_to,   0 <= weight <= 1
// (in float32: weight 0 gives `from` exactly, 1 gives `to`); integer buffers
// (num_batches_tracked) are `to`'s. Meant for a fine-tuning: `from` the weights it started
// from, `to` its result, which typically lie in one basin of the loss, so that points between
// them can beat both; choose the weight by validation (for the shipped model and its start, the
// validation's choice was better by validation and not on the pipeline's figures:
// docs/results.md, "Blending the fine-tuned model with its start"). The depth networks always;
// the pose networks (which predict the motion from the images alone) blended when both folders
// have them, else copied from the one that has them (BlendedPose), so that a blend of a
// depth-only model with its fine-tuning keeps the pose network that fine-tuning trained, for a
// further fine-tuning. Its translations are in the fine-tuned depth's scale, not the blend's, so
// a held-out photometric error of such a blend is the pose's as much as the depth's. Writes
// Monodepth2's files to out_dir (SaveMonodepth2), float16 when `half`. Throws InputError for a
// weight outside [0, 1] (naming "weight"), a folder or file that is missing or not Monodepth2's
// networks (naming it, as LoadMonodepth2 does), or two models that record different training
// sizes (naming both).
Monodepth2Blend BlendMonodepth2(const std::string& from_dir, const std::string& to_dir,
                                double weight, const std::string& out_dir, bool half);

}  // namespace endoscale::train
