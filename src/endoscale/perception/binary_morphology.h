#pragma once

// Dilation, erosion, opening and closing of a binary mask by a disc, bit-parallel.
//
// The disc is OpenCV's: cv::getStructuringElement(cv::MORPH_ELLIPSE, (2r + 1, 2r + 1)), and
// pixels outside the image are neutral (cv::morphologyEx's default border), so every result
// here equals cv::morphologyEx's pixel for pixel (tested). Why not call OpenCV: for a
// non-rectangular element it takes the maximum over every element pixel, about 130 passes at
// r = 6, which cost the colour segmenter a third of its time at 640x512. Here rows are packed
// 64 pixels to a word and the disc is taken apart into its rows: with w(dy) the half-width of
// the disc's row dy,
//   dilate(M)(y, x) = OR over dy in [-r, r] of H_w(dy)(y + dy, x),
//   H_w = M | (M << 1) | (M >> 1) | ... | (M << w) | (M >> w)   (shifts along the row),
// and erode(M) = NOT dilate(NOT M), with the outside cleared after the complement.
//
// Input: CV_8U, any non-zero pixel is set. Output: CV_8U, 255 or 0, the input's size.
// Throws InputError for an empty or non-CV_8U mask or a negative radius; radius 0 returns
// the mask as 255 / 0.

#include <opencv2/core/mat.hpp>

namespace endoscale {

cv::Mat DilateDisk(const cv::Mat& mask, int radius);
cv::Mat ErodeDisk(const cv::Mat& mask, int radius);
cv::Mat OpenDisk(const cv::Mat& mask, int radius);   // erosion, then dilation
cv::Mat CloseDisk(const cv::Mat& mask, int radius);  // dilation, then erosion
// CloseDisk(OpenDisk(mask, open_radius), close_radius) in place, packed once.
void OpenThenCloseDisk(cv::Mat& mask, int open_radius, int close_radius);

}  // namespace endoscale
