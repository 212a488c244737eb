#pragma once

// A run's summary: one row per frame, taken from its record, the counts, and the two files that
// hold them (summary.json, summary.csv; docs/DESIGN.md).

#include <nlohmann/json_fwd.hpp>

#include "endoscale/perception/field_stop.h"
#include "endoscale/record/frame_record.h"
#include "endoscale/run/run_pipeline.h"

namespace endoscale {

// A frame's row of the summary, from its record.
RunFrameRow RowFromRecord(const FrameRecord& record);

// summary.frames_with_scale, _carried, _without_scale and _failed, counted over summary.rows.
void CountFrames(RunSummary& summary);

// Writes options.output_dir/summary.json and summary.csv. Throws InputError when they cannot
// be written.
void WriteRunSummary(const RunOptions& options, const nlohmann::json& settings,
                     const FieldStop& field_stop, const RunSummary& summary);

}  // namespace endoscale
