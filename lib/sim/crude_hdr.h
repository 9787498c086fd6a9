#pragma once
// A crude HDR capture through the virtual rig, for tests and fixtures until hdr-merge and
// black-level are in: per pixel, the longest unsaturated exposure of a short bracket, black
// offset subtracted, divided by the exposure (DN per second); then the black pattern's rate
// subtracted and the result divided by the white cover's white-minus-black rate (flat field), and demosaiced.
// What the chain hdr-merge -> demosaic delivers, minus its noise handling (no per-pixel
// regression, no 99% black-level threshold).

#include <opencv2/core.hpp>
#include <vector>

#include "io/exr.h"
#include "sim/virtual_rig.h"

namespace tl::sim {

struct CrudeHdrOptions {
  std::vector<double> exposures{1.0 / 30, 0.25, 2.0};  // ascending, seconds
  int frames = 1;                                      // averaged per exposure
  double saturation_fraction = 0.9;  // samples above this fraction of saturation are dropped
};

// Shows `pattern` and returns the rate mosaic (CV_32FC1, camera resolution, DN/s, black
// offset removed).
cv::Mat capture_rate(VirtualRig& rig, const cv::Mat& pattern, const CrudeHdrOptions& opt = {});

// (rate - black) / flat per pixel, demosaiced (Malvar) to RGB. `black` is the rate mosaic of
// the black pattern in the same scene, `flat` the white pattern's minus the black pattern's
// on the white cover; pixels whose flat field is below 2% of its 99th percentile (outside the projector's
// image) become 0.
exr::Image flat_fielded_rgb(const cv::Mat& rate, const cv::Mat& black, const cv::Mat& flat,
                            camera::Cfa cfa);

}  // namespace tl::sim
