#include "endoscale/segmentation/segmenter.h"

#include <gtest/gtest.h>
#include <torch/utils.h>

#include <filesystem>
#include <functional>
#include <memory>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <tuple>

#include "endoscale/core/errors.h"
#include "endoscale/io/npy.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/segmentation/lite_unet.h"
#include "endoscale/synth/analytic_scene.h"
#include "endoscale/synth/synth_dataset.h"

namespace endoscale {
namespace {

// Written by the CTest fixture segmentation_make_ternaus_fixtures (python3-torch), run first.
std::string Fixture(const std::string& name) {
  return std::string(ENDOSCALE_TERNAUS_FIXTURES) + "/" + name;
}

// A fixture file <file>.pt of the network `segmenter` and its PyTorch scores scores_<scores>.npy.
struct Case {
  std::string segmenter, file, scores, head;
  int classes;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.file; }

class TernausParity : public ::testing::TestWithParam<Case> {};

TEST_P(TernausParity, ScoresMatchPyTorch) {
  SegmenterOptions options;
  options.name = GetParam().segmenter;
  options.head = ParseSegmentationHead(GetParam().head);
  options.weights = Fixture(GetParam().file + ".pt");
  const auto segmenter = MakeSegmenter(options);
  const cv::Mat image = cv::imread(Fixture("image.png"), cv::IMREAD_COLOR);
  const Segmentation seg = segmenter->Segment(image);
  const NpyArray expected = ReadNpy(Fixture("scores_" + GetParam().scores + ".npy"));
  ASSERT_EQ(expected.shape, (std::vector<int64_t>{GetParam().classes, 256, 320}));
  ASSERT_EQ(seg.scores.channels(), GetParam().classes);
  // Relative to the scores' spread, as the issue asks.
  double lo = 1e30, hi = -1e30, max_diff = 0;
  for (int c = 0; c < GetParam().classes; ++c) {
    for (int v = 0; v < 256; ++v) {
      for (int u = 0; u < 320; ++u) {
        const double e = expected.data[(static_cast<size_t>(c) * 256 + v) * 320 + u];
        const double got = seg.scores.ptr<float>(v)[u * GetParam().classes + c];
        lo = std::min(lo, e);
        hi = std::max(hi, e);
        max_diff = std::max(max_diff, std::abs(got - e));
      }
    }
  }
  EXPECT_LT(max_diff / (hi - lo), 1e-4) << max_diff << " over a spread of " << hi - lo;
  EXPECT_EQ(seg.labels.size(), image.size());
}

// robot-surgery-segmentation's checkpoints ({'model': DataParallel state dict}) of every network,
// in both file formats, the three heads and both decoder forms; and the TernausNet package's
// (plain state dicts: UNet11's kernel-3 decoder, UNet16's bilinear one).
INSTANTIATE_TEST_SUITE_P(
    NetworksHeadsAndFormats, TernausParity,
    ::testing::Values(Case{"unet11", "unet11_parts_zip", "parts", "parts", 4},
                      Case{"unet11", "unet11_parts_legacy", "parts", "parts", 4},
                      Case{"unet11", "unet11_binary_zip", "binary", "binary", 1},
                      Case{"unet11", "unet11_instruments_zip", "instruments", "instruments", 8},
                      Case{"unet11", "unet11_ternausnet_binary", "ternausnet_binary", "binary", 1},
                      Case{"unet16", "unet16_parts_zip", "unet16_parts", "parts", 4},
                      Case{"unet16", "unet16_parts_legacy", "unet16_parts", "parts", 4},
                      Case{"unet16", "unet16_binary_zip", "unet16_binary", "binary", 1},
                      Case{"unet16", "unet16_ternausnet_binary", "unet16_ternausnet_binary",
                           "binary", 1},
                      Case{"albunet", "albunet_parts_zip", "albunet_parts", "parts", 4},
                      Case{"albunet", "albunet_parts_legacy", "albunet_parts", "parts", 4},
                      Case{"albunet", "albunet_deconv_instruments_zip",
                           "albunet_deconv_instruments", "instruments", 8},
                      Case{"linknet34", "linknet34_parts_zip", "linknet34_parts", "parts", 4},
                      Case{"linknet34", "linknet34_parts_legacy", "linknet34_parts", "parts", 4},
                      Case{"linknet34", "linknet34_binary_zip", "linknet34_binary", "binary", 1}),
    [](const auto& info) { return info.param.file; });

// The fixture image between uniform dark side bars, as EndoVis 2017's 1920x1080 frames are.
cv::Mat Letterboxed(const cv::Mat& image, int bar) {
  cv::Mat padded;
  cv::copyMakeBorder(image, padded, 0, 0, bar, bar, cv::BORDER_CONSTANT, cv::Scalar::all(15));
  return padded;
}

// The EndoVis networks follow the field stop rule as the lite U-Net and the colour segmenter
// do: nothing in the bars is labelled; with the rule off (a full-frame view) the network's own
// labels stay, bars included. (The fixtures' random weights label the uniform bars as they
// label everything, so the bars hold labels without the rule.)
TEST(Segmenter, TheEndoVisNetworksLabelNothingOutsideTheFieldStop) {
  const cv::Mat image = Letterboxed(cv::imread(Fixture("image.png"), cv::IMREAD_COLOR), 96);
  ASSERT_EQ(image.size(), cv::Size(512, 256));
  const cv::Rect left(0, 0, 94, 256), right(418, 0, 94, 256);
  for (const auto& [name, file, head] :
       {std::tuple<const char*, const char*, const char*>{"unet16", "unet16_binary_zip", "binary"},
        {"albunet", "albunet_parts_zip", "parts"},
        {"linknet34", "linknet34_parts_zip", "parts"}}) {
    SCOPED_TRACE(name);
    SegmenterOptions options;
    options.name = name;
    options.head = ParseSegmentationHead(head);
    options.weights = Fixture(std::string(file) + ".pt");
    const Segmentation seg = MakeSegmenter(options)->Segment(image);
    const cv::Mat& labels = seg.labels;
    EXPECT_EQ(cv::countNonZero(labels(left)) + cv::countNonZero(labels(right)), 0);
    // The field stop it used comes with the labels, for the pose to take.
    ASSERT_EQ(seg.field_stop.size(), image.size());
    EXPECT_EQ(cv::countNonZero(seg.field_stop != DetectFieldStop(image).inside), 0);
    EXPECT_EQ(cv::countNonZero(seg.field_stop(left)) + cv::countNonZero(seg.field_stop(right)), 0);
    options.field_stop.enabled = false;
    const Segmentation full_frame_seg = MakeSegmenter(options)->Segment(image);
    const cv::Mat& full_frame = full_frame_seg.labels;
    EXPECT_EQ(cv::countNonZero(full_frame_seg.field_stop), static_cast<int>(image.total()));
    EXPECT_GT(cv::countNonZero(full_frame(left)) + cv::countNonZero(full_frame(right)), 100);
    // Inside the image circle the rule changes nothing.
    const cv::Rect inside(96, 0, 320, 256);
    EXPECT_EQ(cv::countNonZero(labels(inside) != full_frame(inside)), 0);
  }
}

// The colour segmenter has its own field-stop rule (color_segmenter.h), and gives the field
// stop it found with its labels too: the bars of a letterboxed frame are not seen.
TEST(Segmenter, TheColourSegmenterGivesTheFieldStopItFound) {
  const cv::Mat image = Letterboxed(cv::imread(Fixture("image.png"), cv::IMREAD_COLOR), 96);
  SegmenterOptions options;
  const Segmentation seg = MakeSegmenter(options)->Segment(image);
  ASSERT_EQ(seg.field_stop.size(), image.size());
  EXPECT_EQ(cv::countNonZero(seg.field_stop != DetectFieldStop(image).inside), 0);
  EXPECT_EQ(cv::countNonZero(seg.field_stop(cv::Rect(0, 0, 94, 256))), 0);
  EXPECT_GT(cv::countNonZero(seg.field_stop(cv::Rect(96, 0, 320, 256))), 0.95 * 320 * 256);
  options.field_stop.enabled = false;
  EXPECT_EQ(cv::countNonZero(MakeSegmenter(options)->Segment(image).field_stop),
            static_cast<int>(image.total()));
}

TEST(Segmenter, HeadMismatchAndBadOptionsAreInputErrors) {
  SegmenterOptions options;
  options.name = "unet11";
  options.head = SegmentationHead::kBinary;
  options.weights = Fixture("unet11_parts_zip.pt");
  try {
    MakeSegmenter(options);
    ADD_FAILURE() << "a parts checkpoint for the binary head";
  } catch (const InputError& e) {  // the message names both counts
    EXPECT_NE(std::string(e.what()).find("has 4 output classes; the binary head needs 1"),
              std::string::npos)
        << e.what();
  }
  // Another network's file: its missing parameter is named.
  options.name = "linknet34";
  options.head = SegmentationHead::kParts;
  try {
    MakeSegmenter(options);
    ADD_FAILURE() << "a UNet11 file read as LinkNet34";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("firstconv.weight"), std::string::npos) << e.what();
  }
  options.weights = "/nonexistent.pt";
  EXPECT_THROW(MakeSegmenter(options), InputError);
  options.name = "sam";
  EXPECT_THROW(MakeSegmenter(options), InputError);
  EXPECT_THROW(ParseSegmentationHead("tools"), InputError);
}

// The shipped lite U-Net in bf16 (run's default on CPUs with AVX512-BF16 or AMX) labels rendered
// frames as in fp32: on results/' 136 frames its instrument and part IoUs agree to the third
// decimal (docs/results.md); here, on four frames, nearly every pixel keeps its label.
TEST(LiteSegmenter, Bfloat16LabelsAsFloat32) {
  SegmenterOptions o;
  o.name = "lite";
  if (ShippedSegmenterWeights().empty()) GTEST_SKIP() << "no shipped lite U-Net";
  const std::string dir = ::testing::TempDir() + "/endoscale_lite_bf16";
  WriteSmallSynthDataset(dir, 2, 2, 320, 256, 2);
  const auto fp32 = MakeSegmenter(o);
  o.bfloat16 = true;
  const auto bf16 = MakeSegmenter(o);
  int frames = 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    if (name.size() != 10 || name.substr(6) != ".png") continue;  // 000000.png, not masks
    const cv::Mat image = cv::imread(e.path().string(), cv::IMREAD_COLOR);
    const cv::Mat a = fp32->Segment(image).labels, b = bf16->Segment(image).labels;
    ASSERT_EQ(a.size(), image.size());
    const double same = 1.0 - cv::countNonZero(a != b) / static_cast<double>(a.total());
    EXPECT_GT(same, 0.99) << e.path();
    ++frames;
  }
  EXPECT_EQ(frames, 4);
}

