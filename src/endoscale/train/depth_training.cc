#include "endoscale/train/depth_training.h"

#include <ATen/ATen.h>
#include <ATen/autocast_mode.h>
#include <torch/cuda.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <array>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <opencv2/calib3d.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>
#include <opencv2/videoio.hpp>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <tuple>
#include <utility>

#include "endoscale/checkpoint/checkpoint.h"
#include "endoscale/checkpoint/device.h"
#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/progress.h"
#include "endoscale/core/statistics.h"
#include "endoscale/core/threads.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/metrics/depth_metrics.h"
#include "endoscale/train/epoch_data.h"
#include "endoscale/train/losses.h"
#include "endoscale/train/monodepth2_model.h"

namespace endoscale::train {
namespace {

namespace fs = std::filesystem;
constexpr int kScales = 4;

// The frames a training needs of one sequence, at the training size, undistorted: images
// (CV_8UC3 BGR), ground-truth depths (CV_32F mm) and true camera poses (world_from_cam, mm) by
// frame index, and the pinhole K of the training size.
struct SequenceData {
  std::map<int, cv::Mat> images, depths, labels;  // labels: CV_8U part labels (synth)
  std::map<int, Eigen::Matrix4d> world_from_cam;
  Eigen::Matrix3d K;
  int video_ended_at = -1;  // the frame a video ended at before the last needed one, else -1
};

using Sample = FrameRef;  // the target frame; frame - 1 and frame + 1 are its sources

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

// Which frames of each sequence are read: images; depths for validation (and for the supervised
// terms); true camera poses for the validation's pose error (and for the true-pose term).
struct FramesNeeded {
  std::set<int> images, depths, poses, labels;  // labels: for the validation's shaft bias
};

class SequenceLoader {
 public:
  SequenceLoader(const TrainingSequence& sequence, cv::Size size)
      : sequence_(sequence), camera_(sequence.camera, sequence.camera_source), size_(size) {
    std::tie(map1_, map2_) = UndistortMaps(camera_);
  }

  SequenceData Load(const FramesNeeded& needed) const {
    SequenceData data;
    data.K = camera_.Resized(size_.width, size_.height).K();
    if (sequence_.video.empty()) {
      for (int f : needed.images) data.images[f] = Prepared(ReadImage(f), cv::INTER_LINEAR);
    } else {
      ReadVideo(needed.images, data);
    }
    for (int f : needed.depths) {
      const cv::Mat depth = ReadTrainingDepth(sequence_, f);
      if (!depth.empty()) data.depths[f] = Prepared(depth, cv::INTER_NEAREST);
    }
    for (int f : needed.poses) {
      if (const auto pose = ReadTrainingPose(sequence_, f)) data.world_from_cam[f] = *pose;
    }
    for (int f : needed.labels) {
      const cv::Mat labels = ReadTrainingLabels(sequence_, f);
      // Undistorted and resized as the depth is (nearest neighbour, 0 outside).
      if (!labels.empty()) data.labels[f] = Prepared(labels, cv::INTER_NEAREST);
    }
    return data;
  }

 private:
  cv::Mat ReadImage(int f) const {
    const std::string& path = sequence_.images.at(f);
    cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
    if (image.empty()) throw InputError(path, "cannot read the image");
    CheckSize(image, path);
    return image;
  }

  // Decodes the video in order up to the last needed frame, keeping the needed ones.
  void ReadVideo(const std::set<int>& needed, SequenceData& data) const {
    if (needed.empty()) return;
    cv::VideoCapture video(sequence_.video);
    if (!video.isOpened()) throw InputError(sequence_.video, "cannot open the video");
    cv::Mat frame;
    for (int f = 0; f <= *needed.rbegin(); ++f) {
      if (!video.read(frame) || frame.empty()) {
        // Containers may declare more frames than they hold: the frames after this are
        // missing, and TrainDepth leaves out what needs them.
        data.video_ended_at = f;
        return;
      }
      if (!needed.count(f)) continue;
      cv::Mat left = sequence_.stacked_stereo
                         ? frame(cv::Rect(0, 0, frame.cols, frame.rows / 2)).clone()
                         : frame;
      CheckSize(left, sequence_.video + " frame " + std::to_string(f));
      data.images[f] = Prepared(left, cv::INTER_LINEAR);
    }
  }

  void CheckSize(const cv::Mat& image, const std::string& where) const {
    if (image.cols == camera_.width() && image.rows == camera_.height()) return;
    throw InputError(where, "is " + std::to_string(image.cols) + "x" + std::to_string(image.rows) +
                                ", its calibration (" + sequence_.camera_source + ") says " +
                                std::to_string(camera_.width()) + "x" +
                                std::to_string(camera_.height()));
  }

  // Undistorted, then resized to the training size (area for images, nearest for depth).
  cv::Mat Prepared(cv::Mat m, int remap_interpolation) const {
    const bool is_depth = remap_interpolation == cv::INTER_NEAREST;
    if (!map1_.empty()) {
      cv::remap(m, m, map1_, map2_, remap_interpolation,
                is_depth ? cv::BORDER_CONSTANT : cv::BORDER_REFLECT);
    }
    cv::resize(m, m, size_, 0, 0, is_depth ? cv::INTER_NEAREST : cv::INTER_AREA);
    return m;
  }

