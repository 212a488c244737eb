#pragma once

#include <map>
#include <string>

#include "endoscale/pose/instrument_pose.h"
#include "endoscale/record/frame_record.h"

namespace endoscale {

// The frame record (record/frame_record.h) of one frame's poses, without `run`'s additions:
// what `endoscale pose --json` writes. Instruments whose axis was not solved get only their id,
// status and reason.
FrameRecord PoseFrameRecord(const std::string& frame, const PoseEstimate& estimate,
                            const std::map<std::string, double>& timings_ms);

// One instrument's entry of the record.
InstrumentRecord ToInstrumentRecord(const InstrumentPose& pose);

}  // namespace endoscale
