#include "endoscale/train/depth_training.h"

#include <ATen/ATen.h>
#include <ATen/autocast_mode.h>
#include <gtest/gtest.h>
#include <torch/nn/module.h>
#include <torch/optim/adam.h>
#include <torch/serialize/archive.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>
#include <tuple>

#include "endoscale/checkpoint/checkpoint.h"
#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/errors_for_tests.h"
#include "endoscale/core/scratch_dir_for_tests.h"
#include "endoscale/datasets/dataset_test_fixtures.h"
#include "endoscale/datasets/synth_layout.h"
#include "endoscale/depth/monodepth2_network.h"
#include "endoscale/depth/relative_depth.h"
#include "endoscale/io/npy.h"
#include "endoscale/synth/synth_dataset.h"
#include "endoscale/train/epoch_data.h"
#include "endoscale/train/monodepth2_model.h"

namespace endoscale::train {
namespace {

namespace fs = std::filesystem;

fs::path TempDir(const std::string& name) {
  return testing::ScratchDir("endoscale_depth_training_test_" + name);
}

using testing::ExpectErrorNaming;

void SaveNpy(const fs::path& path, const at::Tensor& t) {
  const at::Tensor c = t.detach().to(at::kFloat).contiguous();
  WriteNpy(path.string(), c.sizes().vec(), c.data_ptr<float>());
}

TEST(Monodepth2Model, ParameterNamesAreMonodepth2s) {
  Monodepth2Model m;
  const auto encoder = m.encoder->named_parameters();
  EXPECT_TRUE(encoder.contains("encoder.conv1.weight"));
  EXPECT_TRUE(encoder.contains("encoder.layer2.0.downsample.0.weight"));
  EXPECT_TRUE(encoder.contains("encoder.fc.weight"));
  EXPECT_TRUE(m.encoder->named_buffers().contains("encoder.layer4.1.bn2.running_var"));
  EXPECT_EQ(m.pose_encoder->named_parameters()["encoder.conv1.weight"].size(1), 6);
  const auto depth = m.depth->named_parameters();
  EXPECT_TRUE(depth.contains("decoder.0.conv.conv.weight"));
  EXPECT_TRUE(depth.contains("decoder.13.conv.bias"));
  EXPECT_EQ(depth["decoder.9.conv.conv.weight"].size(1), 16);  // upconv (0, 1): no skip
  EXPECT_EQ(m.pose->named_parameters()["net.3.weight"].size(0), 12);
}

// The training modules are built from the architecture's one definition
// (depth/monodepth2_layout.h): their parameters are its layers, by name and shape, and no more
// (fc aside, kept for the official state dict).
TEST(Monodepth2Model, ParametersAreTheLayoutsLayers) {
  namespace md2 = monodepth2;
  std::map<std::string, std::vector<int64_t>> expected;
  const auto conv = [&](const md2::ConvLayer& c) {
    expected[c.name + ".weight"] = {c.out, c.in, c.kernel, c.kernel};
    if (c.bias) expected[c.name + ".bias"] = {c.out};
  };
  const auto conv_bn = [&](const md2::ConvBnLayer& l) {
    conv(l.conv);
    expected[l.bn + ".weight"] = {l.conv.out};
    expected[l.bn + ".bias"] = {l.conv.out};
  };
  conv_bn(md2::EncoderStem(1));
  for (const md2::BasicBlockLayers& b : md2::EncoderBlocks()) {
    conv_bn(b.conv1);
    conv_bn(b.conv2);
    if (b.downsample) conv_bn(*b.downsample);
  }
  for (const md2::ConvLayer& c : md2::DecoderUpconvs()) conv(c);
  for (const md2::ConvLayer& c : md2::DecoderDispconvs()) conv(c);
  Monodepth2Model m;
  for (const torch::nn::Module* module :
       std::vector<const torch::nn::Module*>{m.encoder.get(), m.depth.get()}) {
    for (const auto& p : module->named_parameters()) {
      if (p.key().rfind("encoder.fc.", 0) == 0) continue;
      const auto it = expected.find(p.key());
      ASSERT_NE(it, expected.end()) << p.key() << " is not in the layout";
      EXPECT_EQ(p.value().sizes().vec(), it->second) << p.key();
      expected.erase(it);
    }
  }
  for (const auto& [name, shape] : expected) ADD_FAILURE() << name << " has no parameter";
}

// The networks written in Monodepth2's format are what the inference path reads: same
// disparities at every scale.
TEST(Monodepth2Model, SavedWeightsLoadInTheInferenceNetwork) {
  torch::manual_seed(3);
  Monodepth2Model m;
  m.Train(false);
  const at::Tensor x = at::rand({1, 3, 64, 96});
  torch::NoGradGuard no_grad;
  const std::vector<at::Tensor> expected = m.depth->forward(m.encoder->forward(x));
  const fs::path dir = TempDir("inference");
  SaveMonodepth2(m, dir.string(), 96, 64, /*half=*/false);
  RelativeDepthOptions options;
  options.threads = 1;
  const Monodepth2Network net = Monodepth2Network::FromDirectory(dir.string(), options);
  EXPECT_EQ(net.trained_width(), 96);
  EXPECT_EQ(net.trained_height(), 64);
  const std::vector<at::Tensor> got = net.Forward(x, 4);
  for (int s = 0; s < 4; ++s) {
    EXPECT_LT((got[s] - expected[s]).abs().max().item<double>(), 1e-4) << "scale " << s;
  }
}

// PyTorch loads the four files strictly into Monodepth2's own modules and computes the same
// disparities and poses (monodepth2_reference.py check).
TEST(Monodepth2Model, SavedWeightsLoadInPyTorch) {
  torch::manual_seed(4);
  Monodepth2Model m;
  m.Train(false);
  const fs::path dir = TempDir("pytorch");
  SaveMonodepth2(m, dir.string(), 96, 64, /*half=*/false);
  std::array<at::Tensor, 3> frames;
  for (int k = 0; k < 3; ++k) {
    frames[k] = at::rand({1, 3, 64, 96});
    SaveNpy(dir / ("input_" + std::to_string(k) + ".npy"), frames[k]);
  }
  torch::NoGradGuard no_grad;
  const std::vector<at::Tensor> disp = m.depth->forward(m.encoder->forward(frames[1]));
  for (int s = 0; s < 4; ++s) SaveNpy(dir / ("cpp_disp" + std::to_string(s) + ".npy"), disp[s]);
  const PoseOutput pose =
      m.pose->forward(m.pose_encoder->forward(at::cat({frames[1], frames[2]}, 1)));
  SaveNpy(dir / "cpp_axis_angle.npy", pose.axis_angle);
  SaveNpy(dir / "cpp_translation.npy", pose.translation);
  const std::string command =
      std::string(ENDOSCALE_PYTHON3) + " " + ENDOSCALE_REFERENCE_SCRIPT + " check " + dir.string();
  EXPECT_EQ(std::system(command.c_str()), 0) << command;
}

at::Tensor LoadNpy(const fs::path& path) {
  NpyArray a = ReadNpy(path.string());
  return at::from_blob(a.data.data(), a.shape, at::kFloat).clone();
}

// The other way round: the four files as Monodepth2's own trainer saves them (torch.save of each
// state_dict, the encoder's with height, width and use_stereo; written by PyTorch from the
// reference script's modules) load, strictly, into the training model (what --init reads),
// which then computes PyTorch's disparities and poses.
TEST(Monodepth2Model, WeightsSavedByMonodepth2sTrainerLoad) {
  const fs::path dir = TempDir("from_pytorch");
  const std::string command =
      std::string(ENDOSCALE_PYTHON3) + " " + ENDOSCALE_REFERENCE_SCRIPT + " write " + dir.string();
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
  Monodepth2Model m;
  ASSERT_TRUE(LoadMonodepth2(m, dir.string(), PoseFiles::kIfPresent));
  m.Train(false);
  std::array<at::Tensor, 3> frames;
  for (int k = 0; k < 3; ++k) frames[k] = LoadNpy(dir / ("input_" + std::to_string(k) + ".npy"));
  torch::NoGradGuard no_grad;
  const std::vector<at::Tensor> disp = m.depth->forward(m.encoder->forward(frames[1]));
  const PoseOutput pose =
      m.pose->forward(m.pose_encoder->forward(at::cat({frames[1], frames[2]}, 1)));
  auto relative_error = [](const at::Tensor& got, const at::Tensor& ref) {
    return ((got.reshape(ref.sizes()) - ref).abs().max() / (ref.abs().max() + 1e-12))
        .item<double>();
  };
  for (int s = 0; s < 4; ++s) {
    EXPECT_LT(relative_error(disp[s], LoadNpy(dir / ("ref_disp" + std::to_string(s) + ".npy"))),
              1e-4)
        << "scale " << s;
  }
  EXPECT_LT(relative_error(pose.axis_angle, LoadNpy(dir / "ref_axis_angle.npy")), 1e-4);
  EXPECT_LT(relative_error(pose.translation, LoadNpy(dir / "ref_translation.npy")), 1e-4);
}

TEST(Monodepth2Model, HalfWeightsRoundTrip) {
  torch::manual_seed(5);
  Monodepth2Model a, b;
  const fs::path dir = TempDir("half");
  SaveMonodepth2(a, dir.string(), 96, 64, /*half=*/true);
  EXPECT_LT(fs::file_size(dir / "encoder.pth"), 25u << 20);  // 11.7 M parameters, 2 bytes each
  LoadMonodepth2(b, dir.string());
  const auto pa = a.depth->named_parameters(), pb = b.depth->named_parameters();
  for (const auto& p : pa) {
    const at::Tensor rounded = p.value().to(at::kHalf).to(at::kFloat);
    EXPECT_TRUE(at::equal(rounded, pb[p.key()])) << p.key();
  }
}

TEST(Monodepth2Model, LoadingTheWrongFileNamesTheParameter) {
  Monodepth2Model m;
  const fs::path dir = TempDir("wrong");
  SaveMonodepth2(m, dir.string(), 96, 64, false);
  fs::copy_file(dir / "depth.pth", dir / "encoder.pth", fs::copy_options::overwrite_existing);
  ExpectErrorNaming([&] { LoadMonodepth2(m, dir.string()); }, "encoder.conv1.weight is missing");
}

// The depth half alone: the same depth weights as the whole model's, the pose files not read
// (a broken one does not matter), the depth files as strictly as LoadMonodepth2 reads them.
TEST(Monodepth2Model, TheDepthNetworksLoadWithoutThePoseFiles) {
  torch::manual_seed(6);
  Monodepth2Model saved;
  const fs::path dir = TempDir("depth_half");
  SaveMonodepth2(saved, dir.string(), 96, 64, /*half=*/false);
  std::ofstream(dir / "pose.pth", std::ios::trunc) << "not a checkpoint";
  Monodepth2DepthNetworks depth_only;
  LoadMonodepth2Depth(depth_only, dir.string());
  const auto ps = saved.depth->named_parameters(), pd = depth_only.depth->named_parameters();
  for (const auto& p : ps) EXPECT_TRUE(at::equal(p.value(), pd[p.key()])) << p.key();
  EXPECT_TRUE(at::equal(saved.encoder->named_parameters()["encoder.conv1.weight"],
                        depth_only.encoder->named_parameters()["encoder.conv1.weight"]));
  fs::remove(dir / "depth.pth");
  ExpectErrorNaming([&] { LoadMonodepth2Depth(depth_only, dir.string()); }, "depth.pth");
}

// A tiny rendered dataset (5 sequences of 5 frames: 3 train, 1 val, 1 test), made once per
// test process under a name of its own (CTest may run this file's tests at the same time).
const std::string& TinyDataset() {
  static const std::string dir = WriteSmallSynthDataset(
      TempDir("data_" +
              std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()))
          .string(),
      /*sequences=*/5, /*frames=*/5, 96, 64, /*instruments=*/1);
  return dir;
}

DepthTrainingOptions TinyOptions(const std::string& out) {
  DepthTrainingOptions o;
  o.data_dir = TinyDataset();
  o.out_dir = TempDir(out).string();
  o.size = cv::Size(96, 64);
  o.batch = 3;
  o.threads = 1;  // one thread: bit-exact runs to compare
  return o;
}

TEST(TrainDepth, AFewStepsReduceThePhotometricLoss) {
  DepthTrainingOptions o = TinyOptions("reduce");
  o.epochs = 4;
  o.augment = false;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  EXPECT_EQ(r.train_samples, 9);   // 3 sequences x frames 1..3
  ASSERT_EQ(r.epochs.size(), 5u);  // epoch 0: the starting weights' validation
  EXPECT_EQ(r.epochs.front().epoch, 0);
  EXPECT_LT(r.epochs.back().train_loss, r.epochs[1].train_loss) << log.str();
  EXPECT_GT(r.epochs.back().val_frames, 0);
  for (const char* file : {"encoder.pth", "depth.pth", "pose_encoder.pth", "pose.pth"}) {
    EXPECT_TRUE(fs::exists(fs::path(r.best_weights) / file)) << file;
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "last" / file)) << file;
  }
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "log.csv"));
}

