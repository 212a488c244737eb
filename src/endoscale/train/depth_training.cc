#include "endoscale/train/depth_training.h"

#include <ATen/ATen.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>

#include <Eigen/Core>
#include <Eigen/LU>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/progress.h"
#include "endoscale/core/threads.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/metrics/depth_metrics.h"
#include "endoscale/train/epoch_data.h"
#include "endoscale/train/losses.h"
#include "endoscale/train/monodepth2_model.h"

namespace endoscale::train {
namespace {

namespace fs = std::filesystem;
constexpr int kScales = 4;

// One sequence at the training size, undistorted: images (CV_8UC3 BGR), depths (CV_32F mm,
// empty when not loaded) and the pinhole K of the training size.
struct SequenceData {
  std::vector<cv::Mat> images, depths;
  Eigen::Matrix3d K;
};

struct Sample {
  int sequence = 0, frame = 0;  // the target frame; frame - 1 and frame + 1 are its sources
};

// Maps that undistort an image of `camera` to its own K (identity maps when it has none).
std::pair<cv::Mat, cv::Mat> UndistortMaps(const Camera& camera) {
  if (!camera.HasDistortion()) return {};
  cv::Mat K, D(camera.params().coeffs, true), map1, map2;
  cv::eigen2cv(camera.K(), K);
  const cv::Size size(camera.width(), camera.height());
  if (camera.params().model == DistortionModel::kFisheye) {
    cv::fisheye::initUndistortRectifyMap(K, D, cv::Mat(), K, size, CV_32FC1, map1, map2);
  } else {
    cv::initUndistortRectifyMap(K, D, cv::Mat(), K, size, CV_32FC1, map1, map2);
  }
  return {map1, map2};
}

SequenceData LoadSequence(const fs::path& dir, cv::Size size, bool with_depth) {
  const Camera camera = LoadCamera((dir / "camera.yaml").string());
  const auto [map1, map2] = UndistortMaps(camera);
  SequenceData data;
  data.K = camera.Resized(size.width, size.height).K();
  for (const std::string& stem : SequenceFrameStems(dir.string())) {
    const std::string image_path = (dir / (stem + ".png")).string();
    cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
    if (image.empty()) throw InputError(image_path, "cannot read the image");
    if (image.cols != camera.width() || image.rows != camera.height()) {
      throw InputError(image_path, "is " + std::to_string(image.cols) + "x" +
                                       std::to_string(image.rows) + ", its camera.yaml says " +
                                       std::to_string(camera.width()) + "x" +
                                       std::to_string(camera.height()));
    }
    if (!map1.empty()) cv::remap(image, image, map1, map2, cv::INTER_LINEAR, cv::BORDER_REFLECT);
    cv::resize(image, image, size, 0, 0, cv::INTER_AREA);
    data.images.push_back(image);
    if (!with_depth) continue;
    const std::string depth_path = (dir / (stem + ".depth.tiff")).string();
    cv::Mat depth = cv::imread(depth_path, cv::IMREAD_UNCHANGED);
    if (depth.empty() || depth.type() != CV_32F)
      throw InputError(depth_path, "cannot read the float32 ground-truth depth");
    if (!map1.empty()) cv::remap(depth, depth, map1, map2, cv::INTER_NEAREST, cv::BORDER_CONSTANT);
    cv::resize(depth, depth, size, 0, 0, cv::INTER_NEAREST);
    data.depths.push_back(depth);
  }
  return data;
}

std::vector<SequenceData> LoadSplit(const std::string& data_dir, const std::string& split,
                                    cv::Size size, bool with_depth) {
  std::vector<SequenceData> sequences;
  for (const std::string& name : ReadSplit(data_dir, split))
    sequences.push_back(LoadSequence(fs::path(data_dir) / name, size, with_depth));
  return sequences;
}

std::vector<Sample> MakeSamples(const std::vector<SequenceData>& sequences, int max_samples) {
  std::vector<Sample> samples;
  for (int s = 0; s < static_cast<int>(sequences.size()); ++s) {
    for (int f = 1; f + 1 < static_cast<int>(sequences[s].images.size()); ++f) {
      if (max_samples > 0 && static_cast<int>(samples.size()) >= max_samples) return samples;
      samples.push_back({s, f});
    }
  }
  return samples;
}

// torchvision's ColorJitter(0.2, 0.2, 0.2, 0.1) factors, applied in that order; the hue is
// rotated in YIQ space (the linear approximation of an HSV hue shift).
struct ColorJitter {
  double brightness = 1, contrast = 1, saturation = 1, hue_turns = 0;