// A video padded with side bars (as EndoVis 2017's 1920x1080 frames are): nothing in the bars
// is an instrument. The shipped network alone takes large uniform dark areas for a black shaft.
TEST(LiteSegmenter, NothingOutsideTheFieldStopIsAnInstrument) {
  SegmenterOptions o;
  o.name = "lite";
  if (ShippedSegmenterWeights().empty()) GTEST_SKIP() << "no shipped lite U-Net";
  const std::string dir = ::testing::TempDir() + "/endoscale_lite_letterbox";
  WriteSmallSynthDataset(dir, 1, 2, 320, 256, 2);
  const auto lite = MakeSegmenter(o);
  o.field_stop.enabled = false;
  const auto full_frame_lite = MakeSegmenter(o);
  for (const char* frame : {"/seq_000/000000.png", "/seq_000/000001.png"}) {
    const cv::Mat image = cv::imread(dir + frame, cv::IMREAD_COLOR);
    ASSERT_FALSE(image.empty()) << frame;
    const cv::Mat padded = Letterboxed(image, 160);
    const Segmentation seg = lite->Segment(padded);
    const cv::Mat& labels = seg.labels;
    EXPECT_EQ(cv::countNonZero(seg.field_stop != DetectFieldStop(padded).inside), 0) << frame;
    EXPECT_EQ(cv::countNonZero(labels(cv::Rect(0, 0, 158, 256))), 0) << frame;
    EXPECT_EQ(cv::countNonZero(labels(cv::Rect(482, 0, 158, 256))), 0) << frame;
    EXPECT_GT(cv::countNonZero(labels(cv::Rect(160, 0, 320, 256))), 100) << frame;
    // Told the view is full-frame (run --no-field-stop), it keeps what the network labels.
    const cv::Mat full_frame = full_frame_lite->Segment(padded).labels;
    EXPECT_GT(cv::countNonZero(full_frame(cv::Rect(0, 0, 158, 256))) +
                  cv::countNonZero(full_frame(cv::Rect(482, 0, 158, 256))),
              100)
        << frame;
  }
}