// bf16 autocasts the networks alone: from the same weights on the same batch, the first step's
// loss is fp32's to within bf16's rounding but not to the bit; validation, in fp32, starts
// the same to the bit; the loss falls; the weights written stay fp32; autocast is off again.
TEST(TrainDepth, Bfloat16RunsTheNetworksInBf16AndTheRestInFp32) {
  if (!Bfloat16Refusal().empty()) GTEST_SKIP() << Bfloat16Refusal();
  DepthTrainingOptions fp32 = TinyOptions("precision_fp32");
  fp32.epochs = 1;  // for its first step and its validation
  fp32.max_samples = 6;
  fp32.augment = false;
  DepthTrainingOptions bf16 = fp32;
  bf16.out_dir = TempDir("precision_bf16").string();
  bf16.precision = TrainingPrecision::kBFloat16;
  bf16.epochs = 3;
  std::ostringstream log;
  const DepthTrainingResult a = TrainDepth(fp32, log, false);
  const DepthTrainingResult b = TrainDepth(bf16, log, false);
  EXPECT_FALSE(at::autocast::is_cpu_enabled());
  ASSERT_FALSE(a.step_losses.empty());
  ASSERT_FALSE(b.step_losses.empty());
  EXPECT_NEAR(b.step_losses[0], a.step_losses[0], 0.01 * a.step_losses[0]);
  EXPECT_NE(b.step_losses[0], a.step_losses[0]);
  EXPECT_EQ(b.epochs[0].val_abs_rel, a.epochs[0].val_abs_rel);
  EXPECT_LT(b.epochs.back().train_loss, b.epochs[1].train_loss) << log.str();
  const StateDict encoder =
      ExtractStateDict(LoadCheckpoint((fs::path(bf16.out_dir) / "last" / "encoder.pth").string()));
  EXPECT_EQ(encoder.tensors.at("encoder.conv1.weight").scalar_type(), at::kFloat);
  EXPECT_NE(log.str().find("training on cpu in bf16"), std::string::npos) << log.str();
}

TEST(TrainDepth, ThePrecisionIsParsedWithTheDevice) {
  EXPECT_EQ(ParseTrainingPrecision("fp32", "cpu"), TrainingPrecision::kFloat32);
  EXPECT_EQ(ParseTrainingPrecision("bf16", "cuda"), TrainingPrecision::kBFloat16);
  EXPECT_EQ(ParseTrainingPrecision("auto", "cpu"),
            CpuHasFastBfloat16() ? TrainingPrecision::kBFloat16 : TrainingPrecision::kFloat32);
  EXPECT_EQ(ParseTrainingPrecision("auto", "cuda"), TrainingPrecision::kFloat32);
  EXPECT_EQ(ParseTrainingPrecision("auto", "cpu:0"), ParseTrainingPrecision("auto", "cpu"));
  ExpectErrorNaming<OptionError>(
      [] { ParseTrainingPrecision("fp16", "cpu"); },
      "DepthTrainingOptions.precision: 'fp16' is not fp32, bf16 or auto");
}

// A tiny run of `epochs` without augmentation at lr 3e-4, to see a supervised term learnt.
DepthTrainingOptions SupervisedOptions(const std::string& out, int epochs) {
  DepthTrainingOptions o = TinyOptions(out);
  o.epochs = epochs;
  o.augment = false;
  o.learning_rate = 3e-4;
  return o;
}

TEST(TrainDepth, TheSupervisedTermIsLearnt) {
  DepthTrainingOptions o = SupervisedOptions("supervised", 4);
  o.supervised_weight = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_EQ(r.epochs.size(), 5u);
  EXPECT_LT(r.epochs.back().train_loss, 0.8 * r.epochs[1].train_loss) << log.str();
}

