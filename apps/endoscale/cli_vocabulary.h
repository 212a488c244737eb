#pragma once

// The command line's names for the library's things: the parsing of its text arguments, and
// the flag that sets each options field, so that a library OptionError ("RunOptions.every:
// must be >= 1") reads as the user typed it ("--every: must be >= 1").

#include <opencv2/core/types.hpp>
#include <string>
#include <vector>

#include "endoscale/core/errors.h"

namespace endoscale::app {

// Parses "WxH" ("480x384"). Throws InputError naming `option` otherwise.
cv::Size ParseSize(const std::string& text, const std::string& option);

// `--preset`: named network sizes, for `run` and `eval --dataset`. An explicit --size or
// --fuse-size (non-empty `size` / `fuse_size`) wins over the preset's.
//   fast   one pass at the model's training size (the shipped model: 320x256), no fusion:
//          `run`'s default, the best accuracy per millisecond on results/ (Table 3);
//   paper  the paper's pipeline: 320x256 + 480x384, fused by the guided filter.
// Throws InputError naming --preset for any other name.
void ApplyPreset(const std::string& preset, std::string& size, std::string& fuse_size);
inline constexpr const char* kPresetHelp =
    "fast: one pass at the model's training size, no fusion (the default); paper: 320x256 + "
    "480x384 fused (the paper's pipeline; the scale is fitted on the 320x256 pass, the 480x384 "
    "one seeing the shipped model's tools too near: docs/results.md). --size / --fuse-size win "
    "over it";

// One options field and the flag that sets it, in the commands listed.
struct FieldFlag {
  std::string field;                  // OptionError::field(): "RunOptions.every"
  std::string flag;                   // "--every"
  std::vector<std::string> commands;  // the subcommands that have that flag for that field
};
const std::vector<FieldFlag>& FieldFlags();

// The flag of `command` that sets `field`, or an empty string when it has none.
std::string FlagForField(const std::string& command, const std::string& field);

// `error`'s message in `command`'s words: its field replaced by the flag that sets it (when the
// command has one), the problem as the library stated it.
std::string CommandLineMessage(const std::string& command, const OptionError& error);

}  // namespace endoscale::app
