#include "endoscale/io/video_codec.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/videoio.hpp>

#include "endoscale/core/errors.h"

namespace endoscale {

void ThroughH264(std::vector<cv::Mat>& frames, const std::string& scratch_path) {
  if (frames.empty()) return;
  for (const cv::Mat& frame : frames) {
    if (frame.size() != frames.front().size() || frame.type() != CV_8UC3)
      throw InputError(scratch_path, "the frames must be 8-bit BGR of one size");
  }
  {
    cv::VideoWriter writer(scratch_path, cv::CAP_FFMPEG,
                           cv::VideoWriter::fourcc('a', 'v', 'c', '1'), 25, frames.front().size());
    if (!writer.isOpened()) throw InputError(scratch_path, "cannot write an H.264 video (FFmpeg)");
    for (const cv::Mat& frame : frames) writer.write(frame);
  }
  cv::VideoCapture reader(scratch_path, cv::CAP_FFMPEG);
  for (cv::Mat& frame : frames) {
    cv::Mat decoded;
    if (!reader.read(decoded)) {
      std::filesystem::remove(scratch_path);
      throw InputError(scratch_path, "the H.264 video ended early");
    }
    frame = decoded;
  }
  reader.release();
  std::filesystem::remove(scratch_path);
}

cv::Mat ThroughJpeg(const cv::Mat& frame, int quality) {
  if (quality < 1 || quality > 100)
    throw InputError("JPEG quality", "must be in [1, 100], got " + std::to_string(quality));
  std::vector<uchar> bytes;
  cv::imencode(".jpg", frame, bytes, {cv::IMWRITE_JPEG_QUALITY, quality});
  return cv::imdecode(bytes, cv::IMREAD_COLOR);
}

}  // namespace endoscale