TEST(TrainDepth, TheShaftTermIsLearntAndLogged) {
  DepthTrainingOptions o = SupervisedOptions("shaft", 3);
  o.shaft_weight = 10;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_EQ(r.epochs.size(), 4u);
  ASSERT_GT(r.epochs[1].train_shaft, 0) << "no tiny frame has enough shaft: " << log.str();
  EXPECT_LT(r.epochs.back().train_shaft, r.epochs[1].train_shaft) << log.str();
  EXPECT_NE(log.str().find("shaft term"), std::string::npos);
  std::ifstream csv(fs::path(o.out_dir) / "log.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",train_shaft"), std::string::npos) << header;
}

TEST(TrainDepth, MaskedInstrumentsAreLeftOutOfThePhotometricLoss) {
  DepthTrainingOptions o = TinyOptions("unmasked");
  o.epochs = 1;
  o.augment = false;
  o.max_samples = 3;
  std::ostringstream log;
  const DepthTrainingResult all = TrainDepth(o, log, false);
  o.out_dir = TempDir("masked").string();
  o.mask_instruments = true;
  const DepthTrainingResult masked = TrainDepth(o, log, false);
  // The first step's weights are the same (same seed): the loss differs by the pixels left out.
  EXPECT_NE(all.step_losses.front(), masked.step_losses.front());
  EXPECT_EQ(all.epochs[0].val_abs_rel, masked.epochs[0].val_abs_rel);  // validation unchanged
}

TEST(TrainDepth, TheValidationScoreAddsTheShaftBiasWhenAsked) {
  DepthTrainingOptions o;
  DepthEpochLog e;
  e.epoch = 2;
  e.val_frames = 10;
  e.val_abs_rel = 0.05;
  e.val_shaft_frames = 8;
  e.val_shaft_bias = 0.001;  // the median: half the frames one way, half the other
  e.val_shaft_abs_bias = 0.04;
  EXPECT_DOUBLE_EQ(ValidationScore(e, o), 0.05);
  o.best_by = BestBy::kAbsRelPlusShaftBias;
  EXPECT_DOUBLE_EQ(ValidationScore(e, o), 0.09);
  e.val_shaft_frames = 0;  // no labels: the Abs Rel alone
  EXPECT_DOUBLE_EQ(ValidationScore(e, o), 0.05);
  o.freeze_depth = true;
  e.val_pose_targets = 3;
  e.val_pose_flow_error_px = 1.5;
  EXPECT_DOUBLE_EQ(ValidationScore(e, o), 1.5);
  for (BestBy b : {BestBy::kAbsRel, BestBy::kAbsRelPlusShaftBias, BestBy::kPipelineMetric})
    EXPECT_EQ(ParseBestBy(ToString(b)), b);
  ExpectErrorNaming<OptionError>([&] { ParseBestBy("shaft"); }, "DepthTrainingOptions.best_by");
  // The pipeline's metric Abs Rel, where asked, whatever else validation measured; an epoch
  // whose pipeline gave no frame a metric depth is never the best.
  o.freeze_depth = false;
  o.best_by = BestBy::kPipelineMetric;
  e.val_pipeline_abs_rel = 0.11;
  EXPECT_DOUBLE_EQ(ValidationScore(e, o), 0.11);
  e.val_pipeline_abs_rel = std::nan("");
  EXPECT_EQ(ValidationScore(e, o), std::numeric_limits<double>::infinity());
}

// The float64 sum of a Monodepth2 folder's depth decoder weights: which weights a folder holds.
double DecoderSum(const fs::path& dir) {
  Monodepth2Model m;
  LoadMonodepth2(m, dir.string(), PoseFiles::kIfPresent);
  double sum = 0;
  for (const at::Tensor& p : m.depth->parameters()) sum += p.to(at::kDouble).sum().item<double>();
  return sum;
}

// best/ follows the pipeline's score: the rule is the library's, the pipeline the CLI's (here a
// stand-in that reads the weights it is given, scores epochs 0 and 1 as 0.5 and 0.2, and fails
// on epoch 2: the run goes on, that epoch is not best).
TEST(TrainDepth, TheMetricRuleKeepsTheEpochThePipelineScoresBest) {
  DepthTrainingOptions o = TinyOptions("pipeline_metric");
  o.epochs = 2;
  o.augment = false;
  o.learning_rate = 1e-3;  // enough for each epoch's weights to differ
  o.best_by = BestBy::kPipelineMetric;
  const std::vector<double> scores = {0.5, 0.2};
  std::vector<double> scored_sums;
  o.pipeline_score = [&](const std::string& weights_dir) {
    EXPECT_TRUE(fs::exists(fs::path(weights_dir) / "encoder.pth"));
    EXPECT_FALSE(fs::exists(fs::path(weights_dir) / "pose.pth"));  // the depth networks only
    scored_sums.push_back(DecoderSum(weights_dir));
    if (scored_sums.size() > scores.size()) throw InputError("val", "a disk that filled up");
    return scores.at(scored_sums.size() - 1);
  };
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_EQ(scored_sums.size(), 3u);  // epoch 0 (the start), 1 and 2
  ASSERT_EQ(r.epochs.size(), 3u);
  EXPECT_EQ(r.epochs[1].val_pipeline_abs_rel, 0.2);
  EXPECT_TRUE(std::isnan(r.epochs[2].val_pipeline_abs_rel));
  EXPECT_NE(log.str().find("validation of epoch 2 failed, so it is not kept as best: val: a disk"),
            std::string::npos)
      << log.str();
  EXPECT_NE(scored_sums[1], scored_sums[2]);
  // best/ is epoch 1's (float16 there: equal to within its rounding), not the last epoch's.
  const double best = DecoderSum(r.best_weights);
  EXPECT_LT(std::abs(best - scored_sums[1]), std::abs(best - scored_sums[2])) << log.str();
  EXPECT_NE(log.str().find("pipeline metric Abs Rel 0.2"), std::string::npos) << log.str();
  EXPECT_FALSE(fs::exists(fs::path(o.out_dir) / "pipeline_validation_weights"));
  std::ifstream csv(fs::path(o.out_dir) / "log.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",val_pipeline_abs_rel"), std::string::npos) << header;
  int rows = 0;  // epoch 2's too: its checkpoint, written before its row, was not lost
  for (std::string row; std::getline(csv, row);) ++rows;
  EXPECT_EQ(rows, 3);

  // Refused: without the scoring, and with the depth frozen (it cannot change the score).
  DepthTrainingOptions bad = TinyOptions("pipeline_metric_bad");
  bad.best_by = BestBy::kPipelineMetric;
  ExpectErrorNaming<OptionError>([&] { bad.Check(); }, "metric needs pipeline_score");
  bad.pipeline_score = o.pipeline_score;
  bad.freeze_depth = true;
  bad.init_dir = r.best_weights;
  ExpectErrorNaming<OptionError>([&] { bad.Check(); }, "metric scores the depth");
}

TEST(TrainDepth, TheLearningRateWarmsUpOverTheRunAndThenSteps) {
  DepthTrainingOptions o;
  o.learning_rate = 1e-4;
  o.lr_step_epochs = 3;
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 1, 0), 1e-4);  // no warm-up: the full rate at once
  o.warmup_steps = 4;
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 1, 0), 0.25e-4);
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 1, 2), 0.75e-4);
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 1, 3), 1e-4);
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 2, 1000), 1e-4);
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 4, 1000), 1e-5);  // stepped after 3 epochs
  // A warm-up longer than the first epoch goes on into the next, by the run's step count.
  o.warmup_steps = 100;
  EXPECT_DOUBLE_EQ(ScheduledLearningRate(o, 2, 49), 0.5e-4);
}

// With a warm-up that spans the epoch boundary, so that the resumed epoch must pick up the
// warm-up where the first left it.
// A run in two parts (`first`, then `second` resumed from its checkpoint) took the same steps, to
// the bit, as `uninterrupted`.
void ExpectResumedAsUninterrupted(const DepthTrainingResult& first,
                                  const DepthTrainingResult& second,
                                  const DepthTrainingResult& uninterrupted) {
  std::vector<double> resumed = first.step_losses;
  resumed.insert(resumed.end(), second.step_losses.begin(), second.step_losses.end());
  ASSERT_EQ(resumed.size(), uninterrupted.step_losses.size());
  for (size_t i = 0; i < resumed.size(); ++i)
    EXPECT_DOUBLE_EQ(resumed[i], uninterrupted.step_losses[i]) << "step " << i;
}

TEST(TrainDepth, ResumeContinuesExactly) {
  DepthTrainingOptions whole = TinyOptions("whole");
  whole.epochs = 2;
  whole.warmup_steps = 1000;
  std::ostringstream log;
  const DepthTrainingResult uninterrupted = TrainDepth(whole, log, false);

  DepthTrainingOptions part = TinyOptions("part");
  part.warmup_steps = whole.warmup_steps;
  part.epochs = 1;
  const DepthTrainingResult first = TrainDepth(part, log, false);
  part.epochs = 2;
  part.resume = true;
  const DepthTrainingResult second = TrainDepth(part, log, false);
  ASSERT_EQ(second.epochs.size(), 1u);
  ExpectResumedAsUninterrupted(first, second, uninterrupted);
  const int64_t steps = static_cast<int64_t>(first.step_losses.size() + second.step_losses.size());
  EXPECT_DOUBLE_EQ(second.epochs[0].learning_rate, ScheduledLearningRate(part, 2, steps - 1));
  EXPECT_DOUBLE_EQ(second.epochs[0].learning_rate,
                   part.learning_rate * static_cast<double>(steps) / part.warmup_steps);
}

