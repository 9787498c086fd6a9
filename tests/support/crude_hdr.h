#pragma once
// A crude HDR capture through the virtual rig, for tests and fixtures that need captures
// without running the acquisition tools: per pixel, the longest unsaturated exposure of a short
// bracket, black offset subtracted, divided by the exposure (DN per second); then the black
// pattern's rate subtracted and the result divided by the white cover's white-minus-black rate
// (flat field), and demosaiced. What the chain hdr-merge -> demosaic delivers, minus its noise
// handling (no per-pixel regression, no 99% black-level threshold).

#include <algorithm>
#include <iterator>
#include <opencv2/core.hpp>
#include <vector>

#include "demosaic/demosaic.h"
#include "io/exr.h"
#include "sim/virtual_rig.h"

namespace tl::test_support {

struct CrudeHdrOptions {
  std::vector<double> exposures{1.0 / 30, 0.25, 2.0};  // ascending, seconds
  int frames = 1;                                      // averaged per exposure
  double saturation_fraction = 0.9;  // samples above this fraction of saturation are dropped
};

// Shows `pattern` and returns the rate mosaic (CV_32FC1, camera resolution, DN/s, black
// offset removed).
inline cv::Mat capture_rate(sim::VirtualRig& rig, const cv::Mat& pattern,
                            const CrudeHdrOptions& opt = {});

// (rate - black) / flat per pixel, demosaiced (Malvar) to RGB. `black` is the rate mosaic of
// the black pattern in the same scene, `flat` the white pattern's minus the black pattern's
// on the white cover; pixels whose flat field is below 2% of its 99th percentile (outside the
// projector's image) become 0.
inline exr::Image flat_fielded_rgb(const cv::Mat& rate, const cv::Mat& black, const cv::Mat& flat,
                                   camera::Cfa cfa);

inline cv::Mat capture_rate(sim::VirtualRig& rig, const cv::Mat& pattern,
                            const CrudeHdrOptions& opt) {
  const auto& cam = rig.options().camera;
  rig.show(pattern);
  const int w = cam.resolution.w, h = cam.resolution.h;
  cv::Mat rate(h, w, CV_32FC1, cv::Scalar(0));
  cv::Mat done(h, w, CV_8UC1, cv::Scalar(0));
  const double limit = opt.saturation_fraction * cam.saturation();
  // Longest exposure first: each pixel keeps the longest one at which it is not saturated.
  for (auto it = opt.exposures.rbegin(); it != opt.exposures.rend(); ++it) {
    rig.set_exposure(*it);
    std::vector<double> sum(std::size_t(w) * h, 0), top(std::size_t(w) * h, 0);
    double t = 0;
    for (int k = 0; k < opt.frames; ++k) {
      const acquire::Frame f = rig.grab();
      t = f.exposure_s;
      for (std::size_t i = 0; i < sum.size(); ++i) {
        sum[i] += f.pixels[i];
        top[i] = std::max<double>(top[i], f.pixels[i]);
      }
    }
    const bool shortest = std::next(it) == opt.exposures.rend();
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const std::size_t i = std::size_t(y) * w + x;
        if (done.at<std::uint8_t>(y, x) || (top[i] > limit && !shortest)) continue;
        rate.at<float>(y, x) = float((sum[i] / opt.frames - cam.black_offset_dn) / t);
        done.at<std::uint8_t>(y, x) = 1;
      }
  }
  return rate;
}

inline exr::Image flat_fielded_rgb(const cv::Mat& rate, const cv::Mat& black, const cv::Mat& flat,
                                   camera::Cfa cfa) {
  const int w = rate.cols, h = rate.rows;
  std::vector<float> mosaic(std::size_t(w) * h);
  // Camera pixels outside the projector's image see no light at all: their flat field is
  // noise, and dividing by it would make bright specks. Below 2% of a bright flat: 0.
  std::vector<float> values(flat.begin<float>(), flat.end<float>());
  std::nth_element(values.begin(), values.begin() + std::ptrdiff_t(values.size() * 99 / 100),
                   values.end());
  const double floor = 0.02 * values[values.size() * 99 / 100];
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double ff = flat.at<float>(y, x);
      mosaic[std::size_t(y) * w + x] =
          ff > floor ? float((double(rate.at<float>(y, x)) - black.at<float>(y, x)) / ff) : 0.0f;
    }
  exr::Image out(w, h, 3);
  demosaic::demosaic(mosaic.data(), w, h, cfa, out.pixels.data());
  out.attributes["source_cfa"] = camera::cfa_name(cfa);  // as demosaic_image records it
  return out;
}

}  // namespace tl::test_support
