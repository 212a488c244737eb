// The dataset readers' text files (datasets/dataset_readers.h): Hamlyn's intrinsics.txt and
// SCARED's endoscope_calibration.yaml, each in a minimal dataset of one tiny frame, converted
// as `eval --dataset` converts them. YAML-looking bytes go to SCARED, the rest to Hamlyn.

#include <cstdint>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>
#include <string>

#include "endoscale/core/errors.h"
#include "endoscale/datasets/dataset_readers.h"
#include "fuzz_input.h"

namespace fs = std::filesystem;

namespace {

// One 16 x 12 frame with its depth, in each layout (made once).
const fs::path& Datasets() {
  static const fs::path root = [] {
    const fs::path r = endoscale::fuzz::ScratchDir() / "datasets";
    const cv::Mat image(12, 16, CV_8UC3, cv::Scalar(40, 60, 200));
    fs::create_directories(r / "hamlyn/rectified01/image01");
    fs::create_directories(r / "hamlyn/rectified01/depth01");
    cv::imwrite((r / "hamlyn/rectified01/image01/0000000000.png").string(), image);
    cv::imwrite((r / "hamlyn/rectified01/depth01/0000000000.png").string(),
                cv::Mat(12, 16, CV_16U, cv::Scalar(80)));
    fs::create_directories(r / "scared/dataset_1/keyframe_1");
    cv::imwrite((r / "scared/dataset_1/keyframe_1/Left_Image.png").string(), image);
    cv::imwrite((r / "scared/dataset_1/keyframe_1/left_depth_map.tiff").string(),
                cv::Mat(12, 16, CV_32FC3, cv::Scalar(1, 1, 50)));
    return r;
  }();
  return root;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const bool yaml = endoscale::fuzz::StartsWith(data, size, "%YAML");
  const fs::path root = Datasets() / (yaml ? "scared" : "hamlyn");
  const std::string name = yaml ? "scared/dataset_1/keyframe_1/endoscope_calibration.yaml"
                                : "hamlyn/rectified01/intrinsics.txt";
  endoscale::fuzz::WriteInput(data, size, "datasets/" + name);
  std::error_code ec;
  fs::remove_all(endoscale::fuzz::ScratchDir() / "converted", ec);
  try {
    const std::string out = (endoscale::fuzz::ScratchDir() / "converted").string();
    if (yaml) {
      endoscale::ConvertScared(root.string(), out);
    } else {
      endoscale::ConvertHamlyn(root.string(), out);
    }
  } catch (const endoscale::InputError&) {
  }
  return 0;
}