// A checkpoint in the layout written before the best score had its name and before the
// optimiser's groups were recorded (best_abs_rel; no freeze_depth, no parameter_groups) resumes,
// as one parameter group; resumed with a pose rate of its own, it is refused by name.
TEST(TrainDepth, ACheckpointOfTheEarlierLayoutResumes) {
  DepthTrainingOptions o = TinyOptions("old_checkpoint");
  o.epochs = 1;
  std::ostringstream log;
  TrainDepth(o, log, false);
  Monodepth2Model model;
  LoadMonodepth2(model, (fs::path(o.out_dir) / "last").string());
  torch::optim::Adam optimizer(model.Parameters(), torch::optim::AdamOptions(o.learning_rate));
  torch::serialize::OutputArchive archive;
  const std::vector<std::pair<std::string, torch::nn::Module*>> modules = {
      {"encoder", model.encoder.get()},
      {"depth", model.depth.get()},
      {"pose_encoder", model.pose_encoder.get()},
      {"pose", model.pose.get()}};
  for (const auto& [name, module] : modules) {
    torch::serialize::OutputArchive sub;
    module->save(sub);
    archive.write(name, sub);
  }
  torch::serialize::OutputArchive optimizer_archive;
  optimizer.save(optimizer_archive);
  archive.write("optimizer", optimizer_archive);
  archive.write("epoch", torch::tensor({int64_t{1}}));
  archive.write("best_abs_rel", torch::tensor({0.5}, torch::kFloat64));
  archive.save_to((fs::path(o.out_dir) / "checkpoint.pt").string());

  o.resume = true;
  o.epochs = 2;
  o.pose_learning_rate = 1e-3;  // two groups: not the checkpoint's one
  ExpectErrorNaming([&] { TrainDepth(o, log, false); }, "pose_learning_rate");
  o.pose_learning_rate = 0;
  const DepthTrainingResult resumed = TrainDepth(o, log, false);
  ASSERT_EQ(resumed.epochs.size(), 1u);
  EXPECT_EQ(resumed.epochs[0].epoch, 2);
  EXPECT_TRUE(std::isfinite(resumed.epochs[0].train_loss));
}

// The parameters and buffers of two modules, compared exactly.
void ExpectSameWeights(const torch::nn::Module& a, const torch::nn::Module& b,
                       const std::string& what) {
  const auto pa = a.named_parameters(), pb = b.named_parameters();
  for (const auto& p : pa) EXPECT_TRUE(at::equal(p.value(), pb[p.key()])) << what << " " << p.key();
  const auto ba = a.named_buffers(), bb = b.named_buffers();
  for (const auto& p : ba) EXPECT_TRUE(at::equal(p.value(), bb[p.key()])) << what << " " << p.key();
}

// A model of random weights drawn after torch::manual_seed(seed), saved in float32 Monodepth2
// files under the temporary folder `name`: what a fine-tuning test starts from (--init) and
// compares its weights with.
struct SavedWeights {
  Monodepth2Model model;
  fs::path dir;
};
SavedWeights SeededWeights(uint64_t seed, const std::string& name) {
  torch::manual_seed(seed);
  SavedWeights saved{Monodepth2Model(), TempDir(name)};
  SaveMonodepth2(saved.model, saved.dir.string(), 96, 64, /*half=*/false);
  return saved;
}

// Fine-tuning starts from the given Monodepth2 files: with the depth networks frozen, the
// weights written after an epoch are the init's, bit for bit, while the pose network moved.
TEST(TrainDepth, InitStartsFromMonodepth2WeightsAndFreezeKeepsTheirDepth) {
  const SavedWeights init = SeededWeights(11, "init_weights");
  DepthTrainingOptions o = TinyOptions("init");
  o.init_dir = init.dir.string();
  o.freeze_depth = true;
  o.epochs = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  EXPECT_TRUE(r.pose_initialised);
  Monodepth2Model last;
  LoadMonodepth2(last, (fs::path(o.out_dir) / "last").string());
  ExpectSameWeights(*init.model.encoder, *last.encoder, "encoder");
  ExpectSameWeights(*init.model.depth, *last.depth, "depth");
  EXPECT_FALSE(at::equal(init.model.pose->named_parameters()["net.3.weight"],
                         last.pose->named_parameters()["net.3.weight"]));
  // Its checkpoint resumes only as it was trained: the optimiser holds the pose network alone.
  DepthTrainingOptions resumed = o;
  resumed.epochs = 2;
  resumed.resume = true;
  resumed.freeze_depth = false;
  ExpectErrorNaming([&] { TrainDepth(resumed, log, false); },
                    "was trained with the depth networks frozen");
  // Epoch 0 is the init's validation: the same as a run that starts from it unfrozen.
  DepthTrainingOptions unfrozen = TinyOptions("init_unfrozen");
  unfrozen.init_dir = init.dir.string();
  unfrozen.epochs = 1;
  const DepthTrainingResult u = TrainDepth(unfrozen, log, false);
  EXPECT_DOUBLE_EQ(u.epochs[0].val_abs_rel, r.epochs[0].val_abs_rel);
  EXPECT_DOUBLE_EQ(u.epochs[0].val_photometric, r.epochs[0].val_photometric);
  EXPECT_GT(r.epochs[0].val_targets, 0);
}

// A fine-tuning (init_dir) keeps the batch norm statistics it started from unless asked to
// train them: a step in train mode moves every running mean, a frozen one moves none, and a
// resume treats them as the run did (auto) or is refused (the other mode).
TEST(TrainDepth, AFineTuningKeepsItsBatchNormStatisticsUnlessAskedToTrainThem) {
  const SavedWeights init = SeededWeights(15, "bn_init");
  const std::string running_mean = "encoder.layer1.0.bn1.running_mean";
  DepthTrainingOptions o = SupervisedOptions("bn_frozen", 1);
  o.init_dir = init.dir.string();
  o.photometric_weight = 0;
  o.supervised_weight = 1;
  o.learning_rate = 1e-12;  // the weights all but still: what moves is the statistics
  ASSERT_EQ(o.batch_norm, BatchNormMode::kAuto);
  std::ostringstream log;
  TrainDepth(o, log, false);
  EXPECT_NE(log.str().find("batch norm statistics frozen"), std::string::npos) << log.str();
  Monodepth2Model frozen;
  LoadMonodepth2(frozen, (fs::path(o.out_dir) / "last").string());
  const auto init_buffers = init.model.encoder->named_buffers();
  for (const auto& b : frozen.encoder->named_buffers()) {
    if (b.key().find("running_") == std::string::npos) continue;
    EXPECT_TRUE(at::equal(b.value(), init_buffers[b.key()])) << b.key();
  }
  DepthTrainingOptions trained = o;
  trained.out_dir = TempDir("bn_trained").string();
  trained.batch_norm = BatchNormMode::kTrain;
  TrainDepth(trained, log, false);
  Monodepth2Model moved;
  LoadMonodepth2(moved, (fs::path(trained.out_dir) / "last").string());
  EXPECT_GT((moved.encoder->named_buffers()[running_mean] - init_buffers[running_mean])
                .abs()
                .max()
                .item<double>(),
            1e-4);
  DepthTrainingOptions resumed = trained;
  resumed.epochs = 2;
  resumed.resume = true;
  resumed.batch_norm = BatchNormMode::kFrozen;  // not how it was trained
  ExpectErrorNaming([&] { TrainDepth(resumed, log, false); },
                    "was trained with its batch norm statistics trained");
  resumed.batch_norm = BatchNormMode::kAuto;  // frozen with init_dir, but auto follows the run
  std::ostringstream resumed_log;
  TrainDepth(resumed, resumed_log, false);
  EXPECT_NE(resumed_log.str().find("batch norm statistics updated"), std::string::npos)
      << resumed_log.str();
  for (BatchNormMode m : {BatchNormMode::kAuto, BatchNormMode::kTrain, BatchNormMode::kFrozen})
    EXPECT_EQ(ParseBatchNormMode(ToString(m)), m);
  ExpectErrorNaming<OptionError>([&] { ParseBatchNormMode("fixed"); },
                                 "DepthTrainingOptions.batch_norm");
}

