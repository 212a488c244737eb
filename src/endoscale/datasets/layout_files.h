#pragma once

// What the dataset readers (dataset_readers.cc: conversion for eval) and the training lists
// (training_sequences.cc) both need of SCARED's and Hamlyn's files. Internal to the datasets
// target: not installed.

#include <filesystem>
#include <initializer_list>
#include <opencv2/core/mat.hpp>
#include <string>
#include <vector>

#include "endoscale/core/camera.h"

namespace endoscale::datasets_internal {

// The subfolders of `dir` whose names start with `prefix`, sorted; empty when `dir` is not a
// folder.
std::vector<std::filesystem::path> SubfoldersStartingWith(const std::filesystem::path& dir,
                                                          const std::string& prefix);

// The first of `names` that is a folder under `dir`; empty when none is.
std::filesystem::path FirstFolder(const std::filesystem::path& dir,
                                  std::initializer_list<const char*> names);

// The z channel of a (H, W, 3) float point map (SCARED's, mm in the left camera): the one
// positive wherever a point is known (OpenCV may hand the channels over as x y z or z y x). 0
// where no point is known or it is not finite. Throws InputError naming `source` for another
// type.
cv::Mat DepthFromPointMap(const cv::Mat& points, const std::string& source);

// Hamlyn's intrinsics.txt: the rectified left camera's K, 3x3 or 3x4 (its first three columns),
// numbers separated by spaces or commas, for images of width x height. Throws InputError naming
// the file when it is missing or is not such a matrix.
CameraParams ReadHamlynIntrinsics(const std::string& path, int width, int height);

}  // namespace endoscale::datasets_internal
