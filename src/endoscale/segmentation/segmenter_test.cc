#include "endoscale/segmentation/segmenter.h"

#include <gtest/gtest.h>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/io/npy.h"
#include "endoscale/segmentation/color_segmenter.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

// Written by the CTest fixture perception_make_unet11_fixture (python3-torch), run first.
std::string Fixture(const std::string& name) {
  return std::string(ENDOSCALE_UNET11_FIXTURE) + "/" + name;
}

// A fixture file: unet11_<name>.pt and its PyTorch scores scores_<scores>.npy.
struct Case {
  std::string name, scores, head;
  int classes;
};

void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

class Unet11Parity : public ::testing::TestWithParam<Case> {};

TEST_P(Unet11Parity, ScoresMatchPyTorch) {
  SegmenterOptions options;
  options.name = "unet11";
  options.head = ParseSegmentationHead(GetParam().head);
  options.weights = Fixture("unet11_" + GetParam().name + ".pt");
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

// robot-surgery-segmentation's checkpoints (kernel-4 decoder, {'model': DataParallel state
// dict}) for the three heads and both file formats, and the TernausNet package's (kernel 3,
// a plain state dict).
INSTANTIATE_TEST_SUITE_P(VariantsHeadsAndFormats, Unet11Parity,
                         ::testing::Values(Case{"parts_zip", "parts", "parts", 4},
                                           Case{"parts_legacy", "parts", "parts", 4},
                                           Case{"binary_zip", "binary", "binary", 1},
                                           Case{"instruments_zip", "instruments", "instruments", 8},
                                           Case{"ternausnet_binary", "ternausnet_binary", "binary",
                                                1}),
                         [](const auto& info) { return info.param.name; });

TEST(Segmenter, HeadMismatchAndBadOptionsAreInputErrors) {
  SegmenterOptions options;
  options.name = "unet11";
  options.head = SegmentationHead::kBinary;
  options.weights = Fixture("unet11_parts_zip.pt");
  EXPECT_THROW(MakeSegmenter(options), InputError);
  options.weights = "/nonexistent.pt";
  EXPECT_THROW(MakeSegmenter(options), InputError);
  options.name = "sam";
  EXPECT_THROW(MakeSegmenter(options), InputError);
  EXPECT_THROW(ParseSegmentationHead("tools"), InputError);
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