// Without the photometric term (a supervised fine-tuning on rendered depth) the pose network is
// not run: its weights come out as they went in, while the depth learns from the SILog term.
TEST(TrainDepth, ASupervisedFineTuningLeavesThePoseNetworkAlone) {
  const SavedWeights init = SeededWeights(12, "supervised_init");
  DepthTrainingOptions o = SupervisedOptions("supervised_only", 3);
  o.init_dir = init.dir.string();
  o.photometric_weight = 0;
  o.supervised_weight = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_EQ(r.epochs.size(), 4u);
  EXPECT_EQ(r.epochs[1].train_photometric, 0);
  EXPECT_LT(r.epochs.back().train_loss, r.epochs[1].train_loss) << log.str();
  Monodepth2Model last;
  LoadMonodepth2(last, (fs::path(o.out_dir) / "last").string());
  ExpectSameWeights(*init.model.pose_encoder, *last.pose_encoder, "pose encoder");
  ExpectSameWeights(*init.model.pose, *last.pose, "pose");
  EXPECT_FALSE(at::equal(init.model.depth->named_parameters()["decoder.9.conv.conv.weight"],
                         last.depth->named_parameters()["decoder.9.conv.conv.weight"]));
}

// The largest change of any parameter between two modules.
double LargestChange(const torch::nn::Module& a, const torch::nn::Module& b) {
  double largest = 0;
  const auto pb = b.named_parameters();
  for (const auto& p : a.named_parameters())
    largest = std::max(largest, (p.value() - pb[p.key()]).abs().max().item<double>());
  return largest;
}

// With a pose rate of its own, the pose networks learn while the depth networks, at a rate a
// billion times smaller, stay where they started; a resume must keep the two rates apart.
TEST(TrainDepth, ThePoseNetworksLearnAtTheirOwnRate) {
  const SavedWeights init = SeededWeights(14, "pose_rate_init");
  DepthTrainingOptions o = TinyOptions("pose_rate");
  o.init_dir = init.dir.string();
  o.epochs = 1;
  o.learning_rate = 1e-12;
  o.pose_learning_rate = 1e-3;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  EXPECT_EQ(log.str().find("with no warm-up"), std::string::npos) << "a small rate needs none";
  ASSERT_EQ(r.epochs.size(), 2u);
  EXPECT_DOUBLE_EQ(r.epochs[1].learning_rate, 1e-12);
  EXPECT_DOUBLE_EQ(r.epochs[1].pose_learning_rate, 1e-3);
  Monodepth2Model last;
  LoadMonodepth2(last, (fs::path(o.out_dir) / "last").string());
  EXPECT_LT(LargestChange(*init.model.encoder, *last.encoder), 1e-9);
  EXPECT_LT(LargestChange(*init.model.depth, *last.depth), 1e-9);
  EXPECT_GT(LargestChange(*init.model.pose_encoder, *last.pose_encoder), 1e-4);
  EXPECT_GT(LargestChange(*init.model.pose, *last.pose), 1e-4);

  o.pose_learning_rate = 0;  // one rate for all: another optimiser layout
  o.epochs = 2;
  o.resume = true;
  ExpectErrorNaming([&] { TrainDepth(o, log, false); }, "pose_learning_rate");
}

// Weights whose pose decoder predicts no motion at all (its last layer zeroed).
fs::path NoMotionWeights(const std::string& name) {
  torch::manual_seed(13);
  Monodepth2Model init;
  {
    torch::NoGradGuard no_grad;
    for (auto& p : init.pose->named_parameters()) {
      if (p.key().rfind("net.3.", 0) == 0) p.value().zero_();
    }
  }
  const fs::path dir = TempDir(name);
  SaveMonodepth2(init, dir.string(), 96, 64, /*half=*/false);
  return dir;
}

// The mean distance (px) the true camera motion moves the pixels of validation target `frame`
// with ground truth, over its two neighbours: computed here from the dataset's files
// (camera.yaml, NNNNNN.depth.tiff, NNNNNN.json), as the renderer's truth has it.
double TrueFlowOfTarget(const TrainingSequence& sequence, int frame) {
  const Eigen::Matrix3d K = LoadCamera(sequence.camera_source).K();
  const cv::Mat depth = ReadTrainingDepth(sequence, frame);
  const Eigen::Matrix4d world_from_target = ReadTrainingPose(sequence, frame).value();
  double mean = 0;
  for (int source : {frame - 1, frame + 1}) {
    const Eigen::Matrix4d source_from_target =
        ReadTrainingPose(sequence, source).value().inverse() * world_from_target;
    double sum = 0;
    int n = 0;
    for (int v = 0; v < depth.rows; ++v) {
      for (int u = 0; u < depth.cols; ++u) {
        const double z = depth.at<float>(v, u);
        if (!(z > 0 && z <= 150)) continue;
        const Eigen::Vector3d p = z * K.inverse() * Eigen::Vector3d(u, v, 1);
        const Eigen::Vector3d q = K * (source_from_target * p.homogeneous()).head<3>();
        sum += (q.hnormalized() - Eigen::Vector2d(u, v)).norm();
        ++n;
      }
    }
    mean += sum / n / 2;
  }
  return mean;
}

