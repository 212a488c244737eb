#include "endoscale/run/run_pipeline.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>
#include <sstream>

#include "endoscale/core/calibration_io.h"
#include "endoscale/core/errors.h"
#include "endoscale/core/errors_for_tests.h"
#include "endoscale/metrics/depth_metrics.h"
#include "endoscale/run/frame_pipeline.h"
#include "endoscale/run/frame_step.h"
#include "endoscale/run/metric_depth.h"
#include "endoscale/synth/analytic_scene.h"

namespace endoscale {
namespace {

namespace fs = std::filesystem;
using testing::ExpectErrorNaming;

// A short "video" as an ordered folder: a tool moving slowly, withdrawn in frame 2; relative
// depth = 37 / z (+ shift) with 1 % noise: proportional in inverse depth, as a scale-consistent
// network gives (or, with a shift, an affine-invariant one).
struct Sequence {
  fs::path dir;
  std::vector<cv::Mat> depth_mm;
};

Sequence MakeSequence(const std::string& name, int frames, double shift = 0) {
  Sequence seq;
  seq.dir = fs::path(::testing::TempDir()) / name;
  fs::remove_all(seq.dir);
  fs::create_directories(seq.dir / "frames");
  fs::create_directories(seq.dir / "masks");
  fs::create_directories(seq.dir / "relative");
  const AnalyticScene base = RandomAnalyticScene({}, 1000003);
  SaveCamera(base.camera, (seq.dir / "camera.yaml").string());
  RenderOptions render;
  render.supersampling = 1;
  for (int i = 0; i < frames; ++i) {
    AnalyticScene scene = base;
    for (auto& tool : scene.instruments) tool.tip_cam += Eigen::Vector3d(0.4 * i, 0.2 * i, 0);
    if (i == 2) scene.instruments.clear();
    const RenderedFrame f = RenderAnalyticScene(scene, render);
    char stem[16];
    std::snprintf(stem, sizeof(stem), "%04d", i);
    cv::imwrite((seq.dir / "frames" / (std::string(stem) + ".png")).string(), f.image);
    cv::imwrite((seq.dir / "masks" / (std::string(stem) + ".png")).string(), f.labels);
    cv::Mat rel(f.depth_mm.size(), CV_32F);
    cv::RNG rng(100 + i);
    for (int k = 0; k < rel.rows * rel.cols; ++k) {
      rel.at<float>(k) =
          static_cast<float>((37.0 / f.depth_mm.at<float>(k) + shift) * (1 + rng.gaussian(0.01)));
    }
    cv::imwrite((seq.dir / "relative" / (std::string(stem) + ".tiff")).string(), rel);
    seq.depth_mm.push_back(f.depth_mm);
  }
  return seq;
}

RunOptions Options(const Sequence& seq, const std::string& out) {
  RunOptions o;
  o.input = (seq.dir / "frames").string();
  o.camera_path = (seq.dir / "camera.yaml").string();
  o.output_dir = (seq.dir / out).string();
  o.mask = (seq.dir / "masks").string();
  o.relative_depth = (seq.dir / "relative").string();
  o.relative_kind = RelativeDepthKind::kDisparity;
  o.verbosity = Verbosity::kQuiet;
  return o;
}

// Abs Rel of the depth run wrote for frame `index` ("%04d") under seq.dir / out, against the truth.
double AbsRelOfFrame(const Sequence& seq, const std::string& out, int index) {
  char stem[16];
  std::snprintf(stem, sizeof(stem), "%04d", index);
  const cv::Mat depth = cv::imread((seq.dir / out / (std::string(stem) + ".depth.tiff")).string(),
                                   cv::IMREAD_UNCHANGED);
  EXPECT_EQ(depth.type(), CV_32F) << stem;
  if (depth.type() != CV_32F) return 1e9;
  DepthMetricsOptions m;
  m.max_depth_mm = 1000;
  const auto metrics = ComputeDepthMetrics(
      std::vector<float>(depth.begin<float>(), depth.end<float>()),
      std::vector<float>(seq.depth_mm[index].begin<float>(), seq.depth_mm[index].end<float>()), m);
  EXPECT_TRUE(metrics) << stem;
  return metrics ? metrics->abs_rel : 1e9;
}

nlohmann::json Record(const fs::path& p) {
  std::ifstream in(p);
  nlohmann::json j = nlohmann::json::parse(in);
  j.erase("timings_ms");
  return j;
}

std::string Bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// auto follows the CPU under the proportional model and is fp32 under the affine one; a
// precision the user names is kept whatever the model.
TEST(ResolvePrecision, AutoIsFp32UnderTheAffineModelAndANamedPrecisionStays) {
  RunOptions o;
  const InferencePrecision cpu_auto = ParseInferencePrecision("auto", "--precision", "cpu");
  EXPECT_EQ(ResolvePrecision("auto", "--precision", o), cpu_auto);
  o.model.device = "cuda";
  EXPECT_EQ(ResolvePrecision("auto", "--precision", o), InferencePrecision::kFloat32);
  o.model.device = "cpu";
  o.frame.fit.model = ScaleModel::kAffine;
  EXPECT_EQ(ResolvePrecision("auto", "--precision", o), InferencePrecision::kFloat32);
  EXPECT_EQ(ResolvePrecision("bf16", "--precision", o), InferencePrecision::kBFloat16);
  EXPECT_EQ(ResolvePrecision("int8", "--precision", o), InferencePrecision::kInt8);
  try {
    ResolvePrecision("fp16", "--precision", o);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--precision"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("fp16"), std::string::npos) << e.what();
  }
}

TEST(RunPipeline, MetricDepthOverASequenceWithACarriedScale) {
  const Sequence seq = MakeSequence("run_sequence", 5);
  std::ostringstream log;
  const RunSummary s = RunPipeline(Options(seq, "out"), log);
  ASSERT_EQ(s.rows.size(), 5u);
  EXPECT_EQ(s.frames_with_scale, 4);
  EXPECT_EQ(s.frames_carried, 1);
  EXPECT_EQ(s.rows[2].scale_source, ScaleSource::kCarried);
  for (int i = 0; i < 5; ++i) {
    SCOPED_TRACE(i);
    const fs::path base = seq.dir / "out" / s.rows[i].frame;
    EXPECT_LE(AbsRelOfFrame(seq, "out", i), 0.03);
    EXPECT_TRUE(fs::exists(base.string() + ".depth.png"));
    EXPECT_TRUE(fs::exists(base.string() + ".overlay.png"));
    const nlohmann::json record = Record(base.string() + ".json");
    EXPECT_EQ(record["depth_unit"], "mm");
    // The record's depth statistics are those of the scene (3 % scale error allowed).
    const cv::Mat& truth = seq.depth_mm[i];
    std::vector<float> known(truth.begin<float>(), truth.end<float>());
    std::nth_element(known.begin(), known.begin() + known.size() / 2, known.end());
    EXPECT_NEAR(record["depth_mm"]["median"].get<double>() / known[known.size() / 2], 1, 0.03);
    EXPECT_LE(record["depth_mm"]["p10"], record["depth_mm"]["median"]);
    EXPECT_LE(record["depth_mm"]["median"], record["depth_mm"]["p90"]);
    EXPECT_NEAR(s.rows[i].median_depth_mm, record["depth_mm"]["median"].get<double>(), 1e-9);
  }
  EXPECT_TRUE(fs::exists(seq.dir / "out" / "summary.json"));
  EXPECT_TRUE(fs::exists(seq.dir / "out" / "summary.csv"));
  // The record says which model made the scale, how sure it is and from what.
  const nlohmann::json scale = Record(seq.dir / "out" / "0000.json")["scale"];
  EXPECT_EQ(scale["model"], "scale");
  EXPECT_EQ(scale["gamma"], 0.0);
  // The fit's own spread is small; the reported one adds the map's error (map_log_std).
  const double map_log_std = ScaleTrackerOptions{}.map_log_std;
  EXPECT_GT(scale["frame_fit"]["log_std"].get<double>(), 0);
  EXPECT_LT(scale["frame_fit"]["log_std"].get<double>(), 0.05);
  EXPECT_GT(scale["log_std"].get<double>(), map_log_std);
  EXPECT_LT(scale["log_std"].get<double>(), std::hypot(0.05, map_log_std));
  EXPECT_EQ(scale["instruments"], 1);
  EXPECT_GT(scale["frame_fit"]["groups"].get<int>(), 1);
  // The carried frame's uncertainty has grown.
  const double carried = Record(seq.dir / "out" / "0002.json")["scale"]["log_std"];
  const double before = Record(seq.dir / "out" / "0001.json")["scale"]["log_std"];
  EXPECT_GT(carried, before);
  std::ifstream csv(seq.dir / "out" / "summary.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_NE(header.find("scale_model,eta,gamma,scale_log_std,samples,scale_instruments"),
            std::string::npos)
      << header;
}

// The record without what differs between a run over files and frames handed in: the
// timings, and the settings (which name the run's files).
nlohmann::json Comparable(nlohmann::json record) {
  record.erase("timings_ms");
  record.erase("settings");
  return record;
}

// The same frames handed to a FramePipeline one by one give run's maps, bit for bit, and its
// records; a refused frame leaves the scale filter as it was, and Reset starts afresh.
TEST(FramePipeline, GivesRunsDepthAndRecordsFrameByFrame) {
  const Sequence seq = MakeSequence("frame_pipeline", 4);
  std::ostringstream log;
  const RunSummary s = RunPipeline(Options(seq, "run"), log);
  ASSERT_EQ(s.rows.size(), 4u);
  ASSERT_EQ(s.rows[2].scale_source, ScaleSource::kCarried);

  RunOptions o = Options(seq, "unused");
  FramePipeline pipeline(o, LoadCamera(o.camera_path));
  const auto process = [&](int i) {
    char stem[16];
    std::snprintf(stem, sizeof(stem), "%04d", i);
    const std::string frame = (seq.dir / "frames" / (std::string(stem) + ".png")).string();
    FrameGivenInputs given;
    given.mask = cv::imread((seq.dir / "masks" / (std::string(stem) + ".png")).string(),
                            cv::IMREAD_UNCHANGED);
    given.relative = cv::imread((seq.dir / "relative" / (std::string(stem) + ".tiff")).string(),
                                cv::IMREAD_UNCHANGED);
    return pipeline.Process(cv::imread(frame), given, stem);
  };
  for (int i = 0; i < 4; ++i) {
    SCOPED_TRACE(i);
    const FramePipelineResult r = process(i);
    const fs::path base = seq.dir / "run" / s.rows[i].frame;
    const cv::Mat run_depth = cv::imread(base.string() + ".depth.tiff", cv::IMREAD_UNCHANGED);
    ASSERT_EQ(r.depth_mm.size(), run_depth.size());
    ASSERT_EQ(r.depth_mm.type(), CV_32F);
    EXPECT_EQ(std::memcmp(r.depth_mm.data, run_depth.data, run_depth.total() * sizeof(float)), 0);
    EXPECT_EQ(Comparable(ToJson(r.record)), Comparable(Record(base.string() + ".json")));
    EXPECT_GT(r.record.timings_ms.at("total"), 0);
    if (i == 1) {
      // A frame of another size is refused, before the filter sees it.
      cv::Mat small(10, 10, CV_8UC3, cv::Scalar(0));
      EXPECT_THROW(pipeline.Process(small), InputError);
      FrameGivenInputs bad;
      bad.mask = cv::Mat(10, 10, CV_8U, cv::Scalar(0));
      ExpectErrorNaming(
          [&] {
            pipeline.Process(cv::imread((seq.dir / "frames" / "0001.png").string()), bad, "x");
          },
          "x: mask: is 10x10");
    }
  }
  EXPECT_EQ(pipeline.frames_processed(), 4);
  pipeline.Reset();
  const FramePipelineResult again = process(0);
  EXPECT_EQ(Comparable(ToJson(again.record)),
            Comparable(Record(seq.dir / "run" / (s.rows[0].frame + ".json"))));
  // Without a mask the segmenter runs (the colour one here), and frames are named as a video's.
  pipeline.Reset();
  const FramePipelineResult segmented =
      pipeline.Process(cv::imread((seq.dir / "frames" / "0000.png").string()),
                       FrameGivenInputs{cv::Mat(), again.relative});
  EXPECT_EQ(segmented.record.frame, "frame_000000");
  EXPECT_EQ(segmented.record.status, FrameStatus::kOk) << segmented.record.reason;
}

// An affine-invariant map (37 / z + 0.05) bends under the scale model; declared affine, it is
// recovered.
TEST(RunPipeline, AffineMapsAreRecoveredWithTheAffineModel) {
  const Sequence seq = MakeSequence("run_affine", 2, 0.05);
  RunOptions o = Options(seq, "affine");
  o.frame.fit.model = ScaleModel::kAffine;
  o.tracker.time_constant_frames = 0;
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 2u);
  EXPECT_EQ(s.rows[0].scale_model, ScaleModel::kAffine);
  EXPECT_LE(AbsRelOfFrame(seq, "affine", 0), 0.03);
}

// run never writes into its inputs' folders, and never into a folder of files it did not
// write unless told to.
TEST(RunPipeline, OutputFoldersThatWouldLoseDataAreRefused) {
  const Sequence seq = MakeSequence("run_overwrite", 1);
  std::ostringstream log;
  RunOptions o = Options(seq, "frames");  // the input folder itself
  for (bool overwrite : {false, true}) {
    o.overwrite = overwrite;
    ExpectErrorNaming([&] { RunPipeline(o, log); }, "input folder");
  }
  EXPECT_FALSE(fs::exists(seq.dir / "frames" / "0000.json"));
  o = Options(seq, "masks");  // the masks' folder: an input too
  EXPECT_THROW(RunPipeline(o, log), InputError);
  fs::create_directories(seq.dir / "notes");
  std::ofstream(seq.dir / "notes" / "0000.json") << "mine";
  o = Options(seq, "notes");
  EXPECT_THROW(RunPipeline(o, log), InputError);
  std::ifstream kept(seq.dir / "notes" / "0000.json");
  EXPECT_EQ(std::string(std::istreambuf_iterator<char>(kept), {}), "mine");
  o.overwrite = true;
  EXPECT_EQ(RunPipeline(o, log).rows.size(), 1u);
  // Its own folder: a second run writes again.
  o = Options(seq, "own");
  RunPipeline(o, log);
  EXPECT_EQ(RunPipeline(o, log).rows.size(), 1u);
}

TEST(RunPipeline, ResumeAfterAnInterruptionGivesTheSameOutputs) {
  const Sequence seq = MakeSequence("run_resume", 5);
  std::ostringstream log;
  RunPipeline(Options(seq, "whole"), log);
  RunOptions first = Options(seq, "resumed");
  first.end = 3;  // "interrupted" after three frames
  RunPipeline(first, log);
  RunOptions rest = Options(seq, "resumed");
  rest.resume = true;
  const RunSummary s = RunPipeline(rest, log);
  int resumed = 0;
  for (const auto& r : s.rows) resumed += r.resumed;
  EXPECT_EQ(resumed, 3);
  for (const auto& r : s.rows) {
    SCOPED_TRACE(r.frame);
    EXPECT_EQ(Record(seq.dir / "whole" / (r.frame + ".json")),
              Record(seq.dir / "resumed" / (r.frame + ".json")));
    EXPECT_EQ(Bytes(seq.dir / "whole" / (r.frame + ".depth.tiff")),
              Bytes(seq.dir / "resumed" / (r.frame + ".depth.tiff")));
  }
}

TEST(RunPipeline, WithoutAnyScaleTheDepthStaysRelative) {
  const Sequence seq = MakeSequence("run_noscale", 3);
  RunOptions o = Options(seq, "out");
  o.start = 2;  // the frame without a tool, first
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 1u);
  EXPECT_EQ(s.rows[0].scale_source, ScaleSource::kNone);
  const fs::path base = seq.dir / "out" / s.rows[0].frame;
  EXPECT_FALSE(fs::exists(base.string() + ".depth.tiff"));
  EXPECT_TRUE(fs::exists(base.string() + ".relative.tiff"));
  EXPECT_EQ(Record(base.string() + ".json")["depth_unit"], "relative");
}

