#include "endoscale/record/frame_record.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "endoscale/core/errors.h"

namespace endoscale {
namespace {

Eigen::Vector3d RandomVector(std::mt19937& rng) {
  std::normal_distribution<double> n(0, 10);
  return {n(rng), n(rng), n(rng)};
}

// A record with every optional part set, values drawn from `seed`.
FrameRecord FullRecord(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  FrameRecord r;
  r.frame = "seq_001/000042";
  r.status = FrameStatus::kNoScale;
  r.reason = "too few samples";
  for (int id = 0; id < 3; ++id) {
    InstrumentRecord i;
    i.id = id;
    i.status = id == 2 ? Status::kDegenerate : Status::kOk;
    i.reason = id == 2 ? "edges too close" : "";
    if (id < 2) {
      SolvedInstrumentRecord s;
      s.axis_direction = RandomVector(rng).normalized();
      s.axis_point_mm = RandomVector(rng);
      s.radius_mm = 4.2;
      if (id == 0) {
        s.tip_mm = RandomVector(rng);
        s.tip_px = Eigen::Vector2d(u(rng) * 640, u(rng) * 512);
        s.tip_source = TipSource::kFinishChange;
      }
      s.edges_px = {RandomVector(rng), RandomVector(rng)};
      s.quality.angular_width_deg = u(rng);
      s.quality.direction_std_deg = u(rng);
      s.quality.tip_std_mm = RandomVector(rng).cwiseAbs();
      s.quality.edge_rms_px = {u(rng), u(rng)};
      s.quality.edge_inliers = {120, 97};
      s.quality.refined_on_image = id == 0;
      s.quality.edges_from = {EdgeSource::kImage, EdgeSource::kMask};
      if (id == 0) {
        s.quality.silhouette_fill = u(rng);
        s.quality.shaft_depth_disagreement = -u(rng);
        s.quality.tip_alternative_distal_mm = 10 * u(rng);
        s.quality.image_edges = std::array<std::optional<ImageEdgeRecord>, 2>{
            ImageEdgeRecord{u(rng), u(rng), u(rng)}, std::nullopt};
      }
      i.solved = s;
    }
    r.instruments.push_back(i);
  }
  r.timings_ms = {{"total", 12.5}, {"pose_and_scale", 3.25}};
  ScaleRecord scale;
  scale.source = ScaleSource::kCarried;
  scale.applied.eta = 1 + u(rng);
  scale.applied.gamma = u(rng);
  scale.applied.space = DepthSpace::kDepth;
  scale.applied.model = ScaleModel::kAffine;
  scale.applied.log_std = 0.03;
  scale.samples = 310;
  scale.instruments = 2;
  ScaleFit fit = scale.applied;
  fit.samples = 310;
  fit.inliers = 300;
  fit.instruments = 2;
  fit.groups = 7;
  fit.residual = u(rng);
  fit.relative_spread = u(rng);
  scale.frame_fit = fit;
  scale.innovation_sigmas = 4.5;
  scale.residual = fit.residual;
  scale.outlier_rejected = true;
  r.scale = scale;
  r.depth_mm = DepthStatsRecord{0.9, 60.0, 40.0, 90.0};
  ScaleTrackerState state;
  state.initialised = true;
  state.log_eta = u(rng);
  state.variance = u(rng) * 1e-3;
  state.space = DepthSpace::kDepth;
  state.model = ScaleModel::kAffine;
  state.consecutive_outliers = 1;
  state.carried_frames = 2;
  r.filter_state = state;
  r.settings_json = R"({"radius_mm":4.5,"scale":{"model":"affine"}})";
  TrueInstrumentRecord truth;
  truth.tip_mm = RandomVector(rng);
  truth.axis_direction = RandomVector(rng).normalized();
  truth.radius_mm = 4.2;
  r.ground_truth = std::vector<TrueInstrumentRecord>{truth};
  return r;
}

TEST(FrameRecord, RoundTripsEveryField) {
  for (unsigned seed : {1u, 2u, 3u}) {
    const FrameRecord r = FullRecord(seed);
    const nlohmann::json j = ToJson(r);
    const FrameRecord back = FrameRecordFromJson(j, "x.json");
    // Written again, the record is the same text: every field was read back.
    EXPECT_EQ(RecordText(back), RecordText(r)) << seed;
    ASSERT_EQ(back.instruments.size(), 3u);
    EXPECT_EQ(back.instruments[0].solved->tip_source, TipSource::kFinishChange);
    EXPECT_FALSE(back.instruments[1].solved->tip_mm);
    EXPECT_FALSE(back.instruments[2].solved);
    EXPECT_EQ(back.scale->frame_fit->groups, 7);
    EXPECT_EQ(back.filter_state->carried_frames, 2);
    EXPECT_EQ(back.filter_state->log_eta, r.filter_state->log_eta);  // exact, for --resume
  }
}

TEST(FrameRecord, OptionalPartsAreLeftOutWhenUnset) {
  FrameRecord r;
  r.frame = "a.png";
  r.status = FrameStatus::kNoTool;
  const nlohmann::json j = ToJson(r);
  for (const char* key :
       {"scale", "depth_unit", "depth_mm", "filter_state", "settings", "ground_truth"}) {
    EXPECT_FALSE(j.contains(key)) << key;
  }
  EXPECT_EQ(j["status"], "no_tool");
  const FrameRecord back = FrameRecordFromJson(j, "a.json");
  EXPECT_FALSE(back.scale);
  EXPECT_TRUE(back.settings_json.empty());
}

TEST(FrameRecord, DepthUnitFollowsTheScaleSource) {
  FrameRecord r = FullRecord(1);
  EXPECT_EQ(ToJson(r)["depth_unit"], "mm");
  r.scale->source = ScaleSource::kNone;
  const nlohmann::json j = ToJson(r);
  EXPECT_EQ(j["depth_unit"], "relative");
  EXPECT_FALSE(j["scale"].contains("eta"));  // no scale applied
}

// What a hand-edited or truncated record gives: an InputError naming the file and the key.
TEST(FrameRecord, BadRecordsNameTheFileAndTheKey) {
  const nlohmann::json good = ToJson(FullRecord(1));
  const auto message = [](const nlohmann::json& j) {
    try {
      FrameRecordFromJson(j, "run/000001.json");
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  nlohmann::json j = good;
  j["instruments"][1].erase("axis_point_mm");
  EXPECT_NE(message(j).find("run/000001.json"), std::string::npos) << message(j);
  EXPECT_NE(message(j).find("instruments[1].axis_point_mm is missing"), std::string::npos)
      << message(j);
  j = good;
  j["scale"]["source"] = "yesterday";
  EXPECT_NE(message(j).find("scale.source is \"yesterday\", none of this_frame, carried, none"),
            std::string::npos)
      << message(j);
  j = good;
  j["instruments"][0]["tip_mm"] = {1, 2};
  EXPECT_NE(message(j).find("instruments[0].tip_mm is not an array of 3 numbers"),
            std::string::npos)
      << message(j);
  j = good;
  j["filter_state"]["log_eta"] = "0.1";
  EXPECT_NE(message(j).find("filter_state.log_eta is not a number"), std::string::npos)
      << message(j);
  EXPECT_NE(message(nlohmann::json::array()).find("is not an object"), std::string::npos);
}

TEST(FrameRecord, MissingOrBrokenFilesAreInputErrors) {
  EXPECT_THROW(ReadFrameRecord("/nonexistent/000000.json"), InputError);
  EXPECT_THROW(ReadFrameTruthRecord("/nonexistent/000000.json"), InputError);
}

TEST(FrameTruthRecord, RoundTripsAndNamesBadKeys) {
  FrameTruthRecord r;
  std::mt19937 rng(5);
  for (int id = 0; id < 2; ++id) {
    TrueInstrumentRecord t;
    t.id = id;
    t.tip_mm = RandomVector(rng);
    t.axis_direction = RandomVector(rng).normalized();
    t.radius_mm = 4.2;
    t.roll_rad = 0.25 * id;
    t.jaw_opening_rad = 0.5;
    r.instruments.push_back(t);
  }
  r.world_from_cam.block<3, 1>(0, 3) = RandomVector(rng);
  const FrameTruthRecord back = FrameTruthRecordFromJson(ToJson(r), "t.json");
  EXPECT_EQ(RecordText(back), RecordText(r));
  EXPECT_EQ(*back.instruments[1].id, 1);
  EXPECT_TRUE(back.world_from_cam.isApprox(r.world_from_cam));
  nlohmann::json j = ToJson(r);
  j["world_from_cam"].erase(0);
  try {
    FrameTruthRecordFromJson(j, "t.json");
    ADD_FAILURE() << "accepted 15 numbers";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("world_from_cam is not 16 numbers"), std::string::npos);
  }
}

// A record nested 10^5 levels deep (what a hostile file can hold in 200 KB) is refused as it
// is parsed, before anything dumps or compares it recursively; 32 levels are read.
TEST(FrameRecord, DeeplyNestedJsonIsRefusedAsItIsParsed) {
  const std::string path = ::testing::TempDir() + "/deep.json";
  std::ofstream(path) << "{\"settings\": " << std::string(100000, '[') << std::string(100000, ']')
                      << "}";
  try {
    ReadFrameRecord(path);
    ADD_FAILURE() << "read";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("nested deeper than 32 levels"), std::string::npos)
        << e.what();
  }
  const std::string shallow = ::testing::TempDir() + "/shallow.json";
  std::ofstream(shallow) << std::string(31, '[') << std::string(31, ']');
  EXPECT_TRUE(ReadBoundedJson(shallow).is_array());
}

}  // namespace
}  // namespace endoscale