// The validation's pose error, for a pose network that predicts no motion, is the distance the
// true motion moves the pixels, and that distance is the renderer's (its files read here).
TEST(TrainDepth, ThePoseErrorOfNoMotionIsTheTrueFlow) {
  DepthTrainingOptions o = TinyOptions("pose_no_motion");
  o.init_dir = NoMotionWeights("pose_no_motion_init").string();
  o.freeze_depth = true;
  o.epochs = 1;
  std::ostringstream log;
  const DepthEpochLog start = TrainDepth(o, log, false).epochs.front();
  ASSERT_EQ(start.val_pose_targets, 3) << log.str();  // frames 1..3 of the validation sequence
  EXPECT_NEAR(start.val_pose_flow_error_px, start.val_true_flow_px, 1e-4);
  const auto sequences = ListTrainingSequences(o.data_dir, TrainingLayout::kSynth);
  const TrainingSplit split =
      SplitTrainingFrames(o.data_dir, TrainingLayout::kSynth, sequences, {});
  double expected = 0;
  for (const FrameRef& t : split.val_targets)
    expected += TrueFlowOfTarget(sequences[t.sequence], t.frame) / split.val_targets.size();
  EXPECT_GT(expected, 0.1);
  EXPECT_NEAR(start.val_true_flow_px, expected, 1e-4 * expected);
  // The rendered validation frames have labels: the shaft's bias against the tissue is measured
  // (its value is ShaftToTissueLogBias's, tested in metrics/) and logged.
  EXPECT_GT(start.val_shaft_frames, 0) << log.str();
  EXPECT_LE(start.val_shaft_frames, start.val_frames);
  EXPECT_TRUE(std::isfinite(start.val_shaft_bias));
  EXPECT_GE(start.val_shaft_abs_bias, std::abs(start.val_shaft_bias) * 0.5);
  EXPECT_NE(log.str().find("shaft against tissue"), std::string::npos) << log.str();
  std::ifstream csv(fs::path(o.out_dir) / "log.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",val_shaft_bias,val_shaft_frames"), std::string::npos) << header;
}

// A tiny rendered dataset whose camera moves four times faster than synth's default (the
// default moves the pixels of 96x64 frames by 0.3 px a frame: too little to learn from in a few
// steps): 5 sequences of 6 frames, 3 of them for training.
const std::string& FastCameraDataset() {
  static const std::string dir = [] {
    SynthDatasetOptions o;
    o.out_dir = TempDir("fast_camera").string();
    o.sequences = 5;
    o.frames = 6;
    o.sequence.width = 96;
    o.sequence.height = 64;
    o.sequence.min_instruments = o.sequence.max_instruments = 1;
    o.sequence.distortion = SynthDistortion::kNone;
    o.sequence.camera_speed = 4;
    WriteSynthDataset(o);
    return o.out_dir;
  }();
  return dir;
}

// The true-pose term is learnt (three samples, 10 steps: 0.57 of its first epoch's value when
// measured; a term that is not learnt stays near 1, as it did under a photometric loss of equal
// weight), the depth frozen; "best" follows the pose's flow error, since the depth metrics
// cannot change: validating best/ again gives the smallest error of the run. (That flips mirror
// the motion: the Losses test.)
TEST(TrainDepth, TheTruePoseTermIsLearnt) {
  DepthTrainingOptions o = TinyOptions("pose_term");
  o.data_dir = FastCameraDataset();
  o.init_dir = NoMotionWeights("pose_term_init").string();
  o.freeze_depth = true;
  o.pose_supervised_weight = 100;  // over the photometric loss of a random depth
  o.learning_rate = 6e-4;
  o.max_samples = 3;
  o.augment = false;
  o.epochs = 10;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_EQ(r.epochs.size(), 11u);
  ASSERT_GT(r.epochs[0].val_true_flow_px, 0.8) << log.str();
  EXPECT_GT(r.epochs[1].train_pose, 0);
  EXPECT_LT(r.epochs.back().train_pose, 0.75 * r.epochs[1].train_pose)
      << log.str();  // 0.57 measured
  double best = std::numeric_limits<double>::infinity();
  for (const DepthEpochLog& e : r.epochs) {
    EXPECT_DOUBLE_EQ(e.val_abs_rel, r.epochs[0].val_abs_rel);  // the depth is frozen
    best = std::min(best, e.val_pose_flow_error_px);
  }
  DepthTrainingOptions check = TinyOptions("pose_term_check");
  check.data_dir = o.data_dir;
  check.init_dir = r.best_weights;
  check.freeze_depth = true;
  check.epochs = 1;
  const DepthTrainingResult again = TrainDepth(check, log, false);
  EXPECT_NEAR(again.epochs.front().val_pose_flow_error_px, best, 0.02 * best + 1e-3);
}

// Monodepth2's multi-image initialisation: the pose encoder sees the pair (x, x) as the depth
// encoder sees x.
TEST(Monodepth2Model, ThePoseEncoderFromTheDepthEncoderSeesAPairOfOneImageAsIt) {
  torch::manual_seed(12);
  Monodepth2Model m;
  m.Train(false);
  InitialisePoseEncoderFromDepthEncoder(m);
  const at::Tensor x = at::rand({1, 3, 64, 96});
  torch::NoGradGuard no_grad;
  const std::vector<at::Tensor> single = m.encoder->forward(x);
  const std::vector<at::Tensor> pair = m.pose_encoder->forward(at::cat({x, x}, 1));
  for (int i = 0; i < 5; ++i)
    EXPECT_LT((single[i] - pair[i]).abs().max().item<double>(), 1e-4) << "feature " << i;
  EXPECT_TRUE(at::equal(m.encoder->named_parameters()["encoder.layer3.1.conv2.weight"],
                        m.pose_encoder->named_parameters()["encoder.layer3.1.conv2.weight"]));
}

// A depth-only model (as models/monodepth2_synth) starts the pose encoder from its depth encoder;
// half a pose network is refused, naming the missing file.
TEST(TrainDepth, DepthOnlyWeightsStartThePoseNetworkFromRandomWeights) {
  Monodepth2Model init;
  const fs::path init_dir = TempDir("depth_only");
  SaveMonodepth2(init, init_dir.string(), 96, 64, /*half=*/true);
  fs::remove(init_dir / "pose.pth");
  Monodepth2Model m;
  ExpectErrorNaming([&] { LoadMonodepth2(m, init_dir.string(), PoseFiles::kIfPresent); },
                    "pose.pth: is missing");
  fs::remove(init_dir / "pose_encoder.pth");
  EXPECT_FALSE(LoadMonodepth2(m, init_dir.string(), PoseFiles::kIfPresent));
  DepthTrainingOptions o = TinyOptions("depth_only_run");
  o.init_dir = init_dir.string();
  o.epochs = 1;
  std::ostringstream log;
  EXPECT_FALSE(TrainDepth(o, log, false).pose_initialised);
  EXPECT_NE(log.str().find("the pose encoder from the depth encoder"), std::string::npos);
  // The untrained pose's warning gives the advice that was measured to hold.
  EXPECT_NE(log.str().find("the pose network is untrained and will not learn the motion"),
            std::string::npos)
      << log.str();
  EXPECT_NE(log.str().find("(--lr 1e-5 --pose-lr 1e-4)"), std::string::npos) << log.str();
  // Monodepth2's rate from scratch, 1e-4, with no warm-up: the rate warning, naming the epoch.
  EXPECT_NE(log.str().find("--warmup-steps 3 (one epoch)"), std::string::npos) << log.str();
}

// TinyOptions on `data` in the video layout, with `sequence`'s calibration and no held-out tail.
DepthTrainingOptions VideoLayoutOptions(const std::string& out, const fs::path& data,
                                        const fs::path& sequence) {
  DepthTrainingOptions o = TinyOptions(out);
  o.data_dir = data.string();
  o.layout = TrainingLayout::kVideo;
  o.calibration = (sequence / "camera.yaml").string();
  o.split.val_fraction = 0;
  return o;
}

// The tiny dataset's seq_002 (its calibration: TinySequence()) as a folder of frames in the
// video layout: <name>/clip/NNNNNN.png, frame i being seq_002's frame source[i].
fs::path TinySequence() { return fs::path(TinyDataset()) / "seq_002"; }
fs::path FrameFolderOf(const std::string& name, const std::vector<int>& source) {
  const fs::path data = TempDir(name);
  fs::create_directories(data / "clip");
  for (size_t i = 0; i < source.size(); ++i) {
    fs::copy_file(TinySequence() / (FrameStem(source[i]) + ".png"),
                  data / "clip" / (FrameStem(i) + ".png"));
  }
  return data;
}

// A folder of frames (the video layout) in which the camera stops: the samples whose two
// neighbours are the same image are skipped, and a sequence that never moves is refused.
TEST(TrainDepth, StaticSamplesAreSkippedByTheirOpticalFlow) {
  const fs::path seq = TinySequence();
  // Frames A A A B C D: targets 1 (A | A A) static; 2 (A | A B), 3, 4 moving.
  const std::vector<int> source = {0, 0, 0, 1, 2, 3};
  const fs::path data = FrameFolderOf("static_data", source);
  DepthTrainingOptions o = VideoLayoutOptions("static_run", data, seq);
  o.epochs = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  EXPECT_EQ(r.static_train_samples, 1);
  EXPECT_EQ(r.train_samples, 3);
  std::ifstream csv(fs::path(o.out_dir) / "motion.csv");
  std::string header, first;
  std::getline(csv, header);
  std::getline(csv, first);
  EXPECT_EQ(first.substr(0, 13), "train,clip,1,") << first;
  EXPECT_EQ(first.back(), '0') << first;

  for (size_t i = 0; i < source.size(); ++i) {
    fs::copy_file(seq / "000000.png", data / "clip" / (FrameStem(i) + ".png"),
                  fs::copy_options::overwrite_existing);
  }
  o.out_dir = TempDir("static_refused").string();
  ExpectErrorNaming([&] { TrainDepth(o, log, false); }, "4 of them static");
}

// A video whose container declares more frames than it holds (cut short): what needs the missing
// frames is left out, with a warning, instead of the run failing.
TEST(TrainDepth, AVideoCutShortLeavesOutWhatNeedsItsMissingFrames) {
  const fs::path seq = fs::path(TinyDataset()) / "seq_002";
  const fs::path data = TempDir("cut_video");
  const fs::path video = data / "clip.avi";
  {
    cv::VideoWriter writer(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 25,
                           cv::Size(96, 64));
    if (!writer.isOpened()) GTEST_SKIP() << "this OpenCV cannot write MJPG";
    for (int f : {0, 1, 2, 3, 4, 3, 2, 1, 0, 1})
      writer.write(cv::imread((seq / (FrameStem(f) + ".png")).string()));
  }
  fs::resize_file(video, fs::file_size(video) * 6 / 10);  // the index is lost; 10 are declared
  DepthTrainingOptions o = VideoLayoutOptions("cut_video_run", data, seq);
  o.min_flow_percent = 0;
  o.epochs = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  EXPECT_NE(log.str().find("ends at frame"), std::string::npos) << log.str();
  EXPECT_GT(r.train_samples, 0);
  EXPECT_LT(r.train_samples, 8);  // targets 1..8 declared
}

// The scale-invariant log distance (SILog) between two models' depth maps, both in eval mode,
// averaged over the tiny dataset's frames: how far a fine-tuning moved the map's shape.
double ShapeDistance(Monodepth2Model& a, Monodepth2Model& b) {
  a.Train(false);
  b.Train(false);
  const at::NoGradGuard no_grad;
  const auto log_depth = [&](Monodepth2Model& m, const at::Tensor& x) {
    return -at::log(0.01 + 9.99 * m.depth->forward(m.encoder->forward(x))[0]);
  };
  double sum = 0;
  int frames = 0;
  for (const auto& sequence : fs::directory_iterator(TinyDataset())) {
    for (int f = 0; fs::exists(sequence.path() / (FrameStem(f) + ".png")); ++f) {
      const cv::Mat bgr = cv::imread((sequence.path() / (FrameStem(f) + ".png")).string());
      const at::Tensor x = RgbTensorFromBgr(bgr).unsqueeze(0);
      const at::Tensor d = log_depth(a, x) - log_depth(b, x);
      sum += at::sqrt((d - d.mean()).pow(2).mean()).item<double>();
      ++frames;
    }
  }
  EXPECT_GT(frames, 0);
  return sum / std::max(frames, 1);
}

// The anchor term ties the depth to its starting weights': at a depth rate too small to move
// anything it is SILog's floor (its networks are init's, batch norm as the frozen one's); at a
// rate that moves the depth, the anchored run ends nearer its start than the free one.
TEST(TrainDepth, TheAnchorHoldsTheDepthNearItsStart) {
  const SavedWeights init = SeededWeights(16, "anchor_init");
  DepthTrainingOptions still = TinyOptions("anchor_still");
  still.init_dir = init.dir.string();
  still.epochs = 1;
  still.augment = false;  // the student sees what the anchor sees
  still.learning_rate = 1e-12;
  still.pose_learning_rate = 1e-3;
  still.anchor_weight = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(still, log, false);
  EXPECT_NE(log.str().find("anchored to " + init.dir.string()), std::string::npos) << log.str();
  ASSERT_EQ(r.epochs.size(), 2u);
  EXPECT_NEAR(r.epochs[1].train_anchor, 1e-4, 1e-5);  // sqrt of SILog's 1e-8
  std::ifstream csv(fs::path(still.out_dir) / "log.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find(",train_anchor"), std::string::npos) << header;

  const auto drift = [&](const std::string& name, double anchor_weight) {
    DepthTrainingOptions o = TinyOptions(name);
    o.init_dir = init.dir.string();
    o.epochs = 3;
    o.augment = false;
    o.learning_rate = 3e-4;  // Adam's steps are about the rate whatever the gradient: at 1e-3
                             // the first few carry the depth off before the anchor can act
    o.anchor_weight = anchor_weight;
    TrainDepth(o, log, false);
    Monodepth2Model last;
    LoadMonodepth2(last, (fs::path(o.out_dir) / "last").string());
    Monodepth2Model start;
    LoadMonodepth2(start, init.dir.string());
    return ShapeDistance(last, start);
  };
  const double free = drift("anchor_free", 0), anchored = drift("anchor_held", 10);
  EXPECT_GT(free, 1e-3) << "the rate must move the depth for the test to mean anything";
  EXPECT_LT(anchored, 0.5 * free) << log.str();
}

// An anchored run resumed at an epoch boundary continues exactly: the anchor's networks are read
// again from init_dir, as the run began with them; its checkpoint refuses other anchors.
TEST(TrainDepth, AnAnchoredRunResumesExactly) {
  const SavedWeights init = SeededWeights(17, "anchor_resume_init");
  DepthTrainingOptions whole = TinyOptions("anchor_whole");
  whole.init_dir = init.dir.string();
  whole.anchor_weight = 1;
  whole.learning_rate = 3e-4;
  whole.epochs = 2;
  std::ostringstream log;
  const DepthTrainingResult uninterrupted = TrainDepth(whole, log, false);
  DepthTrainingOptions part = whole;
  part.out_dir = TempDir("anchor_part").string();
  part.epochs = 1;
  const DepthTrainingResult first = TrainDepth(part, log, false);
  part.epochs = 2;
  part.resume = true;
  const DepthTrainingResult second = TrainDepth(part, log, false);
  ExpectResumedAsUninterrupted(first, second, uninterrupted);
  ASSERT_EQ(second.epochs.size(), 1u);
  EXPECT_DOUBLE_EQ(second.epochs[0].train_anchor, uninterrupted.epochs[2].train_anchor);
  EXPECT_GT(second.epochs[0].train_anchor, 2e-4) << "the depth moved off its start";
  // Resumed anchored to other weights, or not anchored, it is refused by its checkpoint.
  part.epochs = 3;
  part.init_dir = SeededWeights(18, "anchor_resume_other").dir.string();
  ExpectErrorNaming([&] { TrainDepth(part, log, false); }, "was anchored to other weights");
  part.anchor_weight = 0;
  ExpectErrorNaming([&] { TrainDepth(part, log, false); }, "was trained with the anchor term");
}

// A fine-tuning on video (no ground truth) says what its best/ is chosen by, and which weights
// to prefer; with ground truth in the validation it does not.
TEST(TrainDepth, AFineTuningWithoutGroundTruthSaysWhatItsBestIs) {
  // The camera there and back.
  const fs::path data = FrameFolderOf("no_truth_data", {0, 1, 2, 3, 4, 3, 2, 1, 0});
  const SavedWeights init = SeededWeights(13, "no_truth_init");
  DepthTrainingOptions o = VideoLayoutOptions("no_truth_run", data, TinySequence());
  o.split.val_fraction = 0.34;  // the last 3 frames: one validation target
  o.min_flow_percent = 0;
  o.init_dir = init.dir.string();
  o.learning_rate = 1e-5;
  o.epochs = 1;
  std::ostringstream log;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_GT(r.val_targets, 0);
  EXPECT_EQ(r.val_frames, 0);
  EXPECT_NE(log.str().find("without ground truth, best/ keeps the epoch of the lowest held-out "
                           "photometric error"),
            std::string::npos)
      << log.str();
  DepthTrainingOptions with_truth = TinyOptions("truth_run");
  with_truth.init_dir = init.dir.string();
  with_truth.learning_rate = 1e-5;
  with_truth.epochs = 1;
  std::ostringstream truth_log;
  TrainDepth(with_truth, truth_log, false);
  EXPECT_EQ(truth_log.str().find("without ground truth"), std::string::npos) << truth_log.str();
}

// Each real layout's frames reach the training: SCARED's video (left halves), Hamlyn's
// rectified folder. Self-supervised only: their ground truth is refused for supervision.
TEST(TrainDepth, TrainsOnEachRealLayout) {
  namespace fx = dataset_fixtures;
  const fs::path scared = fx::MakeScared(/*with_video=*/true);
  if (scared.empty()) GTEST_SKIP() << "this OpenCV cannot write mp4v";
  const fs::path hamlyn = fx::MakeHamlyn("image01", "depth01", false);
  for (const auto& [dir, layout] :
       {std::pair<fs::path, TrainingLayout>{scared, TrainingLayout::kScared},
        {hamlyn, TrainingLayout::kHamlyn}}) {
    DepthTrainingOptions o = TinyOptions("layout_" + ToString(layout));
    o.data_dir = dir.string();
    o.layout = layout;
    o.size = cv::Size(64, 64);
    o.split.val_fraction = 0;
    o.min_flow_percent = 0;  // random fixture images: their flow means nothing
    o.epochs = 1;
    std::ostringstream log;
    const DepthTrainingResult r = TrainDepth(o, log, false);
    EXPECT_EQ(r.train_samples, 1) << ToString(layout);  // 3 frames: target 1
    ASSERT_EQ(r.epochs.size(), 2u);
    EXPECT_TRUE(std::isfinite(r.epochs[1].train_loss));
    EXPECT_EQ(r.epochs[0].val_shaft_frames, 0) << ToString(layout);  // no labels: no shaft bias
    o.supervised_weight = 1;
    EXPECT_THROW(o.Check(), InputError) << ToString(layout);
    o.supervised_weight = 0;
    o.pose_supervised_weight = 1;  // only synth's frames carry true poses
    EXPECT_THROW(o.Check(), InputError) << ToString(layout);
  }
}

TEST(TrainDepth, BadOptionsNameTheOption) {
  DepthTrainingOptions o;
  o.data_dir = "x";
  o.out_dir = "y";
  o.size = cv::Size(100, 64);
  EXPECT_THROW(o.Check(), InputError);
  o.size = cv::Size(96, 32);  // too small for the decoder at 1/32
  EXPECT_THROW(o.Check(), InputError);
  o.size = cv::Size(96, 64);
  o.min_depth = 0;
  EXPECT_THROW(o.Check(), InputError);
  o.min_depth = 0.1;
  o.device = "toaster";
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "DepthTrainingOptions.device");
  o.device = "cuda:99";  // no machine has 100 GPUs; a CPU-only LibTorch has none
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "DepthTrainingOptions.device");
  o.device = "cpu";
  EXPECT_NO_THROW(o.Check());
  o.anchor_weight = 1;  // anchored to nothing
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "DepthTrainingOptions.anchor_weight");
  o.init_dir = "weights";
  o.freeze_depth = true;
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "DepthTrainingOptions.anchor_weight");
  o.freeze_depth = false;
  EXPECT_NO_THROW(o.Check());
  o.anchor_weight = 0;
  o.init_dir.clear();
  o.resume = true;
  o.out_dir = TempDir("nothing").string();
  o.data_dir = TinyDataset();
  std::ostringstream log;
  EXPECT_THROW(TrainDepth(o, log, false), InputError);  // nothing to resume from
}

