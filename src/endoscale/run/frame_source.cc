#include "endoscale/run/frame_source.h"

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"

namespace endoscale {

namespace fs = std::filesystem;

class FrameSource::Impl {
 public:
  explicit Impl(const FrameSelection& o) : options_(o) {
    if (!fs::exists(o.input)) throw InputError(o.input, "input not found");
    if (fs::is_directory(o.input)) {
      std::vector<fs::path> files;
      const auto consider = [&](const fs::directory_entry& e) {
        const std::string reason = SkipReason(e);
        if (reason.empty()) {
          files.push_back(e.path());
        } else {
          ++skipped_[reason];
        }
      };
      if (o.recursive) {
        // Through links to folders, as a merged dataset's sequences are.
        for (const std::string& path : FilesBelow(o.input)) consider(fs::directory_entry(path));
      } else {
        for (const auto& e : fs::directory_iterator(o.input)) consider(e);
      }
      std::sort(files.begin(), files.end());
      if (files.empty()) throw InputError(o.input, "folder holds no image");
      for (size_t i = 0; i < files.size(); ++i) {
        if (Selected(static_cast<int>(i))) files_.push_back(files[i]);
      }
      ordered_ = true;
    } else if (HasImageExtension(o.input)) {
      files_.push_back(o.input);
    } else {
      video_.open(o.input);
      if (!video_.isOpened()) throw InputError(o.input, "neither an image nor a readable video");
      declared_frames_ = std::max(0, static_cast<int>(video_.get(cv::CAP_PROP_FRAME_COUNT)));
      is_video_ = true;
      ordered_ = true;
    }
  }

  bool ordered() const { return ordered_; }
  // The number of frames when known (-1 for a video).
  int size_hint() const {
    if (!is_video_) return static_cast<int>(files_.size());
    const int n = static_cast<int>(video_.get(cv::CAP_PROP_FRAME_COUNT));
    if (n <= 0) return -1;
    const int end = options_.end < 0 ? n : std::min(n, options_.end);
    return std::max(0, (end - options_.start + options_.every - 1) / options_.every);
  }

  // Next selected frame: false at the end. `image` is empty when the frame could not be read
  // (the reason in `error`); `where` names it (its file, or the video and the frame index).
  bool Next(std::string& stem, cv::Mat& image, std::string& error, std::string& where) {
    if (peeked_) {
      peeked_ = false;
      stem = peek_stem_, image = peek_image_, error = peek_error_, where = peek_where_;
      return peek_ok_;
    }
    return Read(stem, image, error, where);
  }

  // The first selected frame, without consuming it (Next returns it again): false when there is
  // none.
  bool PeekFirst(std::string& stem, cv::Mat& image, std::string& error, std::string& where) {
    if (!peeked_) {
      peek_ok_ = Read(peek_stem_, peek_image_, peek_error_, peek_where_);
      peeked_ = true;
    }
    stem = peek_stem_, image = peek_image_, error = peek_error_, where = peek_where_;
    return peek_ok_;
  }
  int ended_early_at() const { return ended_early_at_; }
  int declared_frames() const { return declared_frames_; }
  // What a folder held besides frames, counted by reason.
  const std::map<std::string, int>& skipped() const { return skipped_; }

 private:
  // Why a folder entry is not a frame, or an empty string when it is one. Masks, our own
  // outputs and synth's ground truth are kept beside the frames.
  static std::string SkipReason(const fs::directory_entry& e) {
    const std::string name = e.path().filename().string();
    if (e.is_directory()) return "folders (not searched)";
    if (!e.is_regular_file()) return "not regular files";
    return FrameFileSkipReason(name);
  }

  bool Read(std::string& stem, cv::Mat& image, std::string& error, std::string& where) {
    error.clear();
    if (!is_video_) {
      if (next_ >= files_.size()) return false;
      const fs::path& p = files_[next_++];
      const fs::path below = p.parent_path().lexically_relative(options_.input);
      stem =
          below.empty() || below == "." ? p.stem().string() : (below / p.stem()).generic_string();
      where = p.string();
      try {
        image = ReadImageFile(p.string(), cv::IMREAD_COLOR);
      } catch (const InputError& e) {
        image = cv::Mat();
        error = e.what();
      }
      return true;
    }
    while (true) {
      if (options_.end >= 0 && video_index_ >= options_.end) return false;
      cv::Mat frame;
      if (!video_.read(frame)) {
        const int expected = options_.end >= 0 ? options_.end : declared_frames_;
        if (video_index_ < expected) ended_early_at_ = video_index_;
        return false;
      }
      const int index = video_index_++;
      if (!Selected(index)) continue;
      char name[32];
      std::snprintf(name, sizeof(name), "frame_%06d", index);
      stem = name;
      where = options_.input + " frame " + std::to_string(index);
      image = frame;
      return true;
    }
  }

  bool Selected(int index) const {
    if (index < options_.start) return false;
    if (options_.end >= 0 && index >= options_.end) return false;
    return (index - options_.start) % options_.every == 0;
  }

  const FrameSelection options_;
  std::vector<fs::path> files_;
  size_t next_ = 0;
  cv::VideoCapture video_;
  bool is_video_ = false, ordered_ = false;
  int video_index_ = 0, ended_early_at_ = -1, declared_frames_ = 0;
  bool peeked_ = false, peek_ok_ = false;
  std::string peek_stem_, peek_error_, peek_where_;
  cv::Mat peek_image_;
  std::map<std::string, int> skipped_;
};

FrameSource::FrameSource(const FrameSelection& selection)
    : impl_(std::make_unique<Impl>(selection)) {}
FrameSource::~FrameSource() = default;
bool FrameSource::ordered() const { return impl_->ordered(); }
int FrameSource::size_hint() const { return impl_->size_hint(); }
bool FrameSource::Next(std::string& stem, cv::Mat& image, std::string& error, std::string& where) {
  return impl_->Next(stem, image, error, where);
}
bool FrameSource::PeekFirst(std::string& stem, cv::Mat& image, std::string& error,
                            std::string& where) {
  return impl_->PeekFirst(stem, image, error, where);
}
int FrameSource::ended_early_at() const { return impl_->ended_early_at(); }
int FrameSource::declared_frames() const { return impl_->declared_frames(); }
const std::map<std::string, int>& FrameSource::skipped() const { return impl_->skipped(); }

}  // namespace endoscale
