#pragma once

// The frames of `run`'s (and `depth`'s) input, in order: an image, a folder of images (sorted by
// name; masks, run's outputs and synth's ground truth beside them are skipped and counted; its
// subfolders too with FrameSelection::recursive), or a video (frames named frame_NNNNNN by
// their index).

#include <map>
#include <memory>
#include <opencv2/core/mat.hpp>
#include <string>

namespace endoscale {

// Which frames: indices [start, end) (end -1: to the end), every n-th, counted over the
// folder's frames in path order.
struct FrameSelection {
  std::string input;  // an image, a folder of images, or a video file
  int start = 0, end = -1, every = 1;
  // A folder's subfolders too: a frame's stem is then its path below the folder without its
  // extension ("seq_001/000004"), and each subfolder is a sequence of its own.
  bool recursive = false;
};

class FrameSource {
 public:
  // Throws InputError naming the input when it does not exist, is a folder without an image,
  // or neither an image nor a readable video.
  explicit FrameSource(const FrameSelection& selection);
  ~FrameSource();
  // A folder or a video (frames in time order), not a single image.
  bool ordered() const;
  // The number of frames when known (-1 for a video that does not say).
  int size_hint() const;
  // The next selected frame: false at the end. `image` is empty when the frame could not be read
  // (the reason in `error`); `where` names it (its file, or the video and the frame index).
  bool Next(std::string& stem, cv::Mat& image, std::string& error, std::string& where);
  // The first selected frame, without consuming it (Next returns it again): false when there is
  // none.
  bool PeekFirst(std::string& stem, cv::Mat& image, std::string& error, std::string& where);
  // The frame index a video ended at before `end`, or, without an end, before the frame count
  // its container declares (a truncated or damaged file); -1 when it did not end early.
  int ended_early_at() const;
  // The frame count a video's container declares (0 when it declares none, or not a video).
  int declared_frames() const;
  // What a folder held besides frames, counted by reason.
  const std::map<std::string, int>& skipped() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace endoscale