  static ColorJitter Draw(std::mt19937_64& rng) {
    std::uniform_real_distribution<double> factor(0.8, 1.2), hue(-0.1, 0.1);
    ColorJitter j;
    j.brightness = factor(rng);
    j.contrast = factor(rng);
    j.saturation = factor(rng);
    j.hue_turns = hue(rng);
    return j;
  }

  at::Tensor Apply(const at::Tensor& rgb) const {  // (3, H, W)
    const at::Tensor grey_weights = at::tensor({0.299f, 0.587f, 0.114f}).view({3, 1, 1});
    at::Tensor x = (rgb * brightness).clamp(0, 1);
    const at::Tensor mean_grey = (x * grey_weights).sum(0).mean();
    x = ((x - mean_grey) * contrast + mean_grey).clamp(0, 1);
    const at::Tensor grey = (x * grey_weights).sum(0, true);
    x = ((x - grey) * saturation + grey).clamp(0, 1);
    Eigen::Matrix3f to_yiq;
    to_yiq << 0.299f, 0.587f, 0.114f, 0.596f, -0.274f, -0.322f, 0.211f, -0.523f, 0.312f;
    const float a = static_cast<float>(2 * M_PI * hue_turns);
    Eigen::Matrix3f rotate;
    rotate << 1, 0, 0, 0, std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a);
    const Eigen::Matrix<float, 3, 3, Eigen::RowMajor> m = to_yiq.inverse() * rotate * to_yiq;
    const at::Tensor M = at::from_blob(const_cast<float*>(m.data()), {3, 3}, at::kFloat).clone();
    return at::matmul(M, x.reshape({3, -1})).reshape(x.sizes()).clamp(0, 1);
  }
};

// frames[0..2] = t - 1, t, t + 1, each (B, 3, H, W): the originals (for the losses) and the
// augmented images (for the networks); K (B, 4, 4); gt (B, 1, H, W) or undefined.
struct Batch {
  std::array<at::Tensor, 3> frames, augmented;
  at::Tensor K, gt;
};

Batch MakeBatch(const std::vector<SequenceData>& sequences, const std::vector<Sample>& samples,
                const std::vector<int>& indices, bool with_depth, std::mt19937_64* rng) {
  std::array<std::vector<at::Tensor>, 3> frames, augmented;
  std::vector<at::Tensor> Ks, gts;
  std::uniform_real_distribution<double> unit(0, 1);
  for (int i : indices) {
    const Sample& sample = samples[i];
    const SequenceData& seq = sequences[sample.sequence];
    const bool flip = rng && unit(*rng) < 0.5;
    const bool jitter = rng && unit(*rng) < 0.5;
    const ColorJitter color = jitter ? ColorJitter::Draw(*rng) : ColorJitter{};
    for (int k = 0; k < 3; ++k) {
      at::Tensor x = RgbTensorFromBgr(seq.images[sample.frame - 1 + k]);
      if (flip) x = x.flip({2}).contiguous();
      frames[k].push_back(x);
      augmented[k].push_back(jitter ? color.Apply(x) : x);
    }
    Eigen::Matrix4f K = Eigen::Matrix4f::Identity();
    K.topLeftCorner<3, 3>() = seq.K.cast<float>();
    if (flip) K(0, 2) = seq.images[0].cols - 1 - K(0, 2);
    const Eigen::Matrix<float, 4, 4, Eigen::RowMajor> K_row = K;
    Ks.push_back(at::from_blob(const_cast<float*>(K_row.data()), {4, 4}, at::kFloat).clone());
    if (with_depth) {
      const cv::Mat& d = seq.depths[sample.frame];
      at::Tensor gt = at::from_blob(d.data, {1, d.rows, d.cols}, at::kFloat).clone();
      gts.push_back(flip ? gt.flip({2}).contiguous() : gt);
    }
  }
  Batch batch;
  for (int k = 0; k < 3; ++k) {
    batch.frames[k] = at::stack(frames[k]);
    batch.augmented[k] = at::stack(augmented[k]);
  }
  batch.K = at::stack(Ks);
  if (with_depth) batch.gt = at::stack(gts);
  return batch;
}

at::Tensor DepthFromDisparity(const at::Tensor& disp, const DepthTrainingOptions& o) {
  const double min_disp = 1 / o.max_depth, max_disp = 1 / o.min_depth;
  return 1 / (min_disp + (max_disp - min_disp) * disp);
}

// Scale-invariant log error per image, sqrt(mean d^2 - (mean d)^2) with d = ln depth - ln gt
// over 0 < gt <= max_gt (Eigen et al.'s loss with lambda = 1: blind to the image's scale, which
// the network cannot know), averaged over the images that have such pixels; undefined when none.
at::Tensor SilogLoss(const at::Tensor& depth, const at::Tensor& gt, double max_gt) {
  std::vector<at::Tensor> per_image;
  for (int64_t i = 0; i < depth.size(0); ++i) {
    const at::Tensor g = gt[i];
    const at::Tensor valid = (g > 0) & (g <= max_gt);
    if (valid.sum().item<int64_t>() < 2) continue;
    const at::Tensor d = at::log(depth[i].masked_select(valid)) - at::log(g.masked_select(valid));
    per_image.push_back(at::sqrt(((d - d.mean()).pow(2)).mean() + 1e-8));
  }
  if (per_image.empty()) return {};
  return at::stack(per_image).mean();
}

struct StepLoss {
  at::Tensor total;
  double photometric = 0;  // scale 0's reprojection term
};

// The pose of source k (0: t - 1, 2: t + 1) relative to the target, cam_source_from_cam_target.
at::Tensor SourcePose(Monodepth2Model& model, const Batch& b, int k) {
  const at::Tensor pair = k == 0 ? at::cat({b.augmented[0], b.augmented[1]}, 1)
                                 : at::cat({b.augmented[1], b.augmented[2]}, 1);
  const PoseOutput pose = model.pose->forward(model.pose_encoder->forward(pair));
  return TransformFromParameters(pose.axis_angle.select(1, 0), pose.translation.select(1, 0),
                                 /*invert=*/k == 0);
}

StepLoss ComputeLoss(Monodepth2Model& model, const Batch& b, const DepthTrainingOptions& o) {
  const std::vector<at::Tensor> disparities =
      model.depth->forward(model.encoder->forward(b.augmented[1]));
  const std::array<at::Tensor, 2> poses = {SourcePose(model, b, 0), SourcePose(model, b, 2)};
  const int64_t H = b.frames[1].size(2), W = b.frames[1].size(3);
  StepLoss result;
  at::Tensor total = at::zeros({}, at::kFloat);
  at::Tensor depth0;
  for (int s = 0; s < kScales; ++s) {
    const at::Tensor disp_full =
        at::upsample_bilinear2d(disparities[s], {H, W}, /*align_corners=*/false);
    const at::Tensor depth = DepthFromDisparity(disp_full, o);
    if (s == 0) depth0 = depth;
    std::vector<at::Tensor> warped;
    for (int k = 0; k < 2; ++k)
      warped.push_back(WarpToTarget(b.frames[k == 0 ? 0 : 2], depth, b.K, poses[k]));
    const MinReprojection reprojection =
        MinimumReprojection(b.frames[1], {b.frames[0], b.frames[2]}, warped, 1e-5);
    const at::Tensor photometric = reprojection.loss.mean();
    if (s == 0) result.photometric = photometric.item<double>();
    const at::Tensor colour_s =
        s == 0 ? b.frames[1]
               : at::adaptive_avg_pool2d(b.frames[1],
                                         {disparities[s].size(2), disparities[s].size(3)});
    total = total + photometric +
            o.smoothness_weight / std::pow(2.0, s) * EdgeAwareSmoothness(disparities[s], colour_s);
  }
  total = total / kScales;
  if (o.supervised_weight > 0 && b.gt.defined()) {
    const at::Tensor silog = SilogLoss(depth0, b.gt, o.max_gt_mm);
    if (silog.defined()) total = total + o.supervised_weight * silog;
  }
  result.total = total;
  return result;
}

void Validate(Monodepth2Model& model, const std::vector<SequenceData>& sequences,
              const DepthTrainingOptions& o, DepthEpochLog& log) {
  model.Train(false);
  torch::NoGradGuard no_grad;
  DepthMetricsOptions metric_options;
  metric_options.max_depth_mm = o.max_gt_mm;
  metric_options.median_scaling = true;
  double abs_rel = 0, sq_rel = 0, rmse = 0, a1 = 0;
  int frames = 0;
  for (const SequenceData& seq : sequences) {
    for (size_t f = 0; f < seq.images.size(); ++f) {
      if (o.max_val_frames > 0 && frames >= o.max_val_frames) break;
      const at::Tensor x = RgbTensorFromBgr(seq.images[f]).unsqueeze(0);
      const at::Tensor depth =
          DepthFromDisparity(model.depth->forward(model.encoder->forward(x))[0], o)
              .squeeze()
              .contiguous();
      const cv::Mat pred(static_cast<int>(depth.size(0)), static_cast<int>(depth.size(1)), CV_32F,
                         depth.data_ptr<float>());
      const Expected<DepthMetrics> m = ComputeDepthMetrics(pred, seq.depths[f], metric_options);
      if (!m) continue;  // a frame without valid ground truth
      abs_rel += m->abs_rel;
      sq_rel += m->sq_rel;
      rmse += m->rmse;
      a1 += m->a1;
      ++frames;
    }
  }
  log.val_frames = frames;
  if (frames > 0) {
    log.val_abs_rel = abs_rel / frames;
    log.val_sq_rel = sq_rel / frames;
    log.val_rmse = rmse / frames;
    log.val_a1 = a1 / frames;
  }
  model.Train(true);
}

void AppendCsv(const fs::path& path, const DepthEpochLog& e) {
  const bool fresh = !fs::exists(path);
  std::ofstream out(path, std::ios::app);
  if (!out) throw InputError(path.string(), "cannot write the training log");
  if (fresh) {
    out << "epoch,train_loss,train_photometric,val_abs_rel,val_sq_rel,val_rmse,val_a1,val_frames,"
           "learning_rate,seconds,samples_per_second\n";
  }
  out << e.epoch << "," << e.train_loss << "," << e.train_photometric << "," << e.val_abs_rel << ","
      << e.val_sq_rel << "," << e.val_rmse << "," << e.val_a1 << "," << e.val_frames << ","
      << e.learning_rate << "," << e.seconds << "," << e.samples_per_second << "\n";
}

using ModuleList = std::vector<std::pair<std::string, torch::nn::Module*>>;

ModuleList Modules(Monodepth2Model& m) {
  return {{"encoder", m.encoder.get()},
          {"depth", m.depth.get()},
          {"pose_encoder", m.pose_encoder.get()},
          {"pose", m.pose.get()}};
}

void SaveCheckpoint(Monodepth2Model& model, torch::optim::Adam& optimizer, int epoch,
                    double best_abs_rel, const fs::path& path) {
  torch::serialize::OutputArchive archive;
  for (auto& [name, module] : Modules(model)) {
    torch::serialize::OutputArchive sub;
    module->save(sub);
    archive.write(name, sub);
  }
  torch::serialize::OutputArchive optimizer_archive;
  optimizer.save(optimizer_archive);
  archive.write("optimizer", optimizer_archive);
  archive.write("epoch", torch::tensor({static_cast<int64_t>(epoch)}));
  archive.write("best_abs_rel", torch::tensor({best_abs_rel}, torch::kFloat64));
  archive.save_to(path.string() + ".tmp");
  fs::rename(path.string() + ".tmp", path);
}

// Returns the epoch the checkpoint ends and its best validation Abs Rel.
std::pair<int, double> LoadTrainingCheckpoint(Monodepth2Model& model, torch::optim::Adam& optimizer,
                                              const fs::path& path) {
  if (!fs::exists(path)) throw InputError(path.string(), "nothing to resume from");
  torch::serialize::InputArchive archive;
  archive.load_from(path.string());
  for (auto& [name, module] : Modules(model)) {
    torch::serialize::InputArchive sub;
    archive.read(name, sub);
    module->load(sub);
  }
  torch::serialize::InputArchive optimizer_archive;
  archive.read("optimizer", optimizer_archive);
  optimizer.load(optimizer_archive);
  at::Tensor epoch, best;
  archive.read("epoch", epoch);
  archive.read("best_abs_rel", best);
  return {static_cast<int>(epoch.item<int64_t>()), best.item<double>()};
}

}  // namespace