TEST(RunPipeline, BadFramesAreReportedAndTheRunGoesOn) {
  const Sequence seq = MakeSequence("run_bad", 4);
  std::ofstream(seq.dir / "frames" / "0001.png") << "not a png";
  cv::imwrite((seq.dir / "relative" / "0003.tiff").string(), cv::Mat(10, 10, CV_32F, 1.f));
  RunOptions o = Options(seq, "out");
  o.verbosity = Verbosity::kNormal;
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 4u);
  EXPECT_EQ(s.frames_failed, 2);
  EXPECT_EQ(s.rows[1].status, FrameStatus::kError);
  EXPECT_NE(s.rows[1].reason.find("0001.png"), std::string::npos) << s.rows[1].reason;
  EXPECT_EQ(s.rows[3].status, FrameStatus::kError);
  EXPECT_NE(s.rows[3].reason.find("relative depth map is 10x10"), std::string::npos)
      << s.rows[3].reason;
  EXPECT_NE(log.str().find("0003"), std::string::npos);
  EXPECT_TRUE(fs::exists(seq.dir / "out" / "0000.depth.tiff"));  // finished frames stay
}

TEST(RunPipeline, WithoutMasksTheColourSegmenterFindsTheTool) {
  const Sequence seq = MakeSequence("run_segmented", 2);
  RunOptions o = Options(seq, "out");
  o.mask.clear();  // segment each frame with the colour segmenter
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 2u);
  EXPECT_EQ(s.rows[0].scale_source, ScaleSource::kThisFrame) << s.rows[0].reason;
  EXPECT_LE(AbsRelOfFrame(seq, "out", 0), 0.05);
  EXPECT_GT(s.mean_stage_ms.at("segmentation"), 0);
}

