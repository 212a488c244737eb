#include "endoscale/core/status.h"

namespace endoscale {

std::string_view ToString(Status status) {
  switch (status) {
    case Status::kOk:
      return "ok";
    case Status::kNoTool:
      return "no_tool";
    case Status::kDegenerate:
      return "degenerate";
    case Status::kInsufficientData:
      return "insufficient_data";
    case Status::kInconsistent:
      return "inconsistent";
  }
  return "unknown";
}

}  // namespace endoscale