void DepthTrainingOptions::Check() const {
  CheckTrainingBasics("DepthTrainingOptions", {data_dir, out_dir, epochs, batch, size, 32,
                                               learning_rate, lr_step_epochs, threads});
  if (!(smoothness_weight >= 0))
    throw OptionError("DepthTrainingOptions.smoothness_weight", "must be >= 0");
  if (!(supervised_weight >= 0))
    throw OptionError("DepthTrainingOptions.supervised_weight", "must be >= 0");
  if (!(min_depth > 0 && max_depth > min_depth))
    throw OptionError("DepthTrainingOptions.min_depth",
                      "and max_depth: need 0 < min_depth < max_depth");
  if (!(max_gt_mm > 0)) throw OptionError("DepthTrainingOptions.max_gt_mm", "must be positive");
  if (max_samples < 0 || max_val_frames < 0)
    throw OptionError("DepthTrainingOptions.max_samples", "and max_val_frames: must be >= 0");
}

DepthTrainingResult TrainDepth(const DepthTrainingOptions& o, std::ostream& log,
                               bool progress_bar) {
  o.Check();
  at::set_num_threads(ResolveThreadCount(o.threads));
  const bool supervised = o.supervised_weight > 0;
  const std::vector<SequenceData> train = LoadSplit(o.data_dir, "train", o.size, supervised);
  const std::vector<Sample> samples = MakeSamples(train, o.max_samples);
  if (samples.empty()) {
    throw InputError(o.data_dir,
                     "no training samples (splits.json 'train' sequences of at least 3 frames)");
  }
  std::vector<SequenceData> val = LoadSplit(o.data_dir, "val", o.size, /*with_depth=*/true);
  DepthTrainingResult result;
  result.train_samples = static_cast<int>(samples.size());
  fs::create_directories(o.out_dir);
  const fs::path checkpoint = fs::path(o.out_dir) / "checkpoint.pt";
  const fs::path csv = fs::path(o.out_dir) / "log.csv";
  result.best_weights = (fs::path(o.out_dir) / "best").string();

  torch::manual_seed(o.seed);
  Monodepth2Model model;
  torch::optim::Adam optimizer(model.Parameters(), torch::optim::AdamOptions(o.learning_rate));
  int first_epoch = 1;
  double best_abs_rel = std::numeric_limits<double>::infinity();
  if (o.resume) {
    const auto [epoch, best] = LoadTrainingCheckpoint(model, optimizer, checkpoint);
    first_epoch = epoch + 1;
    best_abs_rel = best;
    log << "train depth: resuming after epoch " << epoch << "\n";
  } else if (fs::exists(csv)) {
    fs::remove(csv);
  }
  model.Train(true);
  const int steps_per_epoch = static_cast<int>((samples.size() + o.batch - 1) / o.batch);
  for (int epoch = first_epoch; epoch <= o.epochs; ++epoch) {
    DepthEpochLog e;
    e.epoch = epoch;
    e.learning_rate = o.learning_rate *
                      (o.lr_step_epochs > 0 ? std::pow(0.1, (epoch - 1) / o.lr_step_epochs) : 1.0);
    SetAdamLearningRate(optimizer, e.learning_rate);
    std::mt19937_64 rng = EpochGenerator(o.seed, epoch);
    const std::vector<int> order = ShuffledOrder(samples.size(), rng);
    const auto start = std::chrono::steady_clock::now();
    ProgressBar bar(log, progress_bar, steps_per_epoch);
    double loss_sum = 0, photometric_sum = 0;
    for (int step = 0; step < steps_per_epoch; ++step) {
      const size_t begin = static_cast<size_t>(step) * o.batch;
      const std::vector<int> idx(order.begin() + begin,
                                 order.begin() + std::min(order.size(), begin + o.batch));
      const Batch batch = MakeBatch(train, samples, idx, supervised, o.augment ? &rng : nullptr);
      // The auto-masking noise is drawn from the global generator: seeded per step.
      torch::manual_seed(o.seed * 7919 + static_cast<uint64_t>(epoch) * 100003 + step);
      const StepLoss loss = ComputeLoss(model, batch, o);
      optimizer.zero_grad();
      loss.total.backward();
      optimizer.step();
      const double value = loss.total.item<double>();
      ENDOSCALE_CHECK(std::isfinite(value), "train depth: the loss is " << value << " at epoch "
                                                                        << epoch << " step "
                                                                        << step);
      result.step_losses.push_back(value);
      loss_sum += value;
      photometric_sum += loss.photometric;
      bar.Tick(step + 1);
    }
    bar.Done();
    e.train_loss = loss_sum / steps_per_epoch;
    e.train_photometric = photometric_sum / steps_per_epoch;
    e.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    e.samples_per_second = samples.size() / e.seconds;
    Validate(model, val, o, e);
    result.val_frames = e.val_frames;
    const double score = e.val_frames > 0 ? e.val_abs_rel : e.train_loss;
    if (score < best_abs_rel) {
      best_abs_rel = score;
      SaveMonodepth2(model, result.best_weights, o.size.width, o.size.height, /*half=*/true);
    }
    SaveMonodepth2(model, (fs::path(o.out_dir) / "last").string(), o.size.width, o.size.height,
                   /*half=*/false);
    SaveCheckpoint(model, optimizer, epoch, best_abs_rel, checkpoint);
    AppendCsv(csv, e);
    log << "train depth: epoch " << epoch << "/" << o.epochs << " loss " << e.train_loss
        << " (photometric " << e.train_photometric << "), val Abs Rel " << e.val_abs_rel << ", a1 "
        << e.val_a1 << " over " << e.val_frames << " frames, " << e.samples_per_second
        << " samples/s\n";
    result.epochs.push_back(e);
  }
  return result;
}

