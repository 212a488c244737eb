#pragma once

#include <opencv2/core/mat.hpp>
#include <vector>

namespace endoscale {

// The pixel count of each label 0..num_labels-1 of a CV_32S label image (as
// cv::connectedComponents writes it), counted by runs of one label along each row: counting
// pixel by pixel chains every increment on the one before (the same counter, through
// memory), and connectedComponentsWithStats costs several times the labelling itself.
std::vector<int> ComponentAreas(const cv::Mat& labels, int num_labels);

}  // namespace endoscale