TEST(RunPipeline, VideoFramesAreSelectedAndAnEarlyEndIsReported) {
  const Sequence seq = MakeSequence("run_video", 4);
  const fs::path video = seq.dir / "clip.avi";
  {
    cv::VideoWriter writer(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                           cv::Size(640, 512));
    ASSERT_TRUE(writer.isOpened());
    for (int i = 0; i < 4; ++i) {
      char stem[16];
      std::snprintf(stem, sizeof(stem), "%04d", i);
      writer.write(cv::imread((seq.dir / "frames" / (std::string(stem) + ".png")).string()));
      // Video frames are named frame_NNNNNN: the masks and maps follow.
      char video_stem[32];
      std::snprintf(video_stem, sizeof(video_stem), "frame_%06d", i);
      fs::copy_file(seq.dir / "masks" / (std::string(stem) + ".png"),
                    seq.dir / "masks" / (std::string(video_stem) + ".mask.png"));
      fs::copy_file(seq.dir / "relative" / (std::string(stem) + ".tiff"),
                    seq.dir / "relative" / (std::string(video_stem) + ".tiff"));
    }
  }
  RunOptions o = Options(seq, "video_out");
  o.input = video.string();
  o.start = 1;
  o.every = 2;
  o.end = 9;
  o.verbosity = Verbosity::kNormal;
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 2u);  // frames 1 and 3
  EXPECT_EQ(s.rows[0].frame, "frame_000001");
  EXPECT_EQ(s.rows[1].frame, "frame_000003");
  EXPECT_EQ(s.rows[1].status, FrameStatus::kOk);
  EXPECT_NE(log.str().find("ended after 4 frames, before --end 9"), std::string::npos) << log.str();
}

