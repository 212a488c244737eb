#include "endoscale/run/run_settings.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/core/models.h"
#include "endoscale/core/version.h"
#include "endoscale/depth/int8_calibration.h"
#include "endoscale/io/files.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/frame_inputs.h"

namespace endoscale {
namespace fs = std::filesystem;

nlohmann::json RunSettingsJson(const RunOptions& o, const std::string& weights) {
  const auto digest_or_empty = [](const std::string& path) {
    return path.empty() ? std::string() : FileDigest(path);
  };
  nlohmann::json j;
  j["version"] = EndoscaleVersion();
  j["camera"] = {{"path", o.camera_path}, {"digest", digest_or_empty(o.camera_path)}};
  j["input"] = o.input;
  // --start / --end may change on --resume (a run goes on further); --every changes what the
  // scale filter sees.
  j["every"] = o.every;
  j["recursive"] = o.recursive;
  j["radius_mm"] = o.frame.pose.radius_mm;
  if (o.mask.empty()) {
    j["segmenter"] = {{"name", o.segmenter.name},
                      {"weights", o.segmenter.weights},
                      {"weights_digest", digest_or_empty(o.segmenter.weights)}};
  } else {
    j["mask"] = o.mask;
  }
  j["refine_edges"] = o.refine_edges_on_image;
  j["field_stop"] = o.field_stop.enabled;
  if (o.relative_depth.empty()) {
    j["depth_model"] = {
        {"weights", weights},
        // The files the depth network reads: not a model card's edits, nor a pose network
        // shipped beside it for fine-tuning.
        {"digest", FileDigest(weights, {"encoder.pth", "depth.pth", kInt8RangesFile})},
        {"size", SizeText(o.depth.size.width, o.depth.size.height)},
        {"fuse_size", SizeText(o.depth.fuse_size.width, o.depth.fuse_size.height)},
        {"normalization", static_cast<int>(o.model.normalization)},
        {"precision", static_cast<int>(o.model.precision)}};
  } else {
    j["relative_depth"] = {
        {"path", o.relative_depth},
        {"kind", o.relative_kind == RelativeDepthKind::kDisparity ? "disparity" : "depth"}};
  }
  j["scale"] = {{"model", std::string(ToString(o.frame.fit.model))},
                {"estimator", std::string(ToString(o.frame.fit.estimator))},
                {"time_constant_frames", o.tracker.time_constant_frames},
                {"max_log_std", o.frame.max_log_std},
                {"max_shaft_disagreement", o.frame.shaft_check.max_log_disagreement},
                {"map_log_std", o.tracker.map_log_std}};
  j["max_depth_mm"] = o.max_depth_mm;
  j["ply"] = o.ply ? nlohmann::json(o.ply_stride) : nlohmann::json(false);
  return j;
}

std::string FirstDifference(const nlohmann::json& before, const nlohmann::json& now,
                            const std::string& prefix) {
  for (const auto& [key, value] : now.items()) {
    const std::string name = prefix.empty() ? key : prefix + "." + key;
    if (!before.contains(key)) return name + ": not recorded then";
    if (value.is_object() && before[key].is_object()) {
      const std::string d = FirstDifference(before[key], value, name);
      if (!d.empty()) return d;
    } else if (before[key] != value) {
      return name + ": " + before[key].dump() + " then, " + value.dump() + " now";
    }
  }
  return {};
}

void CheckResumable(const RunOptions& o, const nlohmann::json& settings) {
  if (!fs::is_directory(o.output_dir)) return;
  for (const auto& e : fs::recursive_directory_iterator(o.output_dir)) {
    const std::string name = e.path().filename().string();
    if (!EndsWith(name, ".json") || name == "summary.json") continue;
    // Only the settings are compared, read as JSON: a record an older version wrote (whose
    // schema FrameRecordFromJson may refuse) still tells what it was made with.
    nlohmann::json record;
    try {
      record = ReadBoundedJson(e.path().string());
    } catch (const InputError&) {
      continue;  // unreadable: that frame is done again
    }
    const std::string difference = record.is_object() && record.contains("settings")
                                       ? FirstDifference(record["settings"], settings)
                                       : "settings: not recorded (an older version's run)";
    if (!difference.empty()) {
      throw InputError(o.output_dir,
                       "--resume: its frames were made with other settings (" + difference +
                           "): resume with the same options, or give --overwrite to redo every "
                           "frame, or a new --output");
    }
    return;  // one record tells: every record of a run has the same settings
  }
}

}  // namespace endoscale
