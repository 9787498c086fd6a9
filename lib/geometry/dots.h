#pragma once
// Detection of the calibration dots (acquire/patterns.h) in a camera image.
//
// A dot pattern on the white cover is a lattice of small bright discs and four larger anchor
// discs on a dark background. detect_dots() finds the blobs and their sub-pixel centres;
// classify_blobs() tells dots from anchors and drops blobs whose area or shape does not fit a
// projected disc (specks of noise, two dots merged, a dot cut by the image border).
//
// Pixel coordinates follow sim/rig.h: pixel (i, j) has its centre at (i, j).

#include <opencv2/core.hpp>
#include <vector>

#include "io/exr.h"

namespace tl::geometry {

// The brightness dot detection works on: a one-channel (Y) image as it is, an RGB image as
// the mean of its channels (the dots are white, so every channel sees them). CV_32FC1.
// Throws tl::Error for another channel count.
cv::Mat luminance(const exr::Image& image);

struct Blob {
  cv::Point2d centre;   // intensity-weighted centroid, background subtracted (camera pixels)
  double area = 0;      // pixels above the threshold
  double elongation = 1;  // sqrt of the ratio of the second-moment eigenvalues (1: round)
  bool touches_border = false;
};

struct DotDetectOptions {
  // Threshold = background + fraction * (robust maximum - background), where the background
  // is the image's median (the dots cover a few percent of the image) and the robust maximum
  // its `max_percentile` (so one hot pixel does not set it). 0.35 keeps the dimmest dots of a
  // vignetted image above the threshold with room for noise.
  double fraction = 0.35;
  double max_percentile = 99.7;
  int min_area = 3;  // smaller components are noise
};

// Finds the bright blobs of `image` (CV_32FC1, linear).
//   [in]  image  any size >= 8 x 8; non-finite values count as background
//   [out] the blobs in raster order of their first pixel (deterministic)
// Throws tl::Error for an empty or non-CV_32FC1 image or one without contrast (flat).
std::vector<Blob> detect_dots(const cv::Mat& image, const DotDetectOptions& opt = {});

struct BlobClasses {
  std::vector<cv::Point2d> dots;     // regular dots kept
  std::vector<cv::Point2d> anchors;  // the larger anchor dots
  int rejected = 0;                  // blobs of the wrong area or shape
  double median_area = 0;            // of all blobs kept as candidates
};

// Splits blobs into regular dots and anchors. With m the median area and
// q = sqrt(anchor_area_ratio) (anchor_area_ratio = (anchor radius / dot radius)^2), a regular
// dot has an area in [0.4, min(1.8, q)) x m, an anchor in [max(q, 0.5 ratio), 1.6 ratio] x m; blobs elongated beyond 1.8 or
// touching the border are rejected. The median is taken over the blobs in the dot range
// first, so a few large spurious blobs do not move it.
BlobClasses classify_blobs(const std::vector<Blob>& blobs, double anchor_area_ratio);

}  // namespace tl::geometry