std::vector<cv::Mat> RandomFrames(int count, int offset, uint64_t seed) {
  cv::RNG rng(seed);
  std::vector<cv::Mat> frames;
  for (int i = 0; i < count; ++i) {
    cv::Mat f(48, 64, CV_8UC3);
    rng.fill(f, cv::RNG::UNIFORM, offset, offset + 100);
    frames.push_back(f);
  }
  return frames;
}

// The frames of `frames`, one at a time, as AdaptBatchNormStatistics reads them.
std::function<bool(cv::Mat&)> FramesOf(const std::vector<cv::Mat>& frames) {
  auto next = std::make_shared<size_t>(0);
  return [&frames, next](cv::Mat& image) {
    if (*next == frames.size()) return false;
    image = frames[(*next)++];
    return true;
  };
}

// AdaBN: the statistics become the frames' own (for the first layer, computed here from its
// convolution: the average over the batches of each batch's channel mean and unbiased
// variance), whatever they were before; the learnt weights do not move.
TEST(LiteUnet, AdaptedBatchNormStatisticsAreTheFramesOwnAndTheWeightsStay) {
  torch::manual_seed(7);
  LiteUnet net(4);
  net->set_input_size(cv::Size(64, 48));
  net->eval();
  std::vector<at::Tensor> before;
  for (const at::Tensor& p : net->parameters()) before.push_back(p.detach().clone());
  const std::vector<cv::Mat> frames = RandomFrames(5, 120, 11);
  // Batches of 2, 2 and 1 frames.
  EXPECT_EQ(AdaptBatchNormStatistics(net, FramesOf(frames), /*batch=*/2), 5);
  EXPECT_FALSE(net->is_training());
  const std::vector<at::Tensor> after = net->parameters();
  ASSERT_EQ(after.size(), before.size());
  for (size_t i = 0; i < before.size(); ++i) EXPECT_TRUE(at::equal(before[i], after[i])) << i;

  at::Tensor first_conv;
  for (const auto& p : net->named_parameters()) {
    if (p.key() == "enc1.0.weight") first_conv = p.value().detach();
  }
  ASSERT_TRUE(first_conv.defined());
  at::Tensor mean = at::zeros({first_conv.size(0)}), var = at::zeros({first_conv.size(0)});
  const std::vector<std::vector<int>> batches = {{0, 1}, {2, 3}, {4}};
  for (const std::vector<int>& b : batches) {
    std::vector<at::Tensor> xs;
    for (int i : b) xs.push_back(RgbTensor(frames[i], cv::Size(64, 48)));
    const at::Tensor y = at::conv2d(NormalizeImageNet(at::cat(xs)), first_conv, {}, 1, 1);
    mean += y.mean({0, 2, 3}) / 3.0;
    var += y.var({0, 2, 3}, /*unbiased=*/true) / 3.0;
  }
  torch::nn::BatchNorm2dImpl* first = BatchNormLayers(*net).front();
  EXPECT_LT((first->running_mean - mean).abs().max().item<double>(), 1e-4);
  EXPECT_LT((first->running_var - var).abs().max().item<double>(), 1e-4 * var.max().item<double>());
  EXPECT_EQ(first->options.momentum(), c10::optional<double>(0.1));  // restored

  // Adapted to other frames first, then to these: the same statistics (they are reset, not
  // accumulated).
  torch::manual_seed(7);
  LiteUnet other(4);
  other->set_input_size(cv::Size(64, 48));
  const std::vector<cv::Mat> others = RandomFrames(3, 10, 12);
  AdaptBatchNormStatistics(other, FramesOf(others), 2);
  AdaptBatchNormStatistics(other, FramesOf(frames), 2);
  const std::vector<at::Tensor> a = net->buffers(), b = other->buffers();
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_LT((a[i].to(at::kDouble) - b[i].to(at::kDouble)).abs().max().item<double>(), 1e-5) << i;
  }
}

