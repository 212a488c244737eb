#include "endoscale/depth/monodepth2_network.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"
#include "endoscale/depth/depth_estimator.h"
#include "endoscale/depth/int8_calibration.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/io/files.h"
#include "endoscale/io/npy.h"

namespace endoscale {
namespace {

// Written by the CTest fixture depth_make_monodepth2_fixture (python3-torch), which runs first.
std::string FixtureDir() { return ENDOSCALE_MONODEPTH2_FIXTURE; }

cv::Mat Image(cv::Size size) {
  const std::string path = FixtureDir() + "/image_" + std::to_string(size.width) + "x" +
                           std::to_string(size.height) + ".png";
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  EXPECT_FALSE(bgr.empty()) << path;
  return bgr;
}

cv::Mat Reference(cv::Size size, int scale) {
  const std::string path = FixtureDir() + "/disp_" + std::to_string(size.width) + "x" +
                           std::to_string(size.height) + "_scale" + std::to_string(scale) + ".npy";
  return NpyToMat(ReadNpy(path), path);
}

cv::Mat TensorToMat(const at::Tensor& t) {  // 1 x 1 x H x W
  const at::Tensor c = t.contiguous();
  return cv::Mat(static_cast<int>(c.size(2)), static_cast<int>(c.size(3)), CV_32F,
                 c.data_ptr<float>())
      .clone();
}

double MaxAbsDiff(const cv::Mat& a, const cv::Mat& b) {
  EXPECT_EQ(a.size(), b.size());
  return cv::norm(a, b, cv::NORM_INF);
}

struct Variant {
  std::string format;
  bool fold_batchnorm;
  bool channels_last;
};

void PrintTo(const Variant& v, std::ostream* os) {
  *os << v.format << (v.fold_batchnorm ? " folded" : " batchnorm")
      << (v.channels_last ? " nhwc" : " nchw");
}

class Monodepth2Parity : public ::testing::TestWithParam<Variant> {};

TEST_P(Monodepth2Parity, MatchesPyTorchAtEveryScaleAndSize) {
  RelativeDepthOptions options;
  options.fold_batchnorm = GetParam().fold_batchnorm;
  options.channels_last = GetParam().channels_last;
  const Monodepth2Network net =
      Monodepth2Network::FromDirectory(FixtureDir() + "/" + GetParam().format, options);
  EXPECT_EQ(net.trained_width(), 320);
  EXPECT_EQ(net.trained_height(), 256);
  c10::InferenceMode guard;
  for (const cv::Size size : {cv::Size(320, 256), cv::Size(480, 384)}) {
    const cv::Mat blob = ImagesToBlob({Image(size)}, size);
    const at::Tensor x = at::from_blob(const_cast<float*>(blob.ptr<float>()),
                                       {1, 3, size.height, size.width}, at::kFloat);
    const auto disparities = net.Forward(x, 4);
    for (int s = 0; s < 4; ++s) {
      EXPECT_LT(MaxAbsDiff(TensorToMat(disparities[s]), Reference(size, s)), 1e-5)
          << size << " scale " << s;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(FormatsAndOptimisations, Monodepth2Parity,
                         ::testing::Values(Variant{"zip", false, false},
                                           Variant{"legacy", false, false},
                                           Variant{"zip", true, true},
                                           Variant{"legacy", true, false}),
                         [](const auto& info) {
                           return info.param.format +
                                  (info.param.fold_batchnorm ? "_folded" : "_batchnorm") +
                                  (info.param.channels_last ? "_nhwc" : "_nchw");
                         });

TEST(RelativeDepthModel, Monodepth2FolderPredictsTheScaleZeroDisparity) {
  const auto model = LoadRelativeDepthModel(FixtureDir() + "/zip", {});
  EXPECT_EQ(model->TrainedSize(), cv::Size(320, 256));
  const cv::Size size(320, 256);
  const auto out = model->Predict({Image(size), Image(size)}, size);  // a batch of two
  ASSERT_EQ(out.size(), 2u);
  for (const auto& r : out) {
    EXPECT_EQ(r.kind, RelativeDepthKind::kDisparity);
    EXPECT_LT(MaxAbsDiff(r.values, Reference(size, 0)), 1e-5);
  }
}

TEST(RelativeDepthModel, TorchScriptBackEndMatches) {
  RelativeDepthOptions options;  // the exported module expects normalised input
  const auto model = LoadRelativeDepthModel(FixtureDir() + "/monodepth2.pt", options);
  const cv::Size size(320, 256);
  EXPECT_LT(MaxAbsDiff(model->Predict({Image(size)}, size)[0].values, Reference(size, 0)), 1e-5);
}

TEST(RelativeDepthModel, OnnxBackEndMatches) {
  const std::string path = FixtureDir() + "/monodepth2.onnx";
  if (!std::filesystem::exists(path)) {
    std::ifstream why(FixtureDir() + "/onnx_unavailable.txt");
    GTEST_SKIP() << "torch.onnx.export failed: "
                 << std::string(std::istreambuf_iterator<char>(why), {});
  }
  const auto model = LoadRelativeDepthModel(path, {});
  const cv::Size size(320, 256);
  EXPECT_LT(MaxAbsDiff(model->Predict({Image(size)}, size)[0].values, Reference(size, 0)), 1e-4);
}

TEST(RelativeDepthModel, BFloat16StaysCloseToFloat32) {
  RelativeDepthOptions options;
  options.precision = InferencePrecision::kBFloat16;
  const auto model = LoadRelativeDepthModel(FixtureDir() + "/zip", options);
  const cv::Size size(320, 256);
  const cv::Mat bf16 = model->Predict({Image(size)}, size)[0].values;
  const cv::Mat fp32 = Reference(size, 0);
  // Relative to the disparity's spread over the image: bf16 keeps 8 bits of mantissa.
  cv::Scalar mean, std;
  cv::meanStdDev(fp32, mean, std);
  EXPECT_LT(MaxAbsDiff(bf16, fp32) / std[0], 0.5);
  EXPECT_LT(cv::norm(bf16, fp32, cv::NORM_L1) / fp32.total() / std[0], 0.1);
}

// A copy of the fixture's weights in a fresh folder: int8 calibration writes beside them.
std::string CopyOfWeights(const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path dir = ::endoscale::testing::ScratchDir("endoscale_int8_" + name);
  for (const char* f : {"encoder.pth", "depth.pth"}) {
    fs::copy_file(FixtureDir() + "/zip/" + f, dir / f);
  }
  return dir.string();
}

std::string Calibrated(const std::string& name, cv::Size size) {
  const std::string dir = CopyOfWeights(name);
  Int8Calibrator calibrator(dir, InputNormalization::kMonodepth2, 2);
  calibrator.Add(Image(size), size);
  calibrator.Write(/*overwrite=*/false);
  return dir;
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(Int8Encoder, CalibratedOnTheFrameItStaysCloseToFloat32) {
  const cv::Size size(320, 256);
  RelativeDepthOptions options;
  options.precision = InferencePrecision::kInt8;
  const auto model = LoadRelativeDepthModel(Calibrated("close", size), options);
  EXPECT_NE(model->Describe().find("int8 encoder"), std::string::npos) << model->Describe();
  // As depth (Monodepth2's 0.1-100 range), what the scale fit and the metrics see.
  const cv::Mat int8 = ToDepth(model->Predict({Image(size)}, size)[0], 0.1, 100);
  const cv::Mat fp32 = ToDepth({Reference(size, 0), RelativeDepthKind::kDisparity}, 0.1, 100);
  cv::Mat relative;
  cv::absdiff(int8, fp32, relative);
  relative /= fp32;
  EXPECT_LT(cv::mean(relative)[0], 0.01);
  double largest = 0;
  cv::minMaxLoc(relative, nullptr, &largest);
  EXPECT_LT(largest, 0.1);
  EXPECT_GT(largest, 0) << "int8 gave fp32's map exactly: the int8 encoder did not run";
  // Another input size in the same model: LibTorch's oneDNN engine packs weights per shape.
  const cv::Mat larger = model->Predict({Image(size)}, {640, 512})[0].values;
  EXPECT_EQ(larger.size(), cv::Size(640, 512));
  EXPECT_TRUE(cv::checkRange(larger, true, nullptr, 0.0, 1.0));
}

TEST(Int8Encoder, MissingStaleOrIncompleteRangesAreRefusedWithTheFix) {
  RelativeDepthOptions options;
  options.precision = InferencePrecision::kInt8;
  const std::string none = CopyOfWeights("none");
  const std::string no_file = ErrorOf([&] { LoadRelativeDepthModel(none, options); });
  EXPECT_NE(no_file.find("int8_ranges.json: file not found (make it with `endoscale depth "
                         "--calibrate-int8`)"),
            std::string::npos)
      << no_file;

  const std::string dir = Calibrated("stale", {320, 256});
  const std::string path = dir + "/" + kInt8RangesFile;
  Int8Calibration calibration = ReadInt8Calibration(path);
  Int8Calibration stale = calibration;
  stale.encoder_digest = "fnv1a64:0000000000000000";
  WriteInt8Calibration(path, stale);
  const std::string other = ErrorOf([&] { LoadRelativeDepthModel(dir, options); });
  EXPECT_NE(other.find("was made for another encoder.pth"), std::string::npos) << other;

  Int8Calibration other_input = calibration;
  other_input.normalization = "none";
  WriteInt8Calibration(path, other_input);
  const std::string normalised = ErrorOf([&] { LoadRelativeDepthModel(dir, options); });
  EXPECT_NE(normalised.find("was recorded with input normalisation 'none', this run uses "
                            "'monodepth2' (--normalize)"),
            std::string::npos)
      << normalised;

  Int8Calibration incomplete = calibration;
  incomplete.ranges.erase("layer3.1.out");
  WriteInt8Calibration(path, incomplete);
  const std::string missing = ErrorOf([&] { LoadRelativeDepthModel(dir, options); });
  EXPECT_NE(missing.find("has no range for the activation 'layer3.1.out'"), std::string::npos)
      << missing;
}

TEST(Int8Encoder, IsForMonodepth2FoldersOnTheCpu) {
  RelativeDepthOptions options;
  options.precision = InferencePrecision::kInt8;
  const std::string script =
      ErrorOf([&] { LoadRelativeDepthModel(FixtureDir() + "/monodepth2.pt", options); });
  EXPECT_NE(script.find("int8 is for Monodepth2 folders only"), std::string::npos) << script;
  const StateDictOptions plain{{}, ""};
  const StateDict encoder =
      ExtractStateDict(LoadCheckpoint(FixtureDir() + "/zip/encoder.pth"), plain);
  const StateDict decoder =
      ExtractStateDict(LoadCheckpoint(FixtureDir() + "/zip/depth.pth"), plain);
  EXPECT_THROW(Monodepth2Network(encoder, decoder, options), InputError);  // no ranges
  const ActivationRanges ranges;
  RelativeDepthOptions unfolded = options;
  unfolded.fold_batchnorm = false;
  const std::string fold = ErrorOf([&] { Monodepth2Network(encoder, decoder, unfolded, &ranges); });
  EXPECT_NE(fold.find("int8 needs batch norms folded"), std::string::npos) << fold;
  EXPECT_EQ(ParseInferencePrecision("int8", "--precision"), InferencePrecision::kInt8);
}

TEST(Int8Calibration, RoundTripsAndRefusesMalformedFiles) {
  const std::string dir = CopyOfWeights("file");
  const std::string path = dir + "/ranges.json";
  Int8Calibration c;
  c.ranges = {{"input", {-2.0f, 2.5f}}, {"conv1", {0.0f, 11.5f}}};
  c.encoder_digest = "fnv1a64:0123456789abcdef";
  c.images = 3;
  c.sizes = "320x256";
  c.normalization = "none";
  WriteInt8Calibration(path, c);
  const Int8Calibration back = ReadInt8Calibration(path);
  EXPECT_EQ(back.ranges, c.ranges);
  EXPECT_EQ(back.encoder_digest, c.encoder_digest);
  EXPECT_EQ(back.images, 3);
  EXPECT_EQ(back.sizes, "320x256");
  EXPECT_EQ(back.normalization, "none");

  WriteFileAtomic(path,
                  "{\"format\": \"endoscale-int8-ranges\", \"version\": 1, "
                  "\"encoder_digest\": \"x\", \"images\": 1, \"normalization\": \"none\", "
                  "\"ranges\": {\"conv1\": [3, 1]}}");
  const std::string reversed = ErrorOf([&] { ReadInt8Calibration(path); });
  EXPECT_NE(reversed.find("range 'conv1': smallest 3"), std::string::npos) << reversed;
  WriteFileAtomic(path, "{\"format\": \"something else\"}");
  EXPECT_NE(ErrorOf([&] { ReadInt8Calibration(path); }).find("not an int8 range file"),
            std::string::npos);
  WriteFileAtomic(path, "not json");
  EXPECT_NE(ErrorOf([&] { ReadInt8Calibration(path); }).find("not JSON"), std::string::npos);
}

TEST(Int8Calibrator, NeedsAFrameAndKeepsAnExistingFileUnlessTold) {
  const std::string dir = CopyOfWeights("calibrator");
  Int8Calibrator calibrator(dir, InputNormalization::kMonodepth2, 2);
  EXPECT_NE(ErrorOf([&] { calibrator.Write(false); }).find("no calibration frame was given"),
            std::string::npos);
  calibrator.Add(Image({320, 256}), {320, 256});
  calibrator.Add(Image({320, 256}), {480, 384});
  EXPECT_EQ(calibrator.frames(), 2);
  const std::string path = calibrator.Write(false);
  EXPECT_EQ(ReadInt8Calibration(path).sizes, "320x256,480x384");
  EXPECT_EQ(ReadInt8Calibration(path).encoder_digest, FileDigest(dir + "/encoder.pth"));
  EXPECT_NE(ErrorOf([&] { calibrator.Write(false); }).find("give --overwrite"), std::string::npos);
  EXPECT_NO_THROW(calibrator.Write(true));
  EXPECT_THROW(Int8Calibrator(FixtureDir(), InputNormalization::kMonodepth2, 2), InputError);
}

TEST(Monodepth2Network, NamesAMissingOrMisshapenParameter) {
  const StateDictOptions plain{{}, ""};
  StateDict encoder = ExtractStateDict(LoadCheckpoint(FixtureDir() + "/zip/encoder.pth"), plain);
  const StateDict decoder =
      ExtractStateDict(LoadCheckpoint(FixtureDir() + "/zip/depth.pth"), plain);
  StateDict missing = encoder;
  missing.tensors.erase("encoder.layer3.1.bn2.running_var");
  try {
    Monodepth2Network(missing, decoder, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("encoder.layer3.1.bn2.running_var is missing"),
              std::string::npos)
        << e.what();
  }
  StateDict wrong = decoder;
  wrong.tensors["decoder.10.conv.weight"] = at::zeros({1, 32, 3, 3});
  try {
    Monodepth2Network(encoder, wrong, {});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("decoder.10.conv.weight has shape [1, 32, 3, 3], "
                                         "expected [1, 16, 3, 3]"),
              std::string::npos)
        << e.what();
  }
}

TEST(RelativeDepthModel, RejectsBadSizesAndPaths) {
  const auto model = LoadRelativeDepthModel(FixtureDir() + "/zip", {});
  EXPECT_THROW(model->Predict({Image({320, 256})}, cv::Size(330, 256)), InputError);
  EXPECT_THROW(LoadRelativeDepthModel("/nonexistent/weights", {}), InputError);
  EXPECT_THROW(LoadRelativeDepthModel(FixtureDir() + "/image_320x256.png", {}), InputError);
  RelativeDepthOptions bad;
  bad.device = "toaster";
  EXPECT_THROW(LoadRelativeDepthModel(FixtureDir() + "/zip", bad), InputError);
}

TEST(DisparityConversion, FollowsMonodepth2AndInverts) {
  RelativeDepth d;
  d.values = (cv::Mat_<float>(1, 3) << 0.f, 0.5f, 1.f);
  const cv::Mat depth = ToDepth(d, 0.1, 100);
  EXPECT_NEAR(depth.at<float>(0), 100, 1e-3);
  EXPECT_NEAR(depth.at<float>(2), 0.1, 1e-6);
  EXPECT_NEAR(depth.at<float>(1), 1 / (0.01 + 0.5 * (10 - 0.01)), 1e-6);
  const cv::Mat back = ToDisparity({depth, RelativeDepthKind::kDepth}, 0.1, 100);
  EXPECT_LT(cv::norm(back, d.values, cv::NORM_INF), 1e-5);
  EXPECT_THROW(ToDepth(d, 1, 0.5), InputError);
}

}  // namespace
}  // namespace endoscale

namespace endoscale {
namespace {

TEST(EstimateRelativeDepth, OnePassAtImageSizeIsTheRawDisparity) {
  const auto model = LoadRelativeDepthModel(FixtureDir() + "/zip", {});
  DepthEstimatorOptions options;
  options.size = {480, 384};
  const DepthEstimate e = EstimateRelativeDepth(*model, Image({480, 384}), options);
  EXPECT_EQ(e.kind, RelativeDepthKind::kDisparity);
  EXPECT_LT(MaxAbsDiff(e.values, Reference({480, 384}, 0)), 1e-5);
}

TEST(EstimateRelativeDepth, FusedPairComesBackAtTheImageSizeAsDepth) {
  const auto model = LoadRelativeDepthModel(FixtureDir() + "/legacy", {});
  cv::Mat image;
  cv::resize(Image({480, 384}), image, cv::Size(640, 512));
  DepthEstimatorOptions options;
  options.fuse_size = {480, 384};
  options.output_kind = RelativeDepthKind::kDepth;
  const DepthEstimate e = EstimateRelativeDepth(*model, image, options);
  EXPECT_EQ(e.values.size(), image.size());
  EXPECT_EQ(e.kind, RelativeDepthKind::kDepth);
  double lo, hi;
  cv::minMaxLoc(e.values, &lo, &hi);
  EXPECT_GT(lo, 0.1 - 1e-6);
  EXPECT_LT(hi, 100 + 1e-3);
  EXPECT_GT(e.fusion_ms, 0);
}

TEST(EstimateRelativeDepth, RejectsBadOptions) {
  DepthEstimatorOptions options;
  options.fuse_size = {500, 384};
  EXPECT_THROW(options.Check(), InputError);
}

TEST(InferencePrecision, AutoIsBf16OnlyOnACpuThatHasIt) {
  EXPECT_EQ(ParseInferencePrecision("fp32", "--precision"), InferencePrecision::kFloat32);
  EXPECT_EQ(ParseInferencePrecision("bf16", "--precision"), InferencePrecision::kBFloat16);
  EXPECT_EQ(ParseInferencePrecision("auto", "--precision", "cpu"),
            CpuHasFastBfloat16() ? InferencePrecision::kBFloat16 : InferencePrecision::kFloat32);
  EXPECT_EQ(ParseInferencePrecision("auto", "--precision", "cuda:0"), InferencePrecision::kFloat32);
  EXPECT_THROW(ParseInferencePrecision("fp16", "--precision"), InputError);
}

TEST(InferencePrecision, TheCpuIsTheCpuByAnyOfItsNames) {
  // "cpu:0" once counted as not a CPU here (fp32 for auto, bf16 never checked) while training
  // read it as one: both now ask IsCpuDevice.
  EXPECT_EQ(ParseInferencePrecision("auto", "--precision", "cpu:0"),
            ParseInferencePrecision("auto", "--precision", "cpu"));
  EXPECT_EQ(AutoPicksBfloat16("cpu:0"), CpuHasFastBfloat16());
  EXPECT_FALSE(AutoPicksBfloat16("cuda"));
  if (Bfloat16Refusal().empty()) {
    EXPECT_NO_THROW(CheckBfloat16Runs("cpu:0", "--precision"));
  } else {
    EXPECT_THROW(CheckBfloat16Runs("cpu:0", "--precision"), OptionError);
  }
  EXPECT_NO_THROW(CheckBfloat16Runs("cuda", "--precision"));  // LibTorch's to refuse
}

}  // namespace
}  // namespace endoscale