// A frame whose size differs from the others' (and the calibration's) in the middle of a
// folder: that frame is reported, naming it and both sizes, and the run goes on.
TEST(RunPipeline, AFrameOfAnotherSizeIsReportedAndTheRunGoesOn) {
  const Sequence seq = MakeSequence("run_resized_frame", 3);
  cv::Mat small;
  cv::resize(cv::imread((seq.dir / "frames" / "0001.png").string()), small, cv::Size(320, 256));
  cv::imwrite((seq.dir / "frames" / "0001.png").string(), small);
  RunOptions o = Options(seq, "out");
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 3u);
  EXPECT_EQ(s.frames_failed, 1);
  EXPECT_EQ(s.rows[1].status, FrameStatus::kError);
  EXPECT_NE(s.rows[1].reason.find("the frames are 320x256"), std::string::npos) << s.rows[1].reason;
  EXPECT_NE(s.rows[1].reason.find("0001.png"), std::string::npos) << s.rows[1].reason;
  // Frame 2 (the tool withdrawn) runs on, with the scale of frame 0 carried over the refused one.
  EXPECT_NE(s.rows[2].status, FrameStatus::kError) << s.rows[2].reason;
  EXPECT_EQ(s.rows[2].scale_source, ScaleSource::kCarried);
}

