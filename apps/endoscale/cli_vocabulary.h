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
