#include "endoscale/train/seg_training.h"

#include <torch/nn/functional/loss.h>
#include <torch/optim/adam.h>
#include <torch/serialize.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <random>

#include "endoscale/checkpoint/device.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/progress.h"
#include "endoscale/core/threads.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/io/video_codec.h"
#include "endoscale/segmentation/lite_unet.h"
#include "endoscale/train/epoch_data.h"

namespace endoscale::train {
namespace {

namespace fs = std::filesystem;
constexpr int kClasses = 4;

struct Frames {
  std::vector<cv::Mat> images;  // CV_8UC3 BGR at the training size
  std::vector<cv::Mat> labels;  // CV_8U 0..3 at the training size
};

Frames LoadFrames(const std::string& data_dir, const std::vector<std::string>& sequences,
                  cv::Size size, int max_frames) {
  Frames frames;
  for (const std::string& sequence : sequences) {
    const fs::path dir = fs::path(data_dir) / sequence;
    for (const std::string& stem : SequenceFrameStems(dir.string())) {
      if (max_frames > 0 && static_cast<int>(frames.images.size()) >= max_frames) return frames;
      const std::string image_path = (dir / (stem + ".png")).string();
      const std::string mask_path = (dir / (stem + ".mask.png")).string();
      cv::Mat image = cv::imread(image_path, cv::IMREAD_COLOR);
      cv::Mat labels = cv::imread(mask_path, cv::IMREAD_UNCHANGED);
      if (image.empty()) throw InputError(image_path, "cannot read the image");
      if (labels.empty() || labels.type() != CV_8U)
        throw InputError(mask_path, "cannot read the label mask");
      cv::resize(image, image, size, 0, 0, cv::INTER_AREA);
      cv::resize(labels, labels, size, 0, 0, cv::INTER_NEAREST);
      frames.images.push_back(image);
      frames.labels.push_back(cv::min(labels, 3));
    }
  }
  return frames;
}

// SegAugmentation::kHeavy's image-space part, into new images (never the stored frame's
// pixels, which `image` and `labels` share on entry): a zoomed crop (image and labels), blur
// and JPEG compression. Every draw is made whether or not its operation is applied, so that
// the stream stays aligned.
void HeavyImageAugmentation(cv::Mat& image, cv::Mat& labels, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> unit(0, 1);
  const double crop_draw = unit(rng), scale = 0.6 + 0.4 * unit(rng);
  const double cx = unit(rng), cy = unit(rng);
  const double blur_draw = unit(rng), sigma = 0.3 + 1.2 * unit(rng);
  const double noise_draw = unit(rng), noise_sigma = 8 * unit(rng);  // grey levels
  const uint64_t noise_seed = rng();
  const double jpeg_draw = unit(rng), quality = 15 + 70 * unit(rng);
  const cv::Size size = image.size();
  if (crop_draw < 0.5) {
    const int w = std::max(16, static_cast<int>(size.width * scale));
    const int h = std::max(16, static_cast<int>(size.height * scale));
    const cv::Rect roi(static_cast<int>(cx * (size.width - w)),
                       static_cast<int>(cy * (size.height - h)), w, h);
    // Into new images: `image` and `labels` share the stored frame's pixels.
    cv::Mat zoomed_image, zoomed_labels;
    cv::resize(image(roi), zoomed_image, size, 0, 0, cv::INTER_LINEAR);
    cv::resize(labels(roi), zoomed_labels, size, 0, 0, cv::INTER_NEAREST);
    image = zoomed_image;
    labels = zoomed_labels;
  } else {
    image = image.clone();
  }
  if (blur_draw < 0.3) cv::GaussianBlur(image, image, cv::Size(0, 0), sigma);
  if (noise_draw < 0.5) {  // sensor noise before the codec, as in a camera
    cv::Mat noise(image.size(), CV_32FC3);
    cv::RNG(noise_seed).fill(noise, cv::RNG::NORMAL, 0.0, noise_sigma);
    cv::Mat level;
    image.convertTo(level, CV_32FC3);
    level += noise;
    level.convertTo(image, CV_8UC3);
  }
  if (jpeg_draw < 0.5) image = ThroughJpeg(image, static_cast<int>(quality));
}

// Batch tensors: normalised RGB (B, 3, H, W) and labels (B, H, W) int64, augmented with `rng`
// (none without it).
std::pair<at::Tensor, at::Tensor> MakeBatch(
    const Frames& frames, const std::vector<int>& indices, std::mt19937_64* rng,
    SegAugmentation augmentation = SegAugmentation::kBasic) {
  std::vector<at::Tensor> xs, ys;
  std::uniform_real_distribution<double> unit(0, 1);
  const bool heavy = rng && augmentation == SegAugmentation::kHeavy;
  for (int i : indices) {
    cv::Mat image = frames.images[i], labels = frames.labels[i];
    if (heavy) HeavyImageAugmentation(image, labels, *rng);
    at::Tensor x = RgbTensorFromBgr(image);
    // to(kLong) copies: the tensor outlives `labels`, which may be the augmentation's.
    at::Tensor y = at::from_blob(labels.data, {labels.rows, labels.cols}, at::kByte).to(at::kLong);
    if (rng) {
      if (unit(*rng) < 0.5) {
        x = x.flip({2});
        y = y.flip({1});
      }
      if (unit(*rng) < 0.5) {
        x = x.flip({1});
        y = y.flip({0});
      }
      const double brightness = 0.8 + 0.4 * unit(*rng), contrast = 0.8 + 0.4 * unit(*rng);
      const double gamma = std::exp((unit(*rng) - 0.5) * 0.45);
      const at::Tensor gain = at::tensor({static_cast<float>(0.9 + 0.2 * unit(*rng)),
                                          static_cast<float>(0.9 + 0.2 * unit(*rng)),
                                          static_cast<float>(0.9 + 0.2 * unit(*rng))})
                                  .view({3, 1, 1});
      const at::Tensor mean = x.mean();
      x = ((x - mean) * contrast + mean) * brightness * gain;
      x = at::clamp(x, 0, 1).pow(gamma);
      if (heavy) {
        const double saturation = 0.5 + unit(*rng);
        const at::Tensor grey = x.mean(0, /*keepdim=*/true);
        x = at::clamp(grey + (x - grey) * saturation, 0, 1);
      }
    }
    xs.push_back(x.contiguous());
    ys.push_back(y.contiguous());
  }
  return {NormalizeImageNet(at::stack(xs)), at::stack(ys)};
}

at::Tensor ClassWeights(const Frames& frames) {
  std::array<double, kClasses> count{};
  for (const cv::Mat& l : frames.labels) {
    for (int c = 0; c < kClasses; ++c) count[c] += cv::countNonZero(l == c);
  }
  const double total = std::accumulate(count.begin(), count.end(), 0.0);
  std::vector<float> w(kClasses);
  for (int c = 0; c < kClasses; ++c)
    w[c] = static_cast<float>(1.0 / std::sqrt(std::max(count[c], 1.0) / total));
  const float mean = std::accumulate(w.begin(), w.end(), 0.f) / kClasses;
  for (float& v : w) v /= mean;
  return at::tensor(w);
}

void Validate(LiteUnet& net, const Frames& frames, const at::Tensor& weights, int batch,
              const at::Device& device, SegEpochLog& log) {
  net->eval();
  torch::NoGradGuard no_grad;
  std::array<double, kClasses> intersection{}, uni{};
  double loss = 0;
  for (size_t start = 0; start < frames.images.size(); start += batch) {
    std::vector<int> idx;
    for (size_t i = start; i < std::min(frames.images.size(), start + batch); ++i)
      idx.push_back(static_cast<int>(i));
    auto [x_cpu, y_cpu] = MakeBatch(frames, idx, nullptr);
    const at::Tensor x = x_cpu.to(device), y = y_cpu.to(device);
    const at::Tensor logits = net->forward(x);
    namespace F = torch::nn::functional;
    loss +=
        F::cross_entropy(logits, y, F::CrossEntropyFuncOptions().weight(weights)).item<double>() *
        idx.size();
    const at::Tensor pred = logits.argmax(1);
    for (int c = 0; c < kClasses; ++c) {
      const at::Tensor p = pred == c, t = y == c;
      intersection[c] += (p & t).sum().item<double>();
      uni[c] += (p | t).sum().item<double>();
    }
  }
  log.val_loss = loss / frames.images.size();
  log.val_miou = 0;
  for (int c = 0; c < kClasses; ++c) {
    log.val_iou[c] = uni[c] > 0 ? intersection[c] / uni[c] : 1.0;
    log.val_miou += log.val_iou[c] / kClasses;
  }
  net->train();
}

void AppendCsv(const fs::path& path, const SegEpochLog& e) {
  const bool fresh = !fs::exists(path);
  std::ofstream out(path, std::ios::app);
  if (!out) throw InputError(path.string(), "cannot write the training log");
  if (fresh)
    out << "epoch,train_loss,val_loss,val_miou,iou_background,iou_shaft,iou_wrist,iou_jaws,seconds,"
           "samples_per_second\n";
  out << e.epoch << "," << e.train_loss << "," << e.val_loss << "," << e.val_miou;
  for (double v : e.val_iou) out << "," << v;
  out << "," << e.seconds << "," << e.samples_per_second << "\n";
}

}  // namespace

SegAugmentation ParseSegAugmentation(const std::string& name, const std::string& what) {
  if (name == "basic") return SegAugmentation::kBasic;
  if (name == "heavy") return SegAugmentation::kHeavy;
  throw InputError(what, "'" + name + "': expected basic or heavy");
}

void SegTrainingOptions::Check() const {
  CheckTrainingBasics("SegTrainingOptions", {data_dir, out_dir, epochs, batch, size, 16,
                                             learning_rate, lr_step_epochs, threads});
  if (max_frames < 0) throw OptionError("SegTrainingOptions.max_frames", "must be >= 0");
  CheckDevice("SegTrainingOptions.device", device);
}

SegTrainingResult TrainSegmenter(const SegTrainingOptions& o, std::ostream& log,
                                 bool progress_bar) {
  o.Check();
  at::set_num_threads(ResolveThreadCount(o.threads));
  const Frames train = LoadFrames(o.data_dir, ReadSplit(o.data_dir, "train"), o.size, o.max_frames);
  if (train.images.empty())
    throw InputError(o.data_dir, "no training frames (splits.json 'train')");
  std::vector<std::string> val_sequences = ReadSplit(o.data_dir, "val");
  const Frames val =
      val_sequences.empty() ? train : LoadFrames(o.data_dir, val_sequences, o.size, 0);
  SegTrainingResult result;
  result.train_frames = static_cast<int>(train.images.size());
  result.val_frames = static_cast<int>(val.images.size());
  fs::create_directories(o.out_dir);
  const fs::path checkpoint = fs::path(o.out_dir) / "checkpoint.pt";
  const fs::path csv = fs::path(o.out_dir) / "log.csv";
  result.weights = (fs::path(o.out_dir) / "lite_unet_parts.pt").string();

  torch::manual_seed(o.seed);
  LiteUnet net(kClasses);
  if (!o.init_weights.empty() && !o.resume) {
    net = LoadLiteUnet(o.init_weights);
    if (net->classes() != kClasses)
      throw InputError(o.init_weights, "has " + std::to_string(net->classes()) +
                                           " classes; the parts labels need " +
                                           std::to_string(kClasses));
    log << "train seg: starting from " << o.init_weights << "\n";
  }
  net->set_input_size(o.size);
  const at::Device device(o.device);
  net->to(device);
  torch::optim::Adam optimizer(net->parameters(), torch::optim::AdamOptions(o.learning_rate));
  int first_epoch = 1;
  double best_miou = -1;
  if (o.resume) {
    if (!fs::exists(checkpoint)) throw InputError(checkpoint.string(), "nothing to resume from");
    torch::serialize::InputArchive archive;
    archive.load_from(checkpoint.string(), device);  // whichever device wrote it
    torch::serialize::InputArchive model_archive, optimizer_archive;
    archive.read("model", model_archive);
    archive.read("optimizer", optimizer_archive);
    net->load(model_archive);
    optimizer.load(optimizer_archive);
    at::Tensor epoch, best;
    archive.read("epoch", epoch);
    archive.read("best_miou", best);
    first_epoch = static_cast<int>(epoch.item<int64_t>()) + 1;
    best_miou = best.item<double>();
    log << "train seg: resuming after epoch " << first_epoch - 1 << "\n";
  } else if (fs::exists(csv)) {
    fs::remove(csv);
  }
  const at::Tensor weights = ClassWeights(train).to(device);
  net->train();
  for (int epoch = first_epoch; epoch <= o.epochs; ++epoch) {
    const double lr = o.learning_rate *
                      (o.lr_step_epochs > 0 ? std::pow(0.5, (epoch - 1) / o.lr_step_epochs) : 1.0);
    SetAdamLearningRate(optimizer, lr);
    std::mt19937_64 rng = EpochGenerator(o.seed, epoch);
    const std::vector<int> order = ShuffledOrder(train.images.size(), rng);
    const auto start = std::chrono::steady_clock::now();
    ProgressBar bar(log, progress_bar, static_cast<int>((order.size() + o.batch - 1) / o.batch));
    double loss_sum = 0;
    int steps = 0;
    for (size_t b = 0; b < order.size(); b += o.batch) {
      const std::vector<int> idx(order.begin() + b,
                                 order.begin() + std::min(order.size(), b + o.batch));
      auto [x_cpu, y_cpu] = MakeBatch(train, idx, &rng, o.augmentation);
      const at::Tensor x = x_cpu.to(device), y = y_cpu.to(device);
      namespace F = torch::nn::functional;
      const at::Tensor loss =
          F::cross_entropy(net->forward(x), y, F::CrossEntropyFuncOptions().weight(weights));
      optimizer.zero_grad();
      loss.backward();
      optimizer.step();
      loss_sum += loss.item<double>();
      bar.Tick(++steps);
    }
    bar.Done();
    SegEpochLog e;
    e.epoch = epoch;
    e.train_loss = loss_sum / steps;
    e.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    e.samples_per_second = order.size() / e.seconds;
    Validate(net, val, weights, o.batch, device, e);
    if (e.val_miou > best_miou) {
      best_miou = e.val_miou;
      SaveLiteUnet(net, result.weights, /*half=*/true);
    }
    torch::serialize::OutputArchive archive, model_archive, optimizer_archive;
    net->save(model_archive);
    optimizer.save(optimizer_archive);
    archive.write("model", model_archive);
    archive.write("optimizer", optimizer_archive);
    archive.write("epoch", torch::tensor({static_cast<int64_t>(epoch)}));
    archive.write("best_miou", torch::tensor({best_miou}, torch::kFloat64));
    archive.save_to(checkpoint.string() + ".tmp");
    fs::rename(checkpoint.string() + ".tmp", checkpoint);
    AppendCsv(csv, e);
    log << "train seg: epoch " << epoch << "/" << o.epochs << " loss " << e.train_loss
        << ", val loss " << e.val_loss << ", val mIoU " << e.val_miou << " (shaft " << e.val_iou[1]
        << ", wrist " << e.val_iou[2] << ", jaws " << e.val_iou[3] << "), " << e.samples_per_second
        << " samples/s\n";
    result.epochs.push_back(e);
  }
  return result;
}

int AdaptSegmenterStatistics(const std::string& init_weights,
                             const std::function<bool(cv::Mat&)>& next_frame,
                             const std::string& out_weights, int batch, int threads) {
  at::set_num_threads(ResolveThreadCount(threads));
  LiteUnet net = LoadLiteUnet(init_weights);
  const int frames = AdaptBatchNormStatistics(net, next_frame, batch);
  SaveLiteUnet(net, out_weights, /*half=*/true);
  return frames;
}

}  // namespace endoscale::train