// A video cut off mid-stream (a recording stopped by a crash, a partial copy): the frames it
// still has are processed, and the run says, even with --quiet, that it ended before the frame
// count its container declares; summary.json says so too.
TEST(RunPipeline, ATruncatedVideoIsReportedAndItsFramesAreKept) {
  const Sequence seq = MakeSequence("run_truncated", 2);
  const fs::path video = seq.dir / "cut.avi";
  const cv::Mat frame = cv::imread((seq.dir / "frames" / "0000.png").string());
  {
    cv::VideoWriter writer(video.string(), cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), 10,
                           frame.size());
    ASSERT_TRUE(writer.isOpened());
    for (int i = 0; i < 12; ++i) writer.write(frame);
  }
  fs::resize_file(video, fs::file_size(video) * 6 / 10);
  RunOptions o = Options(seq, "truncated_out");
  o.input = video.string();
  o.mask = (seq.dir / "masks" / "0000.png").string();
  o.relative_depth = (seq.dir / "relative" / "0000.tiff").string();
  o.verbosity = Verbosity::kQuiet;
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_GT(s.rows.size(), 0u);
  ASSERT_LT(s.rows.size(), 12u);
  EXPECT_EQ(s.frames_failed, 0);
  const std::string expected = "the video ended after " + std::to_string(s.rows.size()) +
                               " frames, of the 12 its container declares";
  EXPECT_NE(log.str().find(expected), std::string::npos) << log.str();
  std::ifstream in(seq.dir / "truncated_out" / "summary.json");
  const nlohmann::json summary = nlohmann::json::parse(in);
  EXPECT_NE(summary["input_ended_early"].get<std::string>().find(expected), std::string::npos);
}

