#pragma once

// Output folders that never lose data: each command leaves a marker in the folders it writes,
// and refuses a folder that holds files it did not write, or that holds its own inputs.

#include <string>
#include <vector>

namespace endoscale {

// The marker file in every output folder: one line, "endoscale <command>".
inline constexpr const char* kOutputMarkerName = ".endoscale-output";

// Makes `dir` ready for the outputs of `command` ("run", "synth", ...): creates it when
// missing and leaves the marker in it. Throws InputError naming the folder, what is in the way
// and the fix when
//  - `dir` is one of `inputs` (files or folders; empty entries are ignored) or holds one of
//    them directly: its files would be replaced (a rendered sequence's ground truth has the
//    names `run` writes). Refused with or without `overwrite`: no input is ever replaced;
//  - `dir` is not empty and has no marker of `command` (files something else wrote, or
//    another command's outputs), unless `overwrite`: then the marker is written and the
//    command's outputs replace files of the same names; nothing else is removed;
//  - `dir` exists and is not a folder, or cannot be made.
// A folder with `command`'s marker is written again (a re-run, or `run --resume`).
void PrepareOutputFolder(const std::string& dir, const std::string& command,
                         const std::vector<std::string>& inputs, bool overwrite);

// Throws InputError when `output_file` is one of `inputs` (the same file by path): a command
// that writes one file never replaces what it reads.
void CheckOutputIsNotAnInput(const std::string& output_file,
                             const std::vector<std::string>& inputs);

}  // namespace endoscale
