#pragma once
// Light transport through a sample described by its responses: the outgoing radiance
//   Lo(xo) = sum over xi of Li(xi) Rd(xi, xo)
// for any light image Li. The virtual rig renders the sample with it, relight reuses it.

#include <opencv2/core.hpp>

#include "responses/responses.h"
#include "util/progress.h"

namespace tl::responses {

// `light`: CV_32FC3 (RGB, not BGR), the light falling on each projector pixel, at any size
// that contains info.roi. Returns CV_32FC3 of the same size: the light leaving each projector
// pixel. Only grid points (inside roi) scatter; everything else absorbs. Lit rows are read
// from `rd` in blocks; rows whose light is all zero are skipped, so sparse patterns are fast.
cv::Mat exitance(const Reader& rd, const cv::Mat& light, const Progress& progress = {});

}  // namespace tl::responses