// The settings are recorded, and --resume refuses a folder made with other ones, naming the
// first difference; --resume --overwrite redoes every frame with the new ones.
TEST(RunPipeline, ResumeWithChangedSettingsIsRefusedNamingTheDifference) {
  const Sequence seq = MakeSequence("run_resume_settings", 3);
  std::ostringstream log;
  RunOptions first = Options(seq, "out");
  first.end = 2;
  RunPipeline(first, log);
  const nlohmann::json settings = Record(seq.dir / "out" / "0000.json")["settings"];
  EXPECT_EQ(settings["radius_mm"], 4.5);
  EXPECT_EQ(settings["camera"]["digest"].get<std::string>().rfind("fnv1a64:", 0), 0u);
  EXPECT_FALSE(settings["version"].get<std::string>().empty());
  RunOptions changed = Options(seq, "out");
  changed.resume = true;
  changed.frame.pose.radius_mm = 4.0;
  ExpectErrorNaming([&] { RunPipeline(changed, log); }, "radius_mm: 4.5 then, 4.0 now");
  // A record of an older schema (a key this version's reader requires is gone) still tells its
  // settings: the resume is refused all the same.
  {
    nlohmann::json old = Record(seq.dir / "out" / "0000.json");
    old.erase("timings_ms");
    std::ofstream(seq.dir / "out" / "0000.json") << old.dump(2);
    nlohmann::json old1 = Record(seq.dir / "out" / "0001.json");
    old1.erase("timings_ms");
    std::ofstream(seq.dir / "out" / "0001.json") << old1.dump(2);
    EXPECT_THROW(RunPipeline(changed, log), InputError);
  }
  changed.overwrite = true;
  const RunSummary redone = RunPipeline(changed, log);
  for (const auto& r : redone.rows) EXPECT_FALSE(r.resumed) << r.frame;
  EXPECT_EQ(Record(seq.dir / "out" / "0000.json")["settings"]["radius_mm"], 4.0);
  // The same settings resume.
  RunOptions same = Options(seq, "out");
  same.frame.pose.radius_mm = 4.0;
  same.resume = true;
  int resumed = 0;
  for (const auto& r : RunPipeline(same, log).rows) resumed += r.resumed;
  EXPECT_EQ(resumed, 3);
}

