#pragma once

// What shapes a run's results (its settings): recorded in every frame record and in
// summary.json, and compared on --resume.

#include <nlohmann/json_fwd.hpp>
#include <string>

#include "endoscale/run/run_pipeline.h"

namespace endoscale {

// The settings of a run with `options` and the depth model `weights` (empty for given maps):
// the version, the calibration's and models' digests, and every option that shapes a result
// (docs/DESIGN.md, "Every record's settings"). An empty options.camera_path (a camera made in
// memory) is recorded with an empty digest.
nlohmann::json RunSettingsJson(const RunOptions& options, const std::string& weights);

// The first setting in which `before` and `now` differ ("scale.model: \"affine\" then,
// \"scale\" now"), or an empty string. Settings absent from `before` count as different.
std::string FirstDifference(const nlohmann::json& before, const nlohmann::json& now,
                            const std::string& prefix = "");

// --resume: the settings of the frames already in options.output_dir must be `settings` (else
// their results and the new ones would be mixed). Throws InputError naming the first
// difference and the fix.
void CheckResumable(const RunOptions& options, const nlohmann::json& settings);

}  // namespace endoscale