double MeasureDepthTrainingThroughput(cv::Size size, int batch, int steps, int threads) {
  at::set_num_threads(ResolveThreadCount(threads));
  torch::manual_seed(1);
  DepthTrainingOptions o;
  o.size = size;
  Monodepth2Model model;
  model.Train(true);
  torch::optim::Adam optimizer(model.Parameters(), torch::optim::AdamOptions(o.learning_rate));
  Batch b;
  for (int k = 0; k < 3; ++k) {
    b.frames[k] = at::rand({batch, 3, size.height, size.width});
    b.augmented[k] = b.frames[k];
  }
  b.K = at::eye(4).unsqueeze(0).repeat({batch, 1, 1});
  b.K.select(1, 0).select(1, 0).fill_(0.8 * size.width);
  b.K.select(1, 1).select(1, 1).fill_(0.8 * size.width);
  b.K.select(1, 0).select(1, 2).fill_(size.width / 2.0);
  b.K.select(1, 1).select(1, 2).fill_(size.height / 2.0);
  auto step = [&] {
    const StepLoss loss = ComputeLoss(model, b, o);
    optimizer.zero_grad();
    loss.total.backward();
    optimizer.step();
  };
  step();  // warm-up
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < steps; ++i) step();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return steps * batch / seconds;
}

}  // namespace endoscale::train