// Problems of the whole run are found before any output: a calibration of another size (with
// the fix), a first mask of the wrong size (named), a network size that is not a multiple of 32.
TEST(RunPipeline, SizeProblemsAreFoundBeforeAnyOutput) {
  const Sequence seq = MakeSequence("run_up_front", 2);
  std::ostringstream log;
  const auto message_of = [&](const RunOptions& o) {
    try {
      RunPipeline(o, log);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  RunOptions o = Options(seq, "out_calibration");
  const Camera half = LoadCamera(o.camera_path).Resized(320, 256);
  SaveCamera(half, (seq.dir / "half.yaml").string());
  o.camera_path = (seq.dir / "half.yaml").string();
  std::string m = message_of(o);
  EXPECT_NE(m.find("half.yaml is calibrated for 320x256, the frames are 640x512"),
            std::string::npos)
      << m;
  EXPECT_NE(m.find("give a calibration for this size, or resize"), std::string::npos) << m;
  EXPECT_FALSE(fs::exists(seq.dir / "out_calibration"));

  cv::imwrite((seq.dir / "masks" / "0000.png").string(), cv::Mat::zeros(10, 10, CV_8U));
  o = Options(seq, "out_mask");
  m = message_of(o);
  EXPECT_NE(m.find("0000.png: mask is 10x10, the frames 640x512"), std::string::npos) << m;
  EXPECT_FALSE(fs::exists(seq.dir / "out_mask"));

  o = Options(seq, "out_size");
  o.relative_depth.clear();
  o.depth.size = cv::Size(300, 200);
  m = message_of(o);
  EXPECT_NE(m.find("DepthEstimatorOptions.size: 300x200"), std::string::npos) << m;
  EXPECT_FALSE(fs::exists(seq.dir / "out_size"));
}

// What an input folder holds besides frames is counted by reason.
TEST(RunPipeline, SkippedFilesAreCountedByReason) {
  const Sequence seq = MakeSequence("run_skipped", 1);
  std::ofstream(seq.dir / "frames" / "notes.txt") << "x";
  fs::create_directories(seq.dir / "frames" / "more");
  cv::imwrite((seq.dir / "frames" / "0000.mask.png").string(), cv::Mat::zeros(8, 8, CV_8U));
  std::ostringstream log;
  const RunSummary s = RunPipeline(Options(seq, "out"), log);
  EXPECT_EQ(s.rows.size(), 1u);
  const std::map<std::string, int> expected = {
      {"folders (not searched)", 1}, {"masks (.mask.png)", 1}, {"not images", 1}};
  EXPECT_EQ(s.skipped_files, expected);
  EXPECT_EQ(Record(seq.dir / "out" / "summary.json")["skipped_files"]["not images"], 1);
}

// Frames seen through a lens's field stop: the pixels outside it get no depth (0), and the
// summary says what was found; without the field stop they have depth.
TEST(RunPipeline, PixelsOutsideTheFieldStopGetNoDepth) {
  const Sequence seq = MakeSequence("run_field_stop", 2);
  cv::Mat outside = cv::Mat::zeros(512, 640, CV_8U);
  cv::circle(outside, cv::Point(320, 256), 380, 255, cv::FILLED);
  outside = outside == 0;
  for (const char* stem : {"0000", "0001"}) {
    const fs::path p = seq.dir / "frames" / (std::string(stem) + ".png");
    cv::Mat image = cv::imread(p.string());
    image.setTo(cv::Scalar(0, 0, 0), outside);
    cv::imwrite(p.string(), image);
  }
  std::ostringstream log;
  const RunSummary s = RunPipeline(Options(seq, "out"), log);
  EXPECT_NE(s.field_stop.find("found"), std::string::npos) << s.field_stop;
  cv::Mat depth = cv::imread((seq.dir / "out" / "0000.depth.tiff").string(), cv::IMREAD_UNCHANGED);
  ASSERT_EQ(depth.type(), CV_32F);
  EXPECT_GT(cv::countNonZero(depth > 0), 1000);
  EXPECT_EQ(cv::countNonZero(depth.setTo(0, outside == 0) > 0), 0)
      << "depth outside the field stop";
  RunOptions off = Options(seq, "off");
  off.field_stop.enabled = false;
  RunPipeline(off, log);
  cv::Mat all = cv::imread((seq.dir / "off" / "0000.depth.tiff").string(), cv::IMREAD_UNCHANGED);
  EXPECT_GT(cv::countNonZero(all.setTo(0, outside == 0) > 0), 1000);
}

// One field stop for the whole run: `--no-field-stop` (and any other field stop option) reaches
// the segmenter and the pose, whatever their own options said. Before, a run told that its view
// is full-frame still had its segmenter drop the labels, and its pose the silhouette pixels,
// outside a field stop they found on their own.
TEST(RunPipeline, TheRunsFieldStopIsTheSegmentersAndThePoses) {
  RunOptions o;
  o.segmenter.name = "lite";
  o.field_stop.enabled = false;
  o.field_stop.dark_level = 40;
  const SegmenterOptions segmenter = FrameSegmenterOptions(o);
  const FrameScaleOptions frame = FrameScaleOptionsOf(o);
  for (const FieldStopOptions* f : {&segmenter.field_stop, &frame.pose.field_stop}) {
    EXPECT_FALSE(f->enabled);
    EXPECT_EQ(f->dark_level, 40);
  }
  EXPECT_EQ(segmenter.name, "lite");
  // Theirs set apart from the run's would be ignored: refused, naming the option to set.
  o.input = "frames";
  o.camera_path = "camera.yaml";
  o.output_dir = "out";
  o.relative_depth = "relative";
  EXPECT_NO_THROW(o.Check());
  o.segmenter.field_stop.dark_level = 30;
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "RunOptions.segmenter.field_stop");
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "set that instead");
  o.segmenter.field_stop = o.field_stop;  // the same as the run's: nothing is lost
  EXPECT_NO_THROW(o.Check());
  // One device too: the depth network's is the segmenter's, and a segmenter device of its own
  // is refused the same way.
  o.model.device = "cuda:0";
  EXPECT_EQ(FrameSegmenterOptions(o).device, "cuda:0");
  o.model.device = "cpu";
  o.segmenter.device = "cuda:1";
  ExpectErrorNaming<OptionError>([&] { o.Check(); }, "RunOptions.segmenter.device");
  o.segmenter.device = "cpu";
  EXPECT_NO_THROW(o.Check());
  o.frame.pose.field_stop.min_convexity = 0.9;
  EXPECT_THROW(o.Check(), OptionError);
}