// Every floating-point parameter and buffer of the four networks (the batch norm running
// statistics given values of their own, so that they are blended too) and, separately, the
// integer buffers, by network and name.
std::map<std::string, at::Tensor> AllTensors(const Monodepth2Model& m) {
  std::map<std::string, at::Tensor> all;
  const std::vector<std::pair<std::string, const torch::nn::Module*>> networks = {
      {"encoder", m.encoder.get()},
      {"depth", m.depth.get()},
      {"pose_encoder", m.pose_encoder.get()},
      {"pose", m.pose.get()}};
  for (const auto& [network, module] : networks) {
    for (const auto& p : module->named_parameters()) all[network + "/" + p.key()] = p.value();
    for (const auto& b : module->named_buffers()) all[network + "/" + b.key()] = b.value();
  }
  return all;
}

// A model with random weights and running statistics, and `batches` in num_batches_tracked.
void RandomiseBuffers(Monodepth2Model& m, int64_t batches) {
  torch::NoGradGuard no_grad;
  for (auto& [name, t] : AllTensors(m)) {
    if (name.find("running_") == std::string::npos) {
      if (!t.is_floating_point()) t.fill_(batches);
      continue;
    }
    t.copy_(at::rand_like(t) + 0.5);  // a positive variance as well as a mean
  }
}