TEST(LiteUnet, AdaptingBatchNormStatisticsNamesBadFrames) {
  LiteUnet net(4);
  net->set_input_size(cv::Size(64, 48));
  const at::Tensor mean_before = BatchNormLayers(*net).front()->running_mean.clone();
  const std::vector<cv::Mat> none;
  try {
    AdaptBatchNormStatistics(net, FramesOf(none));
    FAIL() << "no frames accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no frame"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(at::equal(BatchNormLayers(*net).front()->running_mean, mean_before));
  std::vector<cv::Mat> frames = RandomFrames(2, 0, 3);
  cv::cvtColor(frames[1], frames[1], cv::COLOR_BGR2GRAY);
  try {
    AdaptBatchNormStatistics(net, FramesOf(frames));
    FAIL() << "a grey frame accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frame 1"), std::string::npos) << e.what();
  }
}

TEST(ColorSegmenter, FindsTheInstrumentsOfSyntheticFrames) {
  RandomSceneOptions scene_options;
  scene_options.num_instruments = 2;
  RenderOptions render;
  render.supersampling = 2;
  render.noise_std = 2;
  for (uint64_t seed : {1000003ULL, 1000004ULL, 1000005ULL}) {
    const AnalyticScene scene = RandomAnalyticScene(scene_options, seed);
    const RenderedFrame frame = RenderAnalyticScene(scene, render);
    const cv::Mat pred = MakeSegmenter({})->Segment(frame.image).labels;
    const cv::Mat truth = frame.labels > 0;
    const double iou = cv::countNonZero(pred & truth) / double(cv::countNonZero(pred | truth));
    EXPECT_GT(iou, 0.9) << "seed " << seed;
  }
}

TEST(ColorSegmenter, ReddishTissueAloneIsNoInstrument) {
  AnalyticScene scene;  // tissue only
  const RenderedFrame frame = RenderAnalyticScene(scene, {});
  EXPECT_EQ(cv::countNonZero(SegmentInstrumentsByColor(frame.image)), 0);
}

}  // namespace
}  // namespace endoscale