// --recursive: a folder of sequence folders; outputs mirror them, and the scale filter starts
// afresh in each (the first frame of the second sequence is its own fit, not filtered). The
// frames' "b" is a link to a folder elsewhere, as a merged dataset's sequences are: it is walked,
// and named by the link (it was once named by where the link leads, outside the output folder).
TEST(RunPipeline, RecursiveFoldersAreSequencesOfTheirOwn) {
  const Sequence seq = MakeSequence("run_recursive", 5);
  for (const char* kind : {"frames", "masks", "relative"}) {
    for (const auto& [sub, stems] : std::vector<std::pair<std::string, std::vector<std::string>>>{
             {"a", {"0000", "0001"}}, {"b", {"0003", "0004"}}}) {
      const bool linked = std::string(kind) == "frames" && sub == "b";
      const fs::path folder = linked ? seq.dir / "elsewhere" : seq.dir / "nested" / kind / sub;
      fs::create_directories(folder);
      if (linked) fs::create_directory_symlink(folder, seq.dir / "nested" / kind / sub);
      for (const std::string& stem : stems) {
        const std::string ext = std::string(kind) == "relative" ? ".tiff" : ".png";
        fs::copy_file(seq.dir / kind / (stem + ext), folder / (stem + ext));
      }
    }
  }
  RunOptions o = Options(seq, "out");
  o.input = (seq.dir / "nested" / "frames").string();
  o.mask = (seq.dir / "nested" / "masks").string();
  o.relative_depth = (seq.dir / "nested" / "relative").string();
  o.recursive = true;
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  ASSERT_EQ(s.rows.size(), 4u);
  EXPECT_EQ(s.rows[0].frame, "a/0000");
  EXPECT_EQ(s.rows[2].frame, "b/0003");
  EXPECT_TRUE(fs::exists(seq.dir / "out" / "b" / "0004.depth.tiff"));
  const nlohmann::json first_of_b = Record(seq.dir / "out" / "b" / "0003.json");
  const double own = first_of_b["scale"]["frame_fit"]["log_std"].get<double>();
  EXPECT_DOUBLE_EQ(first_of_b["filter_state"]["variance"].get<double>(), own * own)
      << "the filter restarted on the new sequence";
  const nlohmann::json second_of_a = Record(seq.dir / "out" / "a" / "0001.json");
  EXPECT_LT(second_of_a["filter_state"]["variance"].get<double>(),
            std::pow(second_of_a["scale"]["frame_fit"]["log_std"].get<double>(), 2))
      << "within a sequence the filter combines frames";
  // Without --recursive the subfolders are skipped, and counted.
  o.recursive = false;
  o.output_dir = (seq.dir / "flat").string();
  EXPECT_THROW(RunPipeline(o, log), InputError);  // the folder holds no image of its own
}

// --quiet keeps the errors: a frame that fails is still reported.
TEST(RunPipeline, QuietStillReportsErrors) {
  const Sequence seq = MakeSequence("run_quiet", 2);
  std::ofstream(seq.dir / "frames" / "0001.png") << "not a png";
  RunOptions o = Options(seq, "out");
  o.verbosity = Verbosity::kQuiet;
  std::ostringstream log;
  const RunSummary s = RunPipeline(o, log);
  EXPECT_EQ(s.frames_failed, 1);
  EXPECT_NE(log.str().find("0001.png"), std::string::npos) << log.str();
}

TEST(RunPipeline, RunLevelProblemsAreInputErrors) {
  const Sequence seq = MakeSequence("run_errors", 1);
  std::ostringstream log;
  RunOptions o = Options(seq, "out");
  o.camera_path = (seq.dir / "missing.yaml").string();
  EXPECT_THROW(RunPipeline(o, log), InputError);
  o = Options(seq, "out");
  o.mask.clear();
  o.segmenter.name = "unet11";  // without weights
  EXPECT_THROW(RunPipeline(o, log), InputError);
  o = Options(seq, "out");
  o.input = (seq.dir / "nothing").string();
  EXPECT_THROW(RunPipeline(o, log), InputError);
}

}  // namespace
}  // namespace endoscale