TEST(BlendMonodepth2, IsTheInterpolationOfEveryTensorAndEndsAtEachModel) {
  torch::manual_seed(11);
  Monodepth2Model a, b;
  RandomiseBuffers(a, 3);
  RandomiseBuffers(b, 7);
  const fs::path dir_a = TempDir("blend_a"), dir_b = TempDir("blend_b");
  SaveMonodepth2(a, dir_a.string(), 96, 64, /*half=*/false);
  SaveMonodepth2(b, dir_b.string(), 96, 64, /*half=*/false);
  const std::map<std::string, at::Tensor> ta = AllTensors(a), tb = AllTensors(b);
  fs::path quarter;
  for (const double weight : {0.0, 0.25, 1.0}) {
    const fs::path out = TempDir("blend_out_" + std::to_string(weight));
    if (weight == 0.25) quarter = out;
    const Monodepth2Blend r =
        BlendMonodepth2(dir_a.string(), dir_b.string(), weight, out.string(), /*half=*/false);
    EXPECT_EQ(r.pose, BlendedPose::kInterpolated);
    EXPECT_EQ(r.width, 96);
    EXPECT_EQ(r.height, 64);
    Monodepth2Model c;
    ASSERT_TRUE(LoadMonodepth2(c, out.string()));
    int floating = 0;
    for (const auto& [name, got] : AllTensors(c)) {
      const at::Tensor &from = ta.at(name), &to = tb.at(name);
      if (!got.is_floating_point()) {
        EXPECT_TRUE(at::equal(got, to)) << name << " is not --to's";
        continue;
      }
      ++floating;
      if (weight == 0 || weight == 1) {
        EXPECT_TRUE(at::equal(got, weight == 0 ? from : to)) << name << " at " << weight;
        continue;
      }
      const at::Tensor expected = 0.75 * from + 0.25 * to;
      EXPECT_LT((got - expected).abs().max().item<double>(),
                1e-6 * (1 + expected.abs().max().item<double>()))
          << name;
      if (!at::allclose(from, to)) {  // batch norm's weights start at 1, its biases at 0
        EXPECT_FALSE(at::allclose(got, to)) << name << " was not blended";
      }
    }
    EXPECT_GT(floating, 200);
  }
  RelativeDepthOptions options;
  options.threads = 1;
  const Monodepth2Network net = Monodepth2Network::FromDirectory(quarter.string(), options);
  EXPECT_EQ(net.trained_width(), 96);  // the training size is carried over
}

// The shipped model has no pose network. Blended with its own fine-tuning, the blend keeps the
// pose network that fine-tuning trained (whichever side has it); two depth-only models give a
// depth-only blend, with no pose file of an earlier write left beside it (it would load with
// depth networks it does not belong to).
TEST(BlendMonodepth2, APoseNetworkOnOneSideIsCopiedAndNoneOnEitherLeavesNone) {
  torch::manual_seed(12);
  Monodepth2Model depth_only, with_pose;
  const fs::path dir_a = TempDir("blend_depth_only"), dir_b = TempDir("blend_with_pose"),
                 out = TempDir("blend_depth_only_out");
  SaveMonodepth2(depth_only, dir_a.string(), 96, 64, /*half=*/false, /*with_pose=*/false);
  EXPECT_FALSE(fs::exists(dir_a / "pose.pth") || fs::exists(dir_a / "pose_encoder.pth"));
  SaveMonodepth2(with_pose, dir_b.string(), 96, 64, /*half=*/false);
  const std::map<std::string, at::Tensor> expected = AllTensors(with_pose);
  for (const auto& [from, to, pose] : std::vector<std::tuple<fs::path, fs::path, BlendedPose>>{
           {dir_a, dir_b, BlendedPose::kToOnly}, {dir_b, dir_a, BlendedPose::kFromOnly}}) {
    EXPECT_EQ(BlendMonodepth2(from, to, 0.5, out, /*half=*/false).pose, pose) << ToString(pose);
    Monodepth2Model c;
    ASSERT_TRUE(LoadMonodepth2(c, out.string()));
    for (const auto& [name, got] : AllTensors(c)) {
      if (name.rfind("pose", 0) == 0) {
        EXPECT_TRUE(at::equal(got, expected.at(name))) << name;
      }
    }
  }
  const Monodepth2Blend r = BlendMonodepth2(dir_a, dir_a, 0.5, out, /*half=*/true);
  EXPECT_EQ(r.pose, BlendedPose::kNone);
  EXPECT_TRUE(fs::exists(out / "encoder.pth") && fs::exists(out / "depth.pth"));
  EXPECT_FALSE(fs::exists(out / "pose.pth") || fs::exists(out / "pose_encoder.pth"));
  Monodepth2Model c;
  EXPECT_FALSE(LoadMonodepth2(c, out.string(), PoseFiles::kIfPresent));
}

TEST(BlendMonodepth2, RefusesWhatCannotBeBlended) {
  Monodepth2Model m;
  const fs::path small = TempDir("blend_small"), large = TempDir("blend_large"),
                 out = TempDir("blend_refused");
  SaveMonodepth2(m, small.string(), 96, 64, /*half=*/true);
  SaveMonodepth2(m, large.string(), 320, 256, /*half=*/true);
  for (const double weight : {-0.1, 1.5, std::numeric_limits<double>::quiet_NaN()}) {
    ExpectErrorNaming([&] { BlendMonodepth2(small, small, weight, out, false); }, "weight");
  }
  ExpectErrorNaming([&] { BlendMonodepth2(small, large, 0.5, out, false); },
                    "records the training size 320x256, " + small.string() + " records 96x64");
  ExpectErrorNaming([&] { BlendMonodepth2(small, (small / "none").string(), 0.5, out, false); },
                    "weights folder not found");
  EXPECT_FALSE(fs::exists(out / "encoder.pth"));
}

// --epochs 0 scores the starting weights by the validation a training would, and writes
// nothing but the log: how a blend's weight is chosen.
TEST(TrainDepth, ZeroEpochsValidatesTheStartingWeightsOnly) {
  torch::manual_seed(13);
  Monodepth2Model m;
  const fs::path init = TempDir("validate_init");
  SaveMonodepth2(m, init.string(), 96, 64, /*half=*/true, /*with_pose=*/false);
  DepthTrainingOptions trained = TinyOptions("validate_trained");
  trained.init_dir = init.string();
  trained.epochs = 1;
  std::ostringstream log;
  const DepthTrainingResult one = TrainDepth(trained, log, false);
  DepthTrainingOptions o = TinyOptions("validate_only");
  o.init_dir = init.string();
  o.epochs = 0;
  const DepthTrainingResult r = TrainDepth(o, log, false);
  ASSERT_EQ(r.epochs.size(), 1u);
  EXPECT_EQ(r.epochs[0].epoch, 0);
  EXPECT_EQ(r.train_samples, 0);  // the training frames are not read
  EXPECT_GT(one.train_samples, 0);
  ASSERT_GT(r.val_frames, 0);
  EXPECT_EQ(r.epochs[0].val_abs_rel, one.epochs[0].val_abs_rel);
  EXPECT_EQ(r.epochs[0].val_photometric, one.epochs[0].val_photometric);
  EXPECT_NE(one.epochs[1].val_abs_rel, one.epochs[0].val_abs_rel);  // the training did train
  EXPECT_TRUE(r.best_weights.empty());
  EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / "log.csv"));
  for (const char* written : {"best", "last", "checkpoint.pt"}) {
    EXPECT_FALSE(fs::exists(fs::path(o.out_dir) / written)) << written;
  }
  // Nothing to validate (Hamlyn frames, none held out): refused, naming the dataset.
  DepthTrainingOptions none = o;
  none.data_dir = dataset_fixtures::MakeHamlyn("image01", "depth01", false).string();
  none.layout = TrainingLayout::kHamlyn;
  none.size = cv::Size(64, 64);
  none.split.val_fraction = 0;
  none.min_flow_percent = 0;
  ExpectErrorNaming([&] { TrainDepth(none, log, false); },
                    "with epochs 0 there is nothing to score");
  o.init_dir.clear();
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "DepthTrainingOptions.epochs");
}

}  // namespace
}  // namespace endoscale::train