  const TrainingSequence& sequence_;
  Camera camera_;
  cv::Size size_;
  cv::Mat map1_, map2_;
};

// `train_depths` / `train_poses` / `train_labels`: the training targets' depths / their three
// frames' poses / the targets' part labels too.
std::vector<FramesNeeded> FramesOf(const TrainingSplit& split, size_t sequences, bool train_depths,
                                   bool train_poses, bool train_labels) {
  std::vector<FramesNeeded> needed(sequences);
  auto with_neighbours = [&](const FrameRef& t, bool poses) {
    for (int k = -1; k <= 1; ++k) {
      needed[t.sequence].images.insert(t.frame + k);
      if (poses) needed[t.sequence].poses.insert(t.frame + k);
    }
  };
  for (const FrameRef& t : split.train) {
    with_neighbours(t, train_poses);
    if (train_depths) needed[t.sequence].depths.insert(t.frame);
    if (train_labels) needed[t.sequence].labels.insert(t.frame);
  }
  for (const FrameRef& v : split.val) {
    needed[v.sequence].images.insert(v.frame);
    needed[v.sequence].depths.insert(v.frame);
    needed[v.sequence].labels.insert(v.frame);
  }
  for (const FrameRef& v : split.val_targets) with_neighbours(v, /*poses=*/true);
  return needed;
}

// The frames that are there: targets whose frames (with their neighbours when
// `with_neighbours`) a video ended before are left out.
std::vector<FrameRef> Present(const std::vector<FrameRef>& refs,
                              const std::vector<SequenceData>& sequences, bool with_neighbours) {
  std::vector<FrameRef> present;
  for (const FrameRef& r : refs) {
    const auto& images = sequences[r.sequence].images;
    bool all = images.count(r.frame) > 0;
    if (with_neighbours) all = all && images.count(r.frame - 1) && images.count(r.frame + 1);
    if (all) present.push_back(r);
  }
  return present;
}

// The median of the DIS optical flow's magnitude from `from` to `to` (grey, training size), px.
double MedianFlow(const cv::Mat& from, const cv::Mat& to) {
  cv::Mat a, b, flow;
  cv::cvtColor(from, a, cv::COLOR_BGR2GRAY);
  cv::cvtColor(to, b, cv::COLOR_BGR2GRAY);
  cv::Ptr<cv::DISOpticalFlow> dis = cv::DISOpticalFlow::create(cv::DISOpticalFlow::PRESET_MEDIUM);
  dis->calc(a, b, flow);
  std::vector<cv::Mat> uv;
  cv::split(flow, uv);
  cv::Mat magnitude;
  cv::magnitude(uv[0], uv[1], magnitude);
  std::vector<float> values(magnitude.begin<float>(), magnitude.end<float>());
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  return values[values.size() / 2];
}

// The targets whose camera moves (the motion test of the header), with a row of motion.csv
// per target. Returns the kept ones; `skipped` counts the others.
std::vector<Sample> MovingTargets(const std::vector<Sample>& targets,
                                  const std::vector<SequenceData>& sequences,
                                  const std::vector<TrainingSequence>& listed, double min_flow_px,
                                  const char* split, std::ostream& csv, int& skipped) {
  std::vector<Sample> kept;
  skipped = 0;
  for (const Sample& t : targets) {
    const auto& images = sequences[t.sequence].images;
    const cv::Mat& target = images.at(t.frame);
    const double before = MedianFlow(target, images.at(t.frame - 1));
    const double after = MedianFlow(target, images.at(t.frame + 1));
    const bool moving = min_flow_px <= 0 || std::max(before, after) >= min_flow_px;
    csv << split << "," << listed[t.sequence].name << "," << t.frame << "," << before << ","
        << after << "," << (moving ? 1 : 0) << "\n";
    if (moving) {
      kept.push_back(t);
    } else {
      ++skipped;
    }
  }
  return kept;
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
// augmented images (for the networks); K (B, 4, 4); gt (B, 1, H, W) or undefined; and, for
// the true-pose term, per sample and pair ((t - 1, t), (t, t + 1)) the true motion
// cam_later_from_cam_earlier as axis-angle (B, 2, 3) and translation in mm (B, 2, 3), with
// pose_known (B) false where a frame has no true pose (undefined without the term); the
// targets' part labels for the shaft term and the photometric mask (undefined without them).
struct Batch {
  std::array<at::Tensor, 3> frames, augmented;
  at::Tensor K, gt;
  at::Tensor labels;  // (B, 1, H, W) uint8 part labels of the targets (zeros: none), or undefined
  at::Tensor true_axis_angle, true_translation_mm, pose_known;
};

// cam_later_from_cam_earlier from the two cameras' world_from_cam.
Eigen::Matrix4d MotionBetween(const Eigen::Matrix4d& world_from_earlier,
                              const Eigen::Matrix4d& world_from_later) {
  Eigen::Isometry3d later(world_from_later), earlier(world_from_earlier);
  return (later.inverse() * earlier).matrix();
}

// The true motions of a sample's two pairs, or nullopt when one of its frames has no pose.
std::optional<std::array<Eigen::Matrix4d, 2>> TrueMotions(const SequenceData& seq, int frame) {
  const auto& poses = seq.world_from_cam;
  if (!poses.count(frame - 1) || !poses.count(frame) || !poses.count(frame + 1)) {
    return std::nullopt;
  }
  return std::array<Eigen::Matrix4d, 2>{MotionBetween(poses.at(frame - 1), poses.at(frame)),
                                        MotionBetween(poses.at(frame), poses.at(frame + 1))};
}

// A per-pixel map of `frame` (CV_32F depth or CV_8U labels at `size`) as a (1, H, W) tensor of
// `type`, flipped horizontally when `flip`; zeros when the frame has none.
at::Tensor FrameMap(const std::map<int, cv::Mat>& maps, int frame, cv::Size size,
                    at::ScalarType type, bool flip) {
  const auto it = maps.find(frame);
  at::Tensor t = it == maps.end()
                     ? at::zeros({1, size.height, size.width}, type)
                     : at::from_blob(it->second.data, {1, size.height, size.width}, type).clone();
  return flip ? t.flip({2}).contiguous() : t;
}

// What a batch carries besides the images.
struct BatchContents {
  bool depth = false, pose = false, labels = false;
};

Batch MakeBatch(const std::vector<SequenceData>& sequences, const std::vector<Sample>& samples,
                const std::vector<int>& indices, BatchContents with, std::mt19937_64* rng) {
  std::array<std::vector<at::Tensor>, 3> frames, augmented;
  std::vector<at::Tensor> Ks, gts, labels;
  std::vector<at::Tensor> true_axis_angle, true_translation;
  std::vector<uint8_t> pose_known;
  std::uniform_real_distribution<double> unit(0, 1);
  for (int i : indices) {
    const Sample& sample = samples[i];
    const SequenceData& seq = sequences[sample.sequence];
    const bool flip = rng && unit(*rng) < 0.5;
    const bool jitter = rng && unit(*rng) < 0.5;
    const ColorJitter color = jitter ? ColorJitter::Draw(*rng) : ColorJitter{};
    for (int k = 0; k < 3; ++k) {
      at::Tensor x = RgbTensorFromBgr(seq.images.at(sample.frame - 1 + k));
      if (flip) x = x.flip({2}).contiguous();
      frames[k].push_back(x);
      augmented[k].push_back(jitter ? color.Apply(x) : x);
    }
    Eigen::Matrix4f K = Eigen::Matrix4f::Identity();
    K.topLeftCorner<3, 3>() = seq.K.cast<float>();
    if (flip) K(0, 2) = seq.images.at(sample.frame).cols - 1 - K(0, 2);
    const Eigen::Matrix<float, 4, 4, Eigen::RowMajor> K_row = K;
    Ks.push_back(at::from_blob(const_cast<float*>(K_row.data()), {4, 4}, at::kFloat).clone());
    const cv::Size size = seq.images.at(sample.frame).size();
    // A frame without ground truth gets zeros: the SILog term leaves such images out. Without
    // labels, zeros too (all tissue): no shaft term, nothing masked.
    if (with.depth) gts.push_back(FrameMap(seq.depths, sample.frame, size, at::kFloat, flip));
    if (with.labels) labels.push_back(FrameMap(seq.labels, sample.frame, size, at::kByte, flip));
    if (with.pose) {
      const auto motions = TrueMotions(seq, sample.frame);
      pose_known.push_back(motions.has_value());
      std::vector<float> axis_angle, translation;
      for (int k = 0; k < 2; ++k) {
        const Eigen::Matrix4d m = motions ? (*motions)[k] : Eigen::Matrix4d::Identity();
        const Eigen::AngleAxisd rotation(Eigen::Matrix3d(m.topLeftCorner<3, 3>()));
        const Eigen::Vector3d a = rotation.angle() * rotation.axis();
        for (int c = 0; c < 3; ++c) {
          axis_angle.push_back(static_cast<float>(a[c]));
          translation.push_back(static_cast<float>(m(c, 3)));
        }
      }
      MotionParameters motion{at::tensor(axis_angle).view({2, 3}),
                              at::tensor(translation).view({2, 3})};
      if (flip) motion = MirroredHorizontally(motion);
      true_axis_angle.push_back(motion.axis_angle);
      true_translation.push_back(motion.translation);
    }
  }
  Batch batch;
  for (int k = 0; k < 3; ++k) {
    batch.frames[k] = at::stack(frames[k]);
    batch.augmented[k] = at::stack(augmented[k]);
  }
  batch.K = at::stack(Ks);
  if (with.depth) batch.gt = at::stack(gts);
  if (with.labels) batch.labels = at::stack(labels);
  if (with.pose) {
    batch.true_axis_angle = at::stack(true_axis_angle);
    batch.true_translation_mm = at::stack(true_translation);
    batch.pose_known =
        at::tensor(std::vector<int64_t>(pose_known.begin(), pose_known.end())).to(at::kBool);
  }
  return batch;
}

// The batch on `device` (MakeBatch builds it on the CPU; on the CPU this copies nothing).
Batch OnDevice(Batch b, const at::Device& device) {
  const auto move = [&](at::Tensor& t) {
    if (t.defined()) t = t.to(device);
  };
  for (int k = 0; k < 3; ++k) {
    move(b.frames[k]);
    move(b.augmented[k]);
  }
  for (at::Tensor* t :
       {&b.K, &b.gt, &b.labels, &b.true_axis_angle, &b.true_translation_mm, &b.pose_known})
    move(*t);
  return b;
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

// LibTorch's autocast to bf16 on `device`'s type while it lives, when `precision` asks for it
// (TrainingPrecision::kBFloat16), as torch.autocast(device_type, torch.bfloat16) does: the
// state it found is restored, and the bf16 copies of the weights it cached are dropped on the
// outermost exit. Around the networks' forward passes only.
class NetworkAutocast {
 public:
  NetworkAutocast(TrainingPrecision precision, const at::Device& device)
      : on_(precision == TrainingPrecision::kBFloat16), cuda_(device.is_cuda()) {
    if (!on_) return;
    was_enabled_ = cuda_ ? at::autocast::is_enabled() : at::autocast::is_cpu_enabled();
    was_type_ =
        cuda_ ? at::autocast::get_autocast_gpu_dtype() : at::autocast::get_autocast_cpu_dtype();
    Set(true, at::kBFloat16);
    at::autocast::increment_nesting();
  }
  ~NetworkAutocast() {
    if (!on_) return;
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
    Set(was_enabled_, was_type_);
  }
  NetworkAutocast(const NetworkAutocast&) = delete;
  NetworkAutocast& operator=(const NetworkAutocast&) = delete;

 private:
  void Set(bool enabled, at::ScalarType type) const {
    if (cuda_) {
      at::autocast::set_autocast_gpu_dtype(type);
      at::autocast::set_enabled(enabled);
    } else {
      at::autocast::set_autocast_cpu_dtype(type);
      at::autocast::set_cpu_enabled(enabled);
    }
  }
  bool on_, cuda_;
  bool was_enabled_ = false;
  at::ScalarType was_type_ = at::kBFloat16;
};

// The loss and, detached, its parts for the log. Tensors on the training device, read (Value)
// after the step: reading one is a wait for the device, and the step needs no part's value.
struct StepLoss {
  at::Tensor total;
  at::Tensor photometric;  // scale 0's reprojection term (undefined when off)
  at::Tensor pose;         // the true-pose term, unweighted (undefined: off or no sample has one)
  at::Tensor shaft;        // the shaft-to-tissue term, unweighted (undefined: off or no image)
  at::Tensor anchor;       // the anchor term, unweighted (undefined: off)
};

double Value(const at::Tensor& part) { return part.defined() ? part.item<double>() : 0.0; }

// The pose network's output for a pair (earlier, later) of (B, 3, H, W) images: axis-angle and
// translation (B, 1, 3) of cam_later_from_cam_earlier.
MotionParameters PredictMotion(Monodepth2Model& model, const at::Tensor& earlier,
                               const at::Tensor& later) {
  const PoseOutput pose =
      model.pose->forward(model.pose_encoder->forward(at::cat({earlier, later}, 1)));
  // fp32 whatever the networks ran in (NetworkAutocast): the transforms and warps need it.
  return {pose.axis_angle.select(1, 0).to(at::kFloat),
          pose.translation.select(1, 0).to(at::kFloat)};
}

// Source k's pose (0: t - 1, 2: t + 1) relative to the target, cam_source_from_cam_target, from
// the motion of its pair: the pair (t - 1, t) gives cam_t_from_cam_t-1, which is inverted.
at::Tensor SourcePose(const MotionParameters& motion, int k) {
  return TransformFromParameters(motion.axis_angle, motion.translation, /*invert=*/k == 0);
}

// The median over an image's ground-truth pixels (0 < gt <= max_gt) of depth / gt: the depth
// network's units per mm. Undefined where fewer than two such pixels.
std::vector<std::optional<double>> UnitsPerMm(const at::Tensor& depth, const at::Tensor& gt,
                                              double max_gt) {
  std::vector<std::optional<double>> scales;
  for (int64_t i = 0; i < depth.size(0); ++i) {
    const at::Tensor valid = (gt[i] > 0) & (gt[i] <= max_gt);
    if (valid.sum().item<int64_t>() < 2) {
      scales.emplace_back();
      continue;
    }
    scales.emplace_back(
        (depth[i].masked_select(valid) / gt[i].masked_select(valid)).median().item<double>());
  }
  return scales;
}

// The true-pose term of the header, or undefined when no sample of the batch has one.
at::Tensor PoseSupervisionLoss(const std::array<MotionParameters, 2>& motions, const Batch& b,
                               const at::Tensor& depth0, double max_gt) {
  const std::vector<std::optional<double>> scales = UnitsPerMm(depth0.detach(), b.gt, max_gt);
  const at::Tensor pose_known = b.pose_known.to(at::kCPU);  // read once, not once a sample
  std::vector<at::Tensor> per_sample;
  for (int64_t i = 0; i < depth0.size(0); ++i) {
    if (!pose_known[i].item<bool>() || !scales[i]) continue;
    at::Tensor error = at::zeros({}, depth0.options());
    for (int k = 0; k < 2; ++k) {
      const at::Tensor a = motions[k].axis_angle[i].view({3});
      const at::Tensor t = motions[k].translation[i].view({3});
      error = error + (a - b.true_axis_angle[i][k]).abs().sum() +
              (t - *scales[i] * b.true_translation_mm[i][k]).abs().sum();
    }
    per_sample.push_back(error / 2);
  }
  if (per_sample.empty()) return {};
  return at::stack(per_sample).mean();
}

// `networks` on `device` in eval mode (batch norm at its running statistics), without
// gradients: the anchor term's.
std::unique_ptr<Monodepth2DepthNetworks> FrozenDepthNetworks(
    std::unique_ptr<Monodepth2DepthNetworks> networks, const at::Device& device) {
  for (torch::nn::Module* m : {static_cast<torch::nn::Module*>(networks->encoder.get()),
                               static_cast<torch::nn::Module*>(networks->depth.get())}) {
    m->to(device);
    m->eval();
    for (at::Tensor& p : m->parameters()) p.set_requires_grad(false);
  }
  return networks;
}

// The depth the starting weights' frozen depth networks give the target as the losses see it
// (DepthTrainingOptions.anchor_weight): no gradient, (B, 1, H, W) in fp32.
at::Tensor AnchorDepth(Monodepth2DepthNetworks& anchor, const Batch& b,
                       const DepthTrainingOptions& o) {
  const at::NoGradGuard no_grad;
  const at::Tensor disp = anchor.depth->forward(anchor.encoder->forward(b.frames[1]))[0];
  return DepthFromDisparity(disp.to(at::kFloat), o);
}

// `anchor`: the starting weights' networks, frozen, when anchor_weight > 0 (else null).
StepLoss ComputeLoss(Monodepth2Model& model, Monodepth2DepthNetworks* anchor, const Batch& b,
                     const DepthTrainingOptions& o) {
  // Without the photometric and true-pose terms the pose network has nothing to learn: it is
  // not run (a supervised fine-tuning of the depth alone).
  const bool photometric_on = o.photometric_weight > 0;
  const bool pose_on = photometric_on || o.pose_supervised_weight > 0;
  std::vector<at::Tensor> disparities;
  std::array<MotionParameters, 2> motions;
  at::Tensor anchor_depth;
  {  // the networks, and only they, in the run's precision; their outputs in fp32 (PredictMotion)
    const NetworkAutocast autocast(o.precision, b.frames[1].device());
    if (anchor != nullptr) anchor_depth = AnchorDepth(*anchor, b, o);
    disparities = model.depth->forward(model.encoder->forward(b.augmented[1]));
    if (pose_on) {
      motions = {PredictMotion(model, b.augmented[0], b.augmented[1]),
                 PredictMotion(model, b.augmented[1], b.augmented[2])};
    }
  }
  for (at::Tensor& d : disparities) d = d.to(at::kFloat);  // the losses in fp32
  std::array<at::Tensor, 2> poses;
  if (pose_on) poses = {SourcePose(motions[0], 0), SourcePose(motions[1], 2)};
  const int64_t H = b.frames[1].size(2), W = b.frames[1].size(3);
  StepLoss result;
  at::Tensor total = at::zeros({}, b.frames[1].options());
  at::Tensor depth0;
  const at::Tensor instruments_left_out =
      o.mask_instruments && b.labels.defined() ? b.labels : at::Tensor();
  for (int s = 0; s < kScales; ++s) {
    const at::Tensor disp_full =
        at::upsample_bilinear2d(disparities[s], {H, W}, /*align_corners=*/false);
    const at::Tensor depth = DepthFromDisparity(disp_full, o);
    if (s == 0) depth0 = depth;
    if (photometric_on) {
      std::vector<at::Tensor> warped;
      for (int k = 0; k < 2; ++k)
        warped.push_back(WarpToTarget(b.frames[k == 0 ? 0 : 2], depth, b.K, poses[k]));
      const MinReprojection reprojection =
          MinimumReprojection(b.frames[1], {b.frames[0], b.frames[2]}, warped, 1e-5);
      const at::Tensor photometric = PhotometricTerm(reprojection.loss, instruments_left_out);
      if (s == 0) result.photometric = photometric.detach();
      total = total + o.photometric_weight * photometric;
    }
    const at::Tensor colour_s =
        s == 0 ? b.frames[1]
               : at::adaptive_avg_pool2d(b.frames[1],
                                         {disparities[s].size(2), disparities[s].size(3)});
    total = total +
            o.smoothness_weight / std::pow(2.0, s) * EdgeAwareSmoothness(disparities[s], colour_s);
  }
  total = total / kScales;
  if (o.supervised_weight > 0 && b.gt.defined()) {
    const at::Tensor silog = SilogLoss(depth0, b.gt, o.max_gt_mm);
    if (silog.defined()) total = total + o.supervised_weight * silog;
  }
  if (o.shaft_weight > 0 && b.gt.defined() && b.labels.defined()) {
    const at::Tensor shaft = ShaftToTissueLoss(depth0, b.gt, b.labels, o.max_gt_mm);
    if (shaft.defined()) {
      total = total + o.shaft_weight * shaft;
      result.shaft = shaft.detach();
    }
  }
  if (anchor_depth.defined()) {
    const at::Tensor anchored = SilogLoss(depth0, anchor_depth, o.max_depth);
    total = total + o.anchor_weight * anchored;
    result.anchor = anchored.detach();
  }
  if (o.pose_supervised_weight > 0 && b.pose_known.defined() && b.gt.defined()) {
    const at::Tensor pose = PoseSupervisionLoss(motions, b, depth0, o.max_gt_mm);
    if (pose.defined()) {
      total = total + o.pose_supervised_weight * pose;
      result.pose = pose.detach();
    }
  }
  result.total = total;
  return result;
}

at::Tensor BatchOfOne(const cv::Mat& bgr) { return RgbTensorFromBgr(bgr).unsqueeze(0); }

// The smaller pe, per pixel, of the target's two neighbours, warped with `depth` and `poses` or
// (undefined depth) not warped; averaged over the pixels.
double TwoNeighbourError(const std::array<at::Tensor, 3>& frames, const at::Tensor& depth,
                         const std::array<at::Tensor, 2>& poses, const at::Tensor& K) {
  std::array<at::Tensor, 2> errors;
  for (int k = 0; k < 2; ++k) {
    const at::Tensor& source = frames[k == 0 ? 0 : 2];
    const at::Tensor seen = depth.defined() ? WarpToTarget(source, depth, K, poses[k]) : source;
    errors[k] = PhotometricError(seen, frames[1]);
  }
  return at::minimum(errors[0], errors[1]).mean().item<double>();
}

at::Tensor KOf(const SequenceData& seq) {
  Eigen::Matrix4f K = Eigen::Matrix4f::Identity();
  K.topLeftCorner<3, 3>() = seq.K.cast<float>();
  const Eigen::Matrix<float, 4, 4, Eigen::RowMajor> K_row = K;
  return at::from_blob(const_cast<float*>(K_row.data()), {1, 4, 4}, at::kFloat).clone();
}

std::array<at::Tensor, 3> FramesOfTarget(const SequenceData& seq, int frame) {
  return {BatchOfOne(seq.images.at(frame - 1)), BatchOfOne(seq.images.at(frame)),
          BatchOfOne(seq.images.at(frame + 1))};
}

// The validation targets' photometric error with unwarped neighbours (DepthTrainingResult).
double UnwarpedError(const std::vector<SequenceData>& sequences,
                     const std::vector<Sample>& targets) {
  if (targets.empty()) return 0;
  double sum = 0;
  for (const Sample& t : targets) {
    sum += TwoNeighbourError(FramesOfTarget(sequences[t.sequence], t.frame), {}, {}, {});
  }
  return sum / targets.size();
}

// A (1, 4, 4) float transform as Eigen's.
Eigen::Matrix4d EigenTransform(const at::Tensor& transform) {
  const at::Tensor t = transform.reshape({4, 4}).to(at::kCPU, at::kDouble).contiguous();
  return Eigen::Map<const Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(t.data_ptr<double>());
}

struct FlowError {
  double error_px = 0, true_px = 0;
  int pixels = 0;
};

// Over the target's pixels with ground truth (0 < z <= max_gt, mm): where the two transforms
// cam_source_from_cam_target (translations in mm) move each pixel, the mean distance between
// the two (px), and the mean distance the true one moves it. Pixels that either puts behind the
// source camera are left out.
FlowError PoseFlowError(const cv::Mat& gt, const Eigen::Matrix3d& K,
                        const Eigen::Matrix4d& predicted, const Eigen::Matrix4d& truth,
                        double max_gt) {
  const Eigen::Matrix3d K_inv = K.inverse();
  FlowError e;
  for (int v = 0; v < gt.rows; ++v) {
    for (int u = 0; u < gt.cols; ++u) {
      const float z = gt.at<float>(v, u);
      if (!(z > 0 && z <= max_gt)) continue;
      const Eigen::Vector4d p_target((z * (K_inv * Eigen::Vector3d(u, v, 1))).homogeneous());
      const Eigen::Vector3d p_predicted = K * (predicted * p_target).head<3>();
      const Eigen::Vector3d p_true = K * (truth * p_target).head<3>();
      if (p_predicted.z() <= 0 || p_true.z() <= 0) continue;
      const Eigen::Vector2d uv_true = p_true.hnormalized();
      e.error_px += (p_predicted.hnormalized() - uv_true).norm();
      e.true_px += (uv_true - Eigen::Vector2d(u, v)).norm();
      ++e.pixels;
    }
  }
  if (e.pixels > 0) {
    e.error_px /= e.pixels;
    e.true_px /= e.pixels;
  }
  return e;
}

struct PoseErrorSum {
  double error_px = 0, true_px = 0;
  int targets = 0;
};

// Adds a validation target's PoseFlowError, averaged over its two neighbours, when it has true
// poses and ground-truth depth; the predicted translations brought to mm by UnitsPerMm.
void AddPoseFlowError(const SequenceData& seq, int frame, const at::Tensor& depth,
                      const std::array<at::Tensor, 2>& source_from_target, double max_gt,
                      PoseErrorSum& sum) {
  const auto motions = TrueMotions(seq, frame);
  const auto gt = seq.depths.find(frame);
  if (!motions || gt == seq.depths.end()) return;
  const at::Tensor gt_tensor =
      at::from_blob(gt->second.data, {1, 1, gt->second.rows, gt->second.cols}, at::kFloat);
  const std::optional<double> units_per_mm = UnitsPerMm(depth.to(at::kCPU), gt_tensor, max_gt)[0];
  if (!units_per_mm || !(*units_per_mm > 0)) return;
  FlowError mean;
  for (int k = 0; k < 2; ++k) {
    Eigen::Matrix4d predicted = EigenTransform(source_from_target[k]);
    predicted.topRightCorner<3, 1>() /= *units_per_mm;
    // The pair (t - 1, t) gives cam_t_from_cam_t-1: the source's pose is its inverse.
    const Eigen::Matrix4d truth =
        k == 0 ? Eigen::Isometry3d((*motions)[0]).inverse().matrix() : (*motions)[1];
    const FlowError e = PoseFlowError(gt->second, seq.K, predicted, truth, max_gt);
    if (e.pixels == 0) return;
    mean.error_px += e.error_px / 2;
    mean.true_px += e.true_px / 2;
  }
  sum.error_px += mean.error_px;
  sum.true_px += mean.true_px;
  ++sum.targets;
}

void Validate(Monodepth2Model& model, const std::vector<SequenceData>& sequences,
              const std::vector<FrameRef>& val_frames, const std::vector<Sample>& val_targets,
              const DepthTrainingOptions& o, DepthEpochLog& log) {
  model.Train(false);
  torch::NoGradGuard no_grad;
  const at::Device device(o.device);
  auto depth_of = [&](const at::Tensor& x) {
    return DepthFromDisparity(model.depth->forward(model.encoder->forward(x))[0], o);
  };
  DepthMetricsOptions metric_options;
  metric_options.max_depth_mm = o.max_gt_mm;
  metric_options.median_scaling = true;
  double abs_rel = 0, sq_rel = 0, rmse = 0, a1 = 0;
  int frames = 0;
  std::vector<double> shaft_biases;
  for (const FrameRef& v : val_frames) {
    if (o.max_val_frames > 0 && frames >= o.max_val_frames) break;
    const SequenceData& seq = sequences[v.sequence];
    const auto gt = seq.depths.find(v.frame);
    if (gt == seq.depths.end()) continue;
    const at::Tensor depth =
        depth_of(BatchOfOne(seq.images.at(v.frame)).to(device)).squeeze().to(at::kCPU).contiguous();
    const cv::Mat pred(static_cast<int>(depth.size(0)), static_cast<int>(depth.size(1)), CV_32F,
                       depth.data_ptr<float>());
    const Expected<DepthMetrics> m = ComputeDepthMetrics(pred, gt->second, metric_options);
    if (!m) continue;  // a frame without valid ground truth
    if (const auto labels = seq.labels.find(v.frame); labels != seq.labels.end()) {
      if (const auto bias = ShaftToTissueLogBias(pred, gt->second, labels->second, o.max_gt_mm))
        shaft_biases.push_back(*bias);
    }
    abs_rel += m->abs_rel;
    sq_rel += m->sq_rel;
    rmse += m->rmse;
    a1 += m->a1;
    ++frames;
  }
  log.val_frames = frames;
  if (frames > 0) {
    log.val_abs_rel = abs_rel / frames;
    log.val_sq_rel = sq_rel / frames;
    log.val_rmse = rmse / frames;
    log.val_a1 = a1 / frames;
  }
  log.val_shaft_frames = static_cast<int>(shaft_biases.size());
  if (!shaft_biases.empty()) {
    log.val_shaft_bias = std::exp(Median(shaft_biases)) - 1;
    for (double b : shaft_biases) log.val_shaft_abs_bias += std::abs(std::exp(b) - 1);
    log.val_shaft_abs_bias /= shaft_biases.size();
  }
  double photometric = 0;
  int targets = 0;
  PoseErrorSum pose_error;
  for (const Sample& t : val_targets) {
    if (o.max_val_frames > 0 && targets >= o.max_val_frames) break;
    const SequenceData& seq = sequences[t.sequence];
    std::array<at::Tensor, 3> f = FramesOfTarget(seq, t.frame);
    for (at::Tensor& frame : f) frame = frame.to(device);
    const at::Tensor depth = depth_of(f[1]);
    const std::array<at::Tensor, 2> poses = {SourcePose(PredictMotion(model, f[0], f[1]), 0),
                                             SourcePose(PredictMotion(model, f[1], f[2]), 2)};
    photometric += TwoNeighbourError(f, depth, poses, KOf(seq).to(device));
    ++targets;
    AddPoseFlowError(seq, t.frame, depth, poses, o.max_gt_mm, pose_error);
  }
  log.val_targets = targets;
  if (targets > 0) log.val_photometric = photometric / targets;
  log.val_pose_targets = pose_error.targets;
  if (pose_error.targets > 0) {
    log.val_pose_flow_error_px = pose_error.error_px / pose_error.targets;
    log.val_true_flow_px = pose_error.true_px / pose_error.targets;
  }
  model.Train(true);
}

void AppendCsv(const fs::path& path, const DepthEpochLog& e) {
  const bool fresh = !fs::exists(path);
  std::ofstream out(path, std::ios::app);
  if (!out) throw InputError(path.string(), "cannot write the training log");
  if (fresh) {
    out << "epoch,train_loss,train_photometric,val_abs_rel,val_sq_rel,val_rmse,val_a1,val_frames,"
           "val_photometric,val_targets,learning_rate,seconds,samples_per_second,"
           "val_pose_flow_error_px,val_true_flow_px,val_pose_targets,train_pose,val_shaft_bias,"
           "val_shaft_frames,train_shaft,val_shaft_abs_bias,pose_learning_rate,train_anchor,"
           "val_pipeline_abs_rel\n";
  }
  out << e.epoch << "," << e.train_loss << "," << e.train_photometric << "," << e.val_abs_rel << ","
      << e.val_sq_rel << "," << e.val_rmse << "," << e.val_a1 << "," << e.val_frames << ","
      << e.val_photometric << "," << e.val_targets << "," << e.learning_rate << "," << e.seconds
      << "," << e.samples_per_second << "," << e.val_pose_flow_error_px << "," << e.val_true_flow_px
      << "," << e.val_pose_targets << "," << e.train_pose << "," << e.val_shaft_bias << ","
      << e.val_shaft_frames << "," << e.train_shaft << "," << e.val_shaft_abs_bias << ","
      << e.pose_learning_rate << "," << e.train_anchor << "," << e.val_pipeline_abs_rel << "\n";
}

using ModuleList = std::vector<std::pair<std::string, torch::nn::Module*>>;

ModuleList Modules(Monodepth2Model& m) {
  return {{"encoder", m.encoder.get()},
          {"depth", m.depth.get()},
          {"pose_encoder", m.pose_encoder.get()},
          {"pose", m.pose.get()}};
}

// A fingerprint of the anchor term's networks (AnchorModel): the float64 sum of each of their
// parameters and buffers, on the CPU; undefined without an anchor. What a checkpoint keeps, so
// that a resume anchored to other weights than the run's is refused.
at::Tensor AnchorFingerprint(const Monodepth2DepthNetworks* anchor) {
  if (anchor == nullptr) return {};
  std::vector<at::Tensor> sums;
  for (const torch::nn::Module* m : {static_cast<const torch::nn::Module*>(anchor->encoder.get()),
                                     static_cast<const torch::nn::Module*>(anchor->depth.get())}) {
    // Summed on the CPU, whatever the device: the same weights give the same sums.
    for (const at::Tensor& p : m->parameters()) sums.push_back(p.cpu().to(at::kDouble).sum());
    for (const at::Tensor& b : m->buffers()) sums.push_back(b.cpu().to(at::kDouble).sum());
  }
  return at::stack(sums);
}

// `best_score`: the best validation score so far, by ValidationScore (an Abs Rel, a flow error in
// px or a photometric error, whichever decides "best" for the run).
void SaveCheckpoint(Monodepth2Model& model, torch::optim::Adam& optimizer, int epoch,
                    double best_score, bool freeze_depth, bool frozen_batch_norm,
                    const at::Tensor& anchor_fingerprint, const fs::path& path) {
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
  archive.write("best_score", torch::tensor({best_score}, torch::kFloat64));
  // What the optimiser's parameter groups depend on: a resume must train the same networks.
  archive.write("freeze_depth", torch::tensor({static_cast<int64_t>(freeze_depth)}));
  archive.write("frozen_batch_norm", torch::tensor({static_cast<int64_t>(frozen_batch_norm)}));
  archive.write("parameter_groups",
                torch::tensor({static_cast<int64_t>(optimizer.param_groups().size())}));
  if (anchor_fingerprint.defined()) archive.write("anchor_fingerprint", anchor_fingerprint);
  archive.save_to(path.string() + ".tmp");
  fs::rename(path.string() + ".tmp", path);
}

// Returns the epoch the checkpoint ends and its best validation score (checkpoints written
// before the key was named for what it holds call it best_abs_rel). `frozen_batch_norm` comes
// back as the checkpoint's when `batch_norm` is kAuto; a mode given otherwise is refused.
std::pair<int, double> LoadTrainingCheckpoint(Monodepth2Model& model, torch::optim::Adam& optimizer,
                                              bool freeze_depth, BatchNormMode batch_norm,
                                              bool& frozen_batch_norm,
                                              const at::Tensor& anchor_fingerprint,
                                              const fs::path& path, const at::Device& device) {
  if (!fs::exists(path)) throw InputError(path.string(), "nothing to resume from");
  torch::serialize::InputArchive archive;
  // Onto the networks' device, whichever wrote it: the optimiser's moments must be where its
  // parameters are.
  archive.load_from(path.string(), device);
  at::Tensor frozen;
  const bool was_frozen = archive.try_read("freeze_depth", frozen) && frozen.item<int64_t>() != 0;
  if (was_frozen != freeze_depth) {
    throw InputError(path.string(), std::string("was trained with the depth networks ") +
                                        (was_frozen ? "frozen" : "trained") +
                                        ": resume it the same way (freeze_depth " +
                                        (was_frozen ? "on" : "off") + ")");
  }
  at::Tensor bn;  // checkpoints written before the key trained their batch norm
  const bool was_bn_frozen = archive.try_read("frozen_batch_norm", bn) && bn.item<int64_t>() != 0;
  if (batch_norm == BatchNormMode::kAuto) frozen_batch_norm = was_bn_frozen;
  if (was_bn_frozen != frozen_batch_norm) {
    throw InputError(path.string(), std::string("was trained with its batch norm statistics ") +
                                        (was_bn_frozen ? "frozen" : "trained") +
                                        ": resume it the same way (batch_norm " +
                                        (was_bn_frozen ? "frozen" : "train") + ", or auto)");
  }
  at::Tensor groups;  // checkpoints written before the key had one group
  const int64_t saved_groups =
      archive.try_read("parameter_groups", groups) ? groups.item<int64_t>() : 1;
  const auto wanted_groups = static_cast<int64_t>(optimizer.param_groups().size());
  if (saved_groups != wanted_groups) {
    throw InputError(path.string(),
                     "was trained with " +
                         std::string(saved_groups == 2 ? "a pose learning rate of its own"
                                                       : "one learning rate for every network") +
                         ": resume it the same way (pose_learning_rate " +
                         (saved_groups == 2 ? "set, and not equal to learning_rate" : "0") + ")");
  }
  at::Tensor was_anchored_to;  // checkpoints written before the key had no anchor
  const bool was_anchored = archive.try_read("anchor_fingerprint", was_anchored_to);
  if (was_anchored != anchor_fingerprint.defined()) {
    throw InputError(path.string(),
                     std::string("was trained ") + (was_anchored ? "with" : "without") +
                         " the anchor term: resume it the same way (anchor_weight " +
                         (was_anchored ? "> 0, init_dir its starting weights" : "0") + ")");
  }
  if (was_anchored && !at::equal(was_anchored_to.cpu(), anchor_fingerprint)) {
    throw InputError(path.string(),
                     "was anchored to other weights than init_dir's: resume it with the init_dir "
                     "it started from");
  }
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
  if (!archive.try_read("best_score", best)) archive.read("best_abs_rel", best);
  return {static_cast<int>(epoch.item<int64_t>()), best.item<double>()};
}

// Whether the run's batch norm layers keep their running statistics (BatchNormMode).
bool FrozenBatchNorm(const DepthTrainingOptions& o) {
  switch (o.batch_norm) {
    case BatchNormMode::kTrain:
      return false;
    case BatchNormMode::kFrozen:
      return true;
    case BatchNormMode::kAuto:
      return !o.init_dir.empty();
  }
  return false;
}

// Every batch norm layer under `module` in inference mode: normalised by, and keeping, its
// running statistics.
void FreezeBatchNorm(torch::nn::Module& module) {
  for (const std::shared_ptr<torch::nn::Module>& m : module.modules(/*include_self=*/true)) {
    if (dynamic_cast<torch::nn::BatchNorm2dImpl*>(m.get()) != nullptr) m->train(false);
  }
}

// The networks in training mode; the depth networks wholly fixed when frozen, the depth
// encoder's batch norm statistics fixed when frozen_batch_norm (BatchNormMode).
void SetTraining(Monodepth2Model& model, const DepthTrainingOptions& o, bool frozen_batch_norm) {
  model.Train(true);
  if (o.freeze_depth) {
    model.encoder->train(false);
    model.depth->train(false);
  }
  if (frozen_batch_norm) FreezeBatchNorm(*model.encoder);
}

// Whether the pose networks train at a rate of their own (a second parameter group).
bool SeparatePoseRate(const DepthTrainingOptions& o) {
  return !o.freeze_depth && o.pose_learning_rate > 0 && o.pose_learning_rate != o.learning_rate;
}

torch::optim::OptimizerParamGroup Group(std::vector<at::Tensor> parameters, double learning_rate) {
  return torch::optim::OptimizerParamGroup(
      std::move(parameters), std::make_unique<torch::optim::AdamOptions>(learning_rate));
}

// The parameters of an encoder and its decoder, in that order.
std::vector<at::Tensor> ParametersOf(const torch::nn::Module& encoder,
                                     const torch::nn::Module& decoder) {
  std::vector<at::Tensor> all = encoder.parameters();
  for (const at::Tensor& p : decoder.parameters()) all.push_back(p);
  return all;
}

// Which schedule an optimiser parameter group follows: ScheduledLearningRate or
// ScheduledPoseLearningRate.
enum class GroupRate { kDepth, kPose };

// The optimiser's parameter groups, in order, by the rate each follows: every network in one at
// the depth's rate (the layout of the checkpoints written before pose_learning_rate), the pose
// networks alone with the depth frozen, or the depth networks and the pose networks in two, at
// their own rates. The one statement of the layout: TrainedParameters builds the groups from
// it, SetScheduledRates sets their rates by it.
std::vector<GroupRate> GroupLayout(const DepthTrainingOptions& o) {
  if (o.freeze_depth) return {GroupRate::kPose};
  if (SeparatePoseRate(o)) return {GroupRate::kDepth, GroupRate::kPose};
  return {GroupRate::kDepth};
}

double GroupLearningRate(GroupRate rate, const DepthTrainingOptions& o, int epoch, int64_t step) {
  return rate == GroupRate::kPose ? ScheduledPoseLearningRate(o, epoch, step)
                                  : ScheduledLearningRate(o, epoch, step);
}

// The groups of GroupLayout, at the rates of the run's first step. With the depth frozen its
// parameters stop taking gradients.
std::vector<torch::optim::OptimizerParamGroup> TrainedParameters(Monodepth2Model& model,
                                                                 const DepthTrainingOptions& o) {
  const std::vector<GroupRate> layout = GroupLayout(o);
  if (o.freeze_depth) {
    for (at::Tensor p : ParametersOf(*model.encoder, *model.depth)) p.set_requires_grad(false);
  }
  std::vector<torch::optim::OptimizerParamGroup> groups;
  for (const GroupRate rate : layout) {
    // One group alone holds every network that trains; two split depth from pose.
    std::vector<at::Tensor> parameters =
        rate == GroupRate::kPose ? ParametersOf(*model.pose_encoder, *model.pose)
        : layout.size() == 1     ? model.Parameters()
                                 : ParametersOf(*model.encoder, *model.depth);
    groups.push_back(Group(std::move(parameters), GroupLearningRate(rate, o, 1, 0)));
  }
  return groups;
}

// Sets each of TrainedParameters' groups to its rate at the run's step `step`; returns the
// depth's and the pose's.
std::pair<double, double> SetScheduledRates(torch::optim::Adam& optimizer,
                                            const DepthTrainingOptions& o, int epoch,
                                            int64_t step) {
  const std::vector<GroupRate> layout = GroupLayout(o);
  auto& groups = optimizer.param_groups();
  ENDOSCALE_CHECK(groups.size() == layout.size(), "the optimiser's groups are not GroupLayout's");
  for (size_t g = 0; g < groups.size(); ++g) {
    static_cast<torch::optim::AdamOptions&>(groups[g].options())
        .lr(GroupLearningRate(layout[g], o, epoch, step));
  }
  return {ScheduledLearningRate(o, epoch, step), ScheduledPoseLearningRate(o, epoch, step)};
}

void LogEpoch(std::ostream& log, const DepthEpochLog& e, int epochs) {
  log << "train depth: epoch " << e.epoch << "/" << epochs;
  if (e.epoch > 0) {
    log << " loss " << e.train_loss << " (photometric " << e.train_photometric;
    if (e.train_pose > 0) log << ", true-pose term " << e.train_pose;
    if (e.train_shaft > 0) log << ", shaft term " << e.train_shaft;
    if (e.train_anchor > 0) log << ", anchor term " << e.train_anchor;
    log << "),";
  } else {
    log << " (the starting weights):";
  }
  if (e.val_frames > 0)
    log << " val Abs Rel " << e.val_abs_rel << ", a1 " << e.val_a1 << " over " << e.val_frames
        << " frames,";
  if (e.val_targets > 0)
    log << " held-out photometric " << e.val_photometric << " over " << e.val_targets
        << " targets,";
  if (e.val_pose_targets > 0)
    log << " pose flow error " << e.val_pose_flow_error_px << " px (true flow "
        << e.val_true_flow_px << " px),";
  if (e.val_shaft_frames > 0)
    log << " shaft against tissue " << 100 * e.val_shaft_bias << " % (median; mean size "
        << 100 * e.val_shaft_abs_bias << " %) over " << e.val_shaft_frames << " frames,";
  if (std::isnan(e.val_pipeline_abs_rel))
    log << " pipeline: no frame got a metric depth,";
  else if (e.val_pipeline_abs_rel > 0)
    log << " pipeline metric Abs Rel " << e.val_pipeline_abs_rel << ",";
  if (e.epoch > 0) log << " " << e.samples_per_second << " samples/s";
  log << "\n";
}

// The training size an encoder.pth records ("width", "height"; 0 where it has none).
std::pair<int, int> RecordedTrainingSize(const fs::path& encoder_file) {
  const StateDict state = ExtractStateDict(LoadCheckpoint(encoder_file.string()));
  return {ExtraInt(state, "width"), ExtraInt(state, "height")};
}

// to = (1 - weight) from + weight to, tensor by tensor (parameters and buffers, same names:
// both modules are of one class); integer buffers keep `to`'s.
void BlendInto(torch::nn::Module& to, const torch::nn::Module& from, double weight) {
  torch::NoGradGuard no_grad;
  auto from_params = from.named_parameters();
  auto from_buffers = from.named_buffers();
  const auto blend = [&](at::Tensor& target, const at::Tensor& source) {
    if (target.is_floating_point()) target.copy_((1 - weight) * source + weight * target);
  };
  for (auto& p : to.named_parameters()) blend(p.value(), from_params[p.key()]);
  for (auto& b : to.named_buffers()) blend(b.value(), from_buffers[b.key()]);
}

}  // namespace

double ValidationScore(const DepthEpochLog& e, const DepthTrainingOptions& o) {
  if (o.best_by == BestBy::kPipelineMetric) {
    return std::isnan(e.val_pipeline_abs_rel) ? std::numeric_limits<double>::infinity()
                                              : e.val_pipeline_abs_rel;
  }
  if (o.freeze_depth && e.val_pose_targets > 0) return e.val_pose_flow_error_px;
  if (!o.freeze_depth && e.val_frames > 0) {
    const bool with_shaft = o.best_by == BestBy::kAbsRelPlusShaftBias && e.val_shaft_frames > 0;
    return e.val_abs_rel + (with_shaft ? e.val_shaft_abs_bias : 0.0);
  }
  if (e.val_targets > 0) return e.val_photometric;
  return e.epoch == 0 ? std::numeric_limits<double>::infinity() : e.train_loss;
}

std::string ToString(BestBy best_by) {
  switch (best_by) {
    case BestBy::kAbsRel:
      return "abs_rel";
    case BestBy::kAbsRelPlusShaftBias:
      return "abs_rel+shaft";
    case BestBy::kPipelineMetric:
      return "metric";
  }
  return "?";
}

std::string ToString(TrainingPrecision precision) {
  switch (precision) {
    case TrainingPrecision::kFloat32:
      return "fp32";
    case TrainingPrecision::kBFloat16:
      return "bf16";
  }
  return "?";
}

TrainingPrecision ParseTrainingPrecision(const std::string& name, const std::string& device) {
  const char* field = "DepthTrainingOptions.precision";
  if (name == "fp32") return TrainingPrecision::kFloat32;
  if (name == "bf16") {
    CheckBfloat16Runs(device, field);
    return TrainingPrecision::kBFloat16;
  }
  if (name == "auto") {
    return AutoPicksBfloat16(device) ? TrainingPrecision::kBFloat16 : TrainingPrecision::kFloat32;
  }
  throw OptionError(field, "'" + name + "' is not fp32, bf16 or auto");
}

std::string ToString(BatchNormMode mode) {
  switch (mode) {
    case BatchNormMode::kAuto:
      return "auto";
    case BatchNormMode::kTrain:
      return "train";
    case BatchNormMode::kFrozen:
      return "frozen";
  }
  return "?";
}

BatchNormMode ParseBatchNormMode(const std::string& name) {
  for (BatchNormMode m : {BatchNormMode::kAuto, BatchNormMode::kTrain, BatchNormMode::kFrozen}) {
    if (name == ToString(m)) return m;
  }
  throw OptionError("DepthTrainingOptions.batch_norm",
                    "unknown mode '" + name + "' (auto, train or frozen)");
}

BestBy ParseBestBy(const std::string& name) {
  for (BestBy b : {BestBy::kAbsRel, BestBy::kAbsRelPlusShaftBias, BestBy::kPipelineMetric}) {
    if (name == ToString(b)) return b;
  }
  throw OptionError("DepthTrainingOptions.best_by",
                    "unknown criterion '" + name + "' (abs_rel, abs_rel+shaft or metric)");
}

void DepthTrainingOptions::Check() const {
  CheckTrainingBasics("DepthTrainingOptions", {data_dir, out_dir, epochs, batch, size, 32,
                                               learning_rate, lr_step_epochs, threads,
                                               /*min_epochs=*/0});
  if (epochs == 0 && (init_dir.empty() || resume)) {
    throw OptionError("DepthTrainingOptions.epochs",
                      "0 validates the starting weights only: it needs init_dir and no resume");
  }
  if (size.width < 64 || size.height < 64) {
    // At 1/32 the decoder's reflection padding needs 2 pixels a side.
    throw OptionError("DepthTrainingOptions.size", "must be at least 64x64, got " +
                                                       std::to_string(size.width) + "x" +
                                                       std::to_string(size.height));
  }
  CheckDevice("DepthTrainingOptions.device", device);
  if (precision == TrainingPrecision::kBFloat16)
    CheckBfloat16Runs(device, "DepthTrainingOptions.precision");
  if (warmup_steps < 0) throw OptionError("DepthTrainingOptions.warmup_steps", "must be >= 0");
  if (!(pose_learning_rate >= 0))
    throw OptionError("DepthTrainingOptions.pose_learning_rate", "must be >= 0 (0: learning_rate)");
  if (!(smoothness_weight >= 0))
    throw OptionError("DepthTrainingOptions.smoothness_weight", "must be >= 0");
  if (!(supervised_weight >= 0))
    throw OptionError("DepthTrainingOptions.supervised_weight", "must be >= 0");
  if (!(photometric_weight >= 0))
    throw OptionError("DepthTrainingOptions.photometric_weight", "must be >= 0");
  if (photometric_weight == 0 && supervised_weight == 0 && shaft_weight == 0 &&
      pose_supervised_weight == 0) {
    throw OptionError("DepthTrainingOptions.photometric_weight",
                      "is 0 and no supervised term is on: nothing would be learnt beyond "
                      "smoothness");
  }
  if (!(min_depth > 0 && max_depth > min_depth))
    throw OptionError("DepthTrainingOptions.min_depth",
                      "and max_depth: need 0 < min_depth < max_depth");
  if (!(max_gt_mm > 0)) throw OptionError("DepthTrainingOptions.max_gt_mm", "must be positive");
  if (max_samples < 0 || max_val_frames < 0)
    throw OptionError("DepthTrainingOptions.max_samples", "and max_val_frames: must be >= 0");
  if (!(min_flow_percent >= 0 && min_flow_percent < 100))
    throw OptionError("DepthTrainingOptions.min_flow_percent", "must be in [0, 100)");
  if (!(pose_supervised_weight >= 0))
    throw OptionError("DepthTrainingOptions.pose_supervised_weight", "must be >= 0");
  if (!(shaft_weight >= 0)) throw OptionError("DepthTrainingOptions.shaft_weight", "must be >= 0");
  // The terms that need what only rendered frames carry.
  auto synth_only = [&](const char* field, double weight, const char* why) {
    if (weight > 0 && layout != TrainingLayout::kSynth) {
      throw OptionError(std::string("DepthTrainingOptions.") + field,
                        "must be 0 for the " + ToString(layout) + " layout: " + why);
    }
  };
  synth_only("pose_supervised_weight", pose_supervised_weight,
             "only synth's frames carry true camera poses");
  synth_only("supervised_weight", supervised_weight,
             "its ground truth is for validation only (self-supervised training, as the paper's)");
  synth_only("shaft_weight", shaft_weight, "only synth's frames carry part labels and true depth");
  if (mask_instruments && layout != TrainingLayout::kSynth) {
    throw OptionError("DepthTrainingOptions.mask_instruments",
                      "needs the synth layout: only its frames carry part labels");
  }
  if (!(anchor_weight >= 0))
    throw OptionError("DepthTrainingOptions.anchor_weight", "must be >= 0");
  if (anchor_weight > 0 && init_dir.empty()) {
    throw OptionError("DepthTrainingOptions.anchor_weight",
                      "anchors to the starting weights: it needs init_dir (--init), on resume "
                      "too (the weights the run started from)");
  }
  if (best_by == BestBy::kPipelineMetric && !pipeline_score) {
    throw OptionError("DepthTrainingOptions.best_by",
                      "metric needs pipeline_score, the pipeline's scoring of the validation "
                      "frames (the CLI sets it for the synth layout)");
  }
  if (best_by == BestBy::kPipelineMetric && freeze_depth) {
    throw OptionError("DepthTrainingOptions.best_by",
                      "metric scores the depth, which freeze_depth holds still; with "
                      "freeze_depth best/ goes by the pose's flow error (leave best_by at "
                      "abs_rel)");
  }
  if (anchor_weight > 0 && freeze_depth) {
    throw OptionError("DepthTrainingOptions.anchor_weight",
                      "must be 0 with freeze_depth: a frozen depth stays at its start anyway");
  }
  if (freeze_depth && init_dir.empty() && !resume) {
    throw OptionError("DepthTrainingOptions.freeze_depth",
                      "needs weights to start from: a depth network from random weights would "
                      "stay random");
  }
  if (layout == TrainingLayout::kVideo && calibration.empty()) {
    throw OptionError("DepthTrainingOptions.calibration",
                      "the video layout needs the camera's calibration file");
  }
  split.Check();
}

namespace {

// The anchor term's networks (DepthTrainingOptions.anchor_weight): init_dir's depth networks on
// `device`, in eval mode (batch norm at its running statistics) and without gradients; null
// when the term is off.
std::unique_ptr<Monodepth2DepthNetworks> AnchorModel(const DepthTrainingOptions& o,
                                                     const at::Device& device, std::ostream& log) {
  if (!(o.anchor_weight > 0)) return nullptr;
  auto anchor = std::make_unique<Monodepth2DepthNetworks>();
  LoadMonodepth2Depth(*anchor, o.init_dir);
  log << "train depth: anchored to " << o.init_dir << "'s depth (weight " << o.anchor_weight
      << ")\n";
  return FrozenDepthNetworks(std::move(anchor), device);
}

// DepthEpochLog.val_pipeline_abs_rel of the model's depth networks now: 0 unless best_by is
// BestBy::kPipelineMetric; then they are written (float32) to out_dir/pipeline_validation_weights
// for pipeline_score to read, and removed after. For the starting weights a failure is the run's
// (before any training); after an epoch it is logged and scored NaN (not best), so that the
// epoch's checkpoint is still written.
double PipelineScore(const Monodepth2Model& model, const DepthTrainingOptions& o, int epoch,
                     std::ostream& log) {
  if (o.best_by != BestBy::kPipelineMetric) return 0;
  const fs::path dir = fs::path(o.out_dir) / "pipeline_validation_weights";
  SaveMonodepth2(model, dir.string(), o.size.width, o.size.height, /*half=*/false,
                 /*with_pose=*/false);
  double score = std::nan("");
  try {
    score = o.pipeline_score(dir.string());
  } catch (const InputError& e) {
    if (epoch == 0) throw;
    log << "train depth: warning: the pipeline's validation of epoch " << epoch
        << " failed, so it is not kept as best: " << e.what() << "\n";
  }
  fs::remove_all(dir);
  return score;
}

}  // namespace

DepthTrainingResult TrainDepth(const DepthTrainingOptions& o, std::ostream& log,
                               bool progress_bar) {
  o.Check();
  at::set_num_threads(ResolveThreadCount(o.threads));
  // A step frees and allocates hundreds of MB of tensors; returned to the kernel, each would
  // page-fault in again on the next step (core/threads.h; measured in docs/results.md, "Training
  // on a device, in bf16, with freed memory kept").
  KeepFreedMemoryForReuse();
  // Every supervised term needs the targets' depth; the true-pose term their poses; the shaft
  // term and the photometric mask their labels.
  const BatchContents contents{
      o.supervised_weight > 0 || o.pose_supervised_weight > 0 || o.shaft_weight > 0,
      o.pose_supervised_weight > 0, o.shaft_weight > 0 || o.mask_instruments};
  const std::vector<TrainingSequence> listed =
      ListTrainingSequences(o.data_dir, o.layout, o.calibration);
  TrainingSplit split = SplitTrainingFrames(o.data_dir, o.layout, listed, o.split);
  if (o.epochs == 0) split.train.clear();  // validation only: no training frame is read
  const std::vector<FramesNeeded> needed =
      FramesOf(split, listed.size(), contents.depth, contents.pose, contents.labels);
  std::vector<SequenceData> sequences;
  for (size_t i = 0; i < listed.size(); ++i) {
    sequences.push_back(SequenceLoader(listed[i], o.size).Load(needed[i]));
    if (sequences.back().video_ended_at >= 0) {
      log << "train depth: warning: " << listed[i].video << " ends at frame "
          << sequences.back().video_ended_at << ", its container declares " << listed[i].frames
          << "; what needs the missing frames is left out\n";
    }
  }
  split.train = Present(split.train, sequences, true);
  split.val = Present(split.val, sequences, false);
  split.val_targets = Present(split.val_targets, sequences, true);
  fs::create_directories(o.out_dir);
  DepthTrainingResult result;
  const double min_flow_px = o.min_flow_percent / 100 * o.size.width;
  std::vector<Sample> samples, val_targets;
  {
    std::ofstream motion(fs::path(o.out_dir) / "motion.csv");
    motion << "split,sequence,frame,median_flow_before_px,median_flow_after_px,kept\n";
    samples = MovingTargets(split.train, sequences, listed, min_flow_px, "train", motion,
                            result.static_train_samples);
    val_targets = MovingTargets(split.val_targets, sequences, listed, min_flow_px, "val", motion,
                                result.static_val_targets);
  }
  if (o.max_samples > 0 && static_cast<int>(samples.size()) > o.max_samples)
    samples.resize(o.max_samples);
  log << "train depth: " << listed.size() << " sequences (" << ToString(o.layout) << " layout), "
      << samples.size() << " training samples (" << result.static_train_samples
      << " static skipped: median flow below " << min_flow_px << " px), " << split.val.size()
      << " validation frames, " << val_targets.size() << " validation targets ("
      << result.static_val_targets << " static skipped)\n";
  if (samples.empty() && o.epochs > 0) {
    throw InputError(o.data_dir, "no training samples: " + std::to_string(split.train.size()) +
                                     " targets with both neighbours, " +
                                     std::to_string(result.static_train_samples) +
                                     " of them static (median flow to both neighbours below " +
                                     std::to_string(min_flow_px) + " px; see motion.csv)");
  }
  result.train_samples = static_cast<int>(samples.size());
  result.val_photometric_unwarped = UnwarpedError(sequences, val_targets);
  const fs::path checkpoint = fs::path(o.out_dir) / "checkpoint.pt";
  const fs::path csv = fs::path(o.out_dir) / "log.csv";
  result.best_weights = (fs::path(o.out_dir) / "best").string();

  torch::manual_seed(o.seed);
  Monodepth2Model model;  // drawn on the CPU: the same starting weights on every device
  const at::Device device(o.device);
  model.To(device);
  if (!o.init_dir.empty() && !o.resume) {
    result.pose_initialised = LoadMonodepth2(model, o.init_dir, PoseFiles::kIfPresent);
    if (!result.pose_initialised) InitialisePoseEncoderFromDepthEncoder(model);
    log << "train depth: starting from " << o.init_dir
        << (result.pose_initialised ? " (depth and pose networks)"
                                    : " (depth networks; the pose encoder from the depth encoder, "
                                      "as Monodepth2 does from a pretrained ResNet; the pose "
                                      "decoder from random weights)")
        << "\n";
    if (!result.pose_initialised && !o.freeze_depth && o.photometric_weight > 0 && o.epochs > 0) {
      // While the pose decoder predicts no motion, the warps do not depend on the depth and
      // only the smoothness term shapes it (docs/results.md: a rendered validation's Abs Rel
      // went from 0.047 to 0.145 in one epoch at lr 1e-4). Nor does a few hundred samples'
      // photometric loss teach it the motion, with the depth frozen or not ("Adapting to a new
      // look": 3 epochs of --freeze-depth left its flow error where it was); at the low rates
      // the depth held or improved.
      // With the anchor the depth held on rendered frames while the pose learnt ("Anchoring a
      // fine-tuning to its start": 0.061 -> 0.064 against 0.118 without).
      if (o.anchor_weight > 0) {
        log << "train depth: note: the pose network starts untrained; the depth is anchored to "
               "its start's shape while the pose learns\n";
      } else {
        log << "train depth: warning: the pose network is untrained and will not learn the "
               "motion from a few hundred samples, so the depth network adapts to wrong motion; "
               "anchor it (--anchor-weight 0.1), keep the rates low (--lr 1e-5 --pose-lr 1e-4) "
               "and the epochs few, or start from weights with a trained pose network "
               "(pose_encoder.pth, pose.pth)\n";
      }
    }
  }
  // Not read for a validation alone (epochs 0), which trains nothing.
  const std::unique_ptr<Monodepth2DepthNetworks> anchor =
      o.epochs > 0 ? AnchorModel(o, device, log) : nullptr;
  const at::Tensor anchor_fingerprint = AnchorFingerprint(anchor.get());
  // SetScheduledRates checks the groups against GroupLayout at every step.
  torch::optim::Adam optimizer(TrainedParameters(model, o),
                               torch::optim::AdamOptions(o.learning_rate));
  int first_epoch = 1;
  double best_score = std::numeric_limits<double>::infinity();
  bool frozen_batch_norm = FrozenBatchNorm(o);  // on resume with auto: the checkpoint's
  auto keep_if_best = [&](const DepthEpochLog& e) {
    const double score = ValidationScore(e, o);
    if (score >= best_score) return;
    best_score = score;
    SaveMonodepth2(model, result.best_weights, o.size.width, o.size.height, /*half=*/true);
  };
  if (o.resume) {
    const auto [epoch, best] =
        LoadTrainingCheckpoint(model, optimizer, o.freeze_depth, o.batch_norm, frozen_batch_norm,
                               anchor_fingerprint, checkpoint, device);
    first_epoch = epoch + 1;
    best_score = best;
    log << "train depth: resuming after epoch " << epoch << "\n";
  } else {
    if (fs::exists(csv)) fs::remove(csv);
    DepthEpochLog start;  // epoch 0: the starting weights, the "before" of a fine-tuning
    Validate(model, sequences, split.val, val_targets, o, start);
    start.val_pipeline_abs_rel = PipelineScore(model, o, 0, log);
    result.val_frames = start.val_frames;
    result.val_targets = start.val_targets;
    if (o.epochs > 0) keep_if_best(start);
    AppendCsv(csv, start);
    LogEpoch(log, start, o.epochs);
    if (val_targets.size() > 0) {
      log << "train depth: held-out photometric error with the neighbours not warped: "
          << result.val_photometric_unwarped << "\n";
    }
    if (!o.init_dir.empty() && !o.freeze_depth && result.val_frames == 0 &&
        result.val_targets > 0) {
      // docs/results.md, "Adapting to a new look without ground truth": the held-out
      // photometric error kept falling after the depth had begun to drift, so the epoch it
      // keeps was worse on held-out depth than a short run's last.
      log << "train depth: note: without ground truth, best/ keeps the epoch of the lowest "
             "held-out photometric error, which kept falling in rendered fine-tunings after "
             "the depth had begun to drift; for a fine-tuning prefer a short run (--epochs 3) "
             "and its last/\n";
    }
    result.epochs.push_back(start);
  }
  if (o.epochs == 0) {
    if (result.val_frames == 0 && result.val_targets == 0) {
      throw InputError(o.data_dir,
                       "has no validation frames with depth and no validation targets with both "
                       "neighbours: with epochs 0 there is nothing to score");
    }
    result.best_weights.clear();
    return result;
  }
  log << "train depth: training on " << o.device << " in " << ToString(o.precision)
      << (o.precision == TrainingPrecision::kBFloat16
              ? " (the networks' forward passes; weights, losses and validation in fp32)"
              : "")
      << "\n";
  if (o.precision == TrainingPrecision::kBFloat16 && device.is_cpu() && !CpuHasFastBfloat16()) {
    log << "train depth: warning: this CPU has no bf16 instructions (AVX512-BF16, AMX): bf16 "
           "runs emulated, slower than fp32\n";
  }
  log << "train depth: the depth encoder's batch norm statistics "
      << (frozen_batch_norm ? "frozen at the starting weights' (--batch-norm train to update them)"
                            : "updated from the training batches")
      << "\n";
  SetTraining(model, o, frozen_batch_norm);
  const int steps_per_epoch = static_cast<int>((samples.size() + o.batch - 1) / o.batch);
  if (!o.init_dir.empty() && !o.resume && !o.freeze_depth && o.learning_rate > 1e-5 &&
      o.warmup_steps == 0) {
    // Measured on the shipped model (docs/results.md, "Fine-tuning rates and the pose network").
    log << "train depth: warning: fine-tuning the depth at --lr " << o.learning_rate
        << " with no warm-up: a trained depth network loses accuracy in the first steps at "
           "rates above 1e-5; use --lr 1e-5 (with --pose-lr 1e-4 for a new pose network) or "
           "--warmup-steps "
        << steps_per_epoch << " (one epoch)\n";
  }
  for (int epoch = first_epoch; epoch <= o.epochs; ++epoch) {
    DepthEpochLog e;
    e.epoch = epoch;
    std::mt19937_64 rng = EpochGenerator(o.seed, epoch);
    const std::vector<int> order = ShuffledOrder(samples.size(), rng);
    const auto start = std::chrono::steady_clock::now();
    ProgressBar bar(log, progress_bar, steps_per_epoch);
    double loss_sum = 0, photometric_sum = 0, pose_sum = 0, shaft_sum = 0, anchor_sum = 0;
    for (int step = 0; step < steps_per_epoch; ++step) {
      const size_t begin = static_cast<size_t>(step) * o.batch;
      const std::vector<int> idx(order.begin() + begin,
                                 order.begin() + std::min(order.size(), begin + o.batch));
      const Batch batch = OnDevice(
          MakeBatch(sequences, samples, idx, contents, o.augment ? &rng : nullptr), device);
      std::tie(e.learning_rate, e.pose_learning_rate) = SetScheduledRates(
          optimizer, o, epoch, static_cast<int64_t>(epoch - 1) * steps_per_epoch + step);
      // The auto-masking noise is drawn from the global generator: seeded per step.
      torch::manual_seed(o.seed * 7919 + static_cast<uint64_t>(epoch) * 100003 + step);
      const StepLoss loss = ComputeLoss(model, anchor.get(), batch, o);
      optimizer.zero_grad();
      loss.total.backward();
      optimizer.step();
      const double value = loss.total.item<double>();
      ENDOSCALE_CHECK(std::isfinite(value), "train depth: the loss is " << value << " at epoch "
                                                                        << epoch << " step "
                                                                        << step);
      result.step_losses.push_back(value);
      loss_sum += value;
      photometric_sum += Value(loss.photometric);
      pose_sum += Value(loss.pose);
      shaft_sum += Value(loss.shaft);
      anchor_sum += Value(loss.anchor);
      bar.Tick(step + 1);
    }
    bar.Done();
    e.train_loss = loss_sum / steps_per_epoch;
    e.train_photometric = photometric_sum / steps_per_epoch;
    e.train_pose = pose_sum / steps_per_epoch;
    e.train_shaft = shaft_sum / steps_per_epoch;
    e.train_anchor = anchor_sum / steps_per_epoch;
    e.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    e.samples_per_second = samples.size() / e.seconds;
    Validate(model, sequences, split.val, val_targets, o, e);
    e.val_pipeline_abs_rel = PipelineScore(model, o, epoch, log);
    SetTraining(model, o, frozen_batch_norm);
    result.val_frames = e.val_frames;
    result.val_targets = e.val_targets;
    keep_if_best(e);
    SaveMonodepth2(model, (fs::path(o.out_dir) / "last").string(), o.size.width, o.size.height,
                   /*half=*/false);
    SaveCheckpoint(model, optimizer, epoch, best_score, o.freeze_depth, frozen_batch_norm,
                   anchor_fingerprint, checkpoint);
    AppendCsv(csv, e);
    LogEpoch(log, e, o.epochs);
    result.epochs.push_back(e);
  }
  return result;
}

double ScheduledLearningRate(const DepthTrainingOptions& options, int epoch, int64_t step) {
  ENDOSCALE_CHECK(epoch >= 1 && step >= 0,
                  "ScheduledLearningRate: epoch " << epoch << " step " << step);
  const double stepped =
      options.lr_step_epochs > 0 ? std::pow(0.1, (epoch - 1) / options.lr_step_epochs) : 1.0;
  const double warm = options.warmup_steps > 0
                          ? std::min(1.0, static_cast<double>(step + 1) / options.warmup_steps)
                          : 1.0;
  return options.learning_rate * stepped * warm;
}

double ScheduledPoseLearningRate(const DepthTrainingOptions& options, int epoch, int64_t step) {
  const double pose_rate =
      options.pose_learning_rate > 0 ? options.pose_learning_rate : options.learning_rate;
  return ScheduledLearningRate(options, epoch, step) * pose_rate / options.learning_rate;
}

namespace {

// Random frames of `size` with a pinhole K of focal 0.8 width, centred, on the CPU.
Batch RandomBatch(cv::Size size, int batch) {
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
  return b;
}

}  // namespace

double MeasureDepthTrainingThroughput(cv::Size size, int batch, int steps, int threads,
                                      const std::string& device_name, TrainingPrecision precision,
                                      bool anchored) {
  CheckDevice("device", device_name);
  const at::Device device(device_name);
  at::set_num_threads(ResolveThreadCount(threads));
  KeepFreedMemoryForReuse();  // as TrainDepth does
  torch::manual_seed(1);
  DepthTrainingOptions o;
  o.size = size;
  o.precision = precision;
  o.anchor_weight = anchored ? 1 : 0;
  Monodepth2Model model;
  model.To(device);
  model.Train(true);
  std::unique_ptr<Monodepth2DepthNetworks> anchor;
  if (anchored) anchor = FrozenDepthNetworks(std::make_unique<Monodepth2DepthNetworks>(), device);
  torch::optim::Adam optimizer(model.Parameters(), torch::optim::AdamOptions(o.learning_rate));
  const Batch b = OnDevice(RandomBatch(size, batch), device);
  const auto finish = [&] {  // CUDA kernels run asynchronously: time them to their end
    if (device.is_cuda()) torch::cuda::synchronize(device.has_index() ? device.index() : -1);
  };
  auto step = [&] {
    const StepLoss loss = ComputeLoss(model, anchor.get(), b, o);
    optimizer.zero_grad();
    loss.total.backward();
    optimizer.step();
  };
  step();  // warm-up
  finish();
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < steps; ++i) step();
  finish();
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return steps * batch / seconds;
}

std::string ToString(BlendedPose pose) {
  switch (pose) {
    case BlendedPose::kInterpolated:
      return "interpolated";
    case BlendedPose::kToOnly:
      return "to's";
    case BlendedPose::kFromOnly:
      return "from's";
    case BlendedPose::kNone:
      return "none";
  }
  ENDOSCALE_CHECK(false, "BlendedPose " << static_cast<int>(pose));
  return "";
}

Monodepth2Blend BlendMonodepth2(const std::string& from_dir, const std::string& to_dir,
                                double weight, const std::string& out_dir, bool half) {
  if (!(weight >= 0 && weight <= 1)) {
    std::ostringstream got;
    got << weight;
    throw InputError(
        "weight", "must be in [0, 1] (0: " + from_dir + ", 1: " + to_dir + "), got " + got.str());
  }
  Monodepth2Model from, to;
  const bool from_pose = LoadMonodepth2(from, from_dir, PoseFiles::kIfPresent);
  const bool to_pose = LoadMonodepth2(to, to_dir, PoseFiles::kIfPresent);
  const auto size = RecordedTrainingSize(fs::path(to_dir) / "encoder.pth");
  const auto from_size = RecordedTrainingSize(fs::path(from_dir) / "encoder.pth");
  if (size != from_size) {
    const auto text = [](std::pair<int, int> s) {
      return std::to_string(s.first) + "x" + std::to_string(s.second);
    };
    throw InputError(to_dir, "records the training size " + text(size) + ", " + from_dir +
                                 " records " + text(from_size) +
                                 ": blend models trained at one size");
  }
  Monodepth2Blend result;
  result.pose = from_pose && to_pose ? BlendedPose::kInterpolated
                : to_pose            ? BlendedPose::kToOnly
                : from_pose          ? BlendedPose::kFromOnly
                                     : BlendedPose::kNone;
  result.width = size.first;
  result.height = size.second;
  BlendInto(*to.encoder, *from.encoder, weight);
  BlendInto(*to.depth, *from.depth, weight);
  if (result.pose == BlendedPose::kInterpolated) {
    BlendInto(*to.pose_encoder, *from.pose_encoder, weight);
    BlendInto(*to.pose, *from.pose, weight);
  } else if (result.pose == BlendedPose::kFromOnly) {  // weight 0: from's values, copied
    BlendInto(*to.pose_encoder, *from.pose_encoder, 0);
    BlendInto(*to.pose, *from.pose, 0);
  }
  SaveMonodepth2(to, out_dir, result.width, result.height, half,
                 /*with_pose=*/result.pose != BlendedPose::kNone);
  return result;
}

}  // namespace endoscale::train
