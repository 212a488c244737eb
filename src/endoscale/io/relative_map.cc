#include "endoscale/io/relative_map.h"

#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "endoscale/core/errors.h"
#include "endoscale/io/files.h"
#include "endoscale/io/npy.h"

namespace endoscale {

cv::Mat ReadRelativeMap(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".npy") return NpyToMat(ReadNpy(path), path);
  const cv::Mat raw = ReadImageFile(path, cv::IMREAD_UNCHANGED);
  if (raw.channels() != 1) throw InputError(path, "relative depth must have one channel");
  cv::Mat out;
  switch (raw.depth()) {
    case CV_32F:
      return raw;
    case CV_64F:
    case CV_16U:
      raw.convertTo(out, CV_32F);
      return out;
    default:
      throw InputError(path, "relative depth must be float (TIFF, .npy) or 16-bit PNG");
  }
}

}  // namespace endoscale
