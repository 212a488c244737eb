#pragma once

#include <string>
#include <string_view>
#include <tl/expected.hpp>

namespace endoscale {

// Outcome of processing real data. Anything but kOk is an expected result (no instrument in
// view, edges too close to tell the tool's depth), not an error: it travels as a Failure with a
// reason that a person can read and that the JSON records write as "status" / "reason".
enum class Status {
  kOk,
  kNoTool,            // no instrument (or no usable shaft) in the frame
  kDegenerate,        // an instrument is there but its geometry cannot be solved reliably
  kInsufficientData,  // too few or too concentrated samples (e.g. for the scale fit)
  // Solved, but evidence independent of the mask contradicts it (the depth network sees the
  // shaft tilted otherwise): a mask that is wrong yet self-consistent.
  kInconsistent,
};

// "ok", "no_tool", "degenerate", "insufficient_data", "inconsistent": the strings of the JSON
// records.
std::string_view ToString(Status status);

struct Failure {
  Status status = Status::kDegenerate;
  std::string reason;
};

template <typename T>
using Expected = tl::expected<T, Failure>;

inline tl::unexpected<Failure> Fail(Status status, std::string reason) {
  return tl::unexpected<Failure>(Failure{status, std::move(reason)});
}

}  // namespace endoscale
