#include "endoscale/core/calibration_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "endoscale/core/errors.h"
#include "endoscale/core/scratch_dir_for_tests.h"

namespace endoscale {
namespace {

using ::testing::HasSubstr;

std::string Fixture(const std::string& name) {
  const char* root = std::getenv("ENDOSCALE_SOURCE_DIR");
  return std::string(root ? root : ".") + "/src/endoscale/core/testdata/" + name;
}

// SCARED dataset 1, left camera (K1, D1 of its stereo_calib.json).
void ExpectScaredLeft(const Camera& camera) {
  EXPECT_EQ(camera.width(), 1280);
  EXPECT_EQ(camera.height(), 1024);
  EXPECT_NEAR(camera.params().fx, 1035.30811, 1e-3);
  EXPECT_NEAR(camera.params().fy, 1035.08765, 1e-3);
  EXPECT_NEAR(camera.params().cx, 596.955017, 1e-3);
  EXPECT_NEAR(camera.params().cy, 520.410034, 1e-3);
  EXPECT_EQ(camera.params().model, DistortionModel::kPlumbBob);
  ASSERT_EQ(camera.params().coeffs.size(), 5u);
  EXPECT_NEAR(camera.params().coeffs[0], -5.95157442e-04, 1e-9);
  EXPECT_NEAR(camera.params().coeffs[4], 1.82959007e-03, 1e-9);
}

TEST(LoadCamera, ScaredStereoFileGivesTheLeftCamera) {
  ExpectScaredLeft(LoadCamera(Fixture("scared_stereo_calib.json")));
}

TEST(LoadCamera, OpenCvYaml) { ExpectScaredLeft(LoadCamera(Fixture("opencv_camera.yaml"))); }

TEST(LoadCamera, OpenCvJsonWithColumnVector) {
  ExpectScaredLeft(LoadCamera(Fixture("opencv_camera.json")));
}

TEST(LoadCamera, RosCameraInfo) { ExpectScaredLeft(LoadCamera(Fixture("ros_camera_info.yaml"))); }

TEST(LoadCamera, RosEquidistantIsFisheye) {
  const Camera camera = LoadCamera(Fixture("ros_fisheye.yaml"));
  EXPECT_EQ(camera.params().model, DistortionModel::kFisheye);
  EXPECT_EQ(camera.params().coeffs.size(), 4u);
}

TEST(LoadCamera, SaveThenLoadRoundTrips) {
  const Camera original = LoadCamera(Fixture("opencv_camera.yaml"));
  const std::string path =
      testing::ScratchFile("endoscale_calibration_roundtrip", "camera.yaml").string();
  SaveCamera(original, path);
  ExpectScaredLeft(LoadCamera(path));
  std::filesystem::remove(path);
}

void ExpectRejected(const std::string& fixture, const std::string& field,
                    const std::string& detail) {
  try {
    LoadCamera(Fixture(fixture));
    FAIL() << fixture << " was accepted";
  } catch (const InputError& e) {
    const std::string message = e.what();
    EXPECT_THAT(message, HasSubstr(fixture)) << "the message must name the file";
    EXPECT_THAT(message, HasSubstr(field));
    EXPECT_THAT(message, HasSubstr(detail));
  }
}

TEST(LoadCamera, RejectsBadFilesNamingFileAndField) {
  ExpectRejected("bad_negative_fx.yaml", "camera_matrix", "fx must be positive, got -3");
  ExpectRejected("bad_missing_matrix.yaml", "camera_matrix", "missing");
  ExpectRejected("bad_matrix_size.yaml", "camera_matrix", "3x3");
  ExpectRejected("bad_nan.yaml", "camera_matrix", "not finite");
  ExpectRejected("bad_non_numeric.json", "camera_matrix", "non-numeric");
  ExpectRejected("bad_coefficient_count.yaml", "distortion_coefficients", "got 3");
  ExpectRejected("bad_missing_size.yaml", "image_width", "missing");
  ExpectRejected("bad_syntax.yaml", "", "");
  ExpectRejected("does_not_exist.yaml", "", "not found");
}

// What the fuzz targets found in calibration files (fuzz/regressions/calibration and
// dataset_text): OpenCV's YAML parser looping forever, and letting a std::length_error
// through. Each is now this file's InputError, within the parser's deadline.
TEST(LoadCamera, FilesThatBrokeOpenCvsParserAreInputErrors) {
  const char* root = std::getenv("ENDOSCALE_SOURCE_DIR");
  int files = 0;
  for (const char* target : {"calibration", "dataset_text"}) {
    const std::filesystem::path dir =
        std::filesystem::path(root ? root : ".") / "fuzz" / "regressions" / target;
    for (const auto& entry : std::filesystem::directory_iterator(dir)) {
      SCOPED_TRACE(entry.path().string());
      ++files;
      const auto start = std::chrono::steady_clock::now();
      try {
        LoadCamera(entry.path().string());
        ADD_FAILURE() << "loaded";
      } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find(entry.path().filename().string()), std::string::npos)
            << e.what();
      }
      EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(30));
    }
  }
  EXPECT_GE(files, 5);
}

}  // namespace
}  // namespace endoscale
