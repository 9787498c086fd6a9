#include "geometry/dots.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "util/error.h"

namespace tl::geometry {

namespace {

double percentile(std::vector<float> v, double p) {
  if (v.empty()) return 0;
  const std::size_t k = std::min(v.size() - 1, std::size_t(p / 100.0 * double(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(k), v.end());
  return v[k];
}

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

cv::Mat luminance(const exr::Image& image) {
  if (image.channels != 1 && image.channels != 3)
    throw Error("a dot capture must have 1 (Y) or 3 (R, G, B) channels, got " +
                    std::to_string(image.channels),
                "pass the demosaiced RGB EXR or a one-channel EXR");
  cv::Mat y(image.height, image.width, CV_32FC1);
  for (int r = 0; r < image.height; ++r)
    for (int c = 0; c < image.width; ++c) {
      float v = 0;
      for (int k = 0; k < image.channels; ++k) v += image.at(c, r, k);
      y.at<float>(r, c) = v / float(image.channels);
    }
  return y;
}

std::vector<Blob> detect_dots(const cv::Mat& image, const DotDetectOptions& opt) {
  if (image.empty() || image.type() != CV_32FC1)
    throw Error("dot detection needs a one-channel float image", "pass a linear EXR capture");
  if (image.cols < 8 || image.rows < 8)
    throw Error("dot detection needs an image of at least 8x8 pixels, got " +
                    std::to_string(image.cols) + "x" + std::to_string(image.rows),
                "pass the full camera capture");
  std::vector<float> values;
  values.reserve(image.total());
  for (int y = 0; y < image.rows; ++y) {
    const float* row = image.ptr<float>(y);
    for (int x = 0; x < image.cols; ++x)
      if (std::isfinite(row[x])) values.push_back(row[x]);
  }
  const double background = percentile(values, 50);
  const double top = percentile(values, opt.max_percentile);
  if (!(top > background) || !std::isfinite(top))
    throw Error("the dot image has no contrast (median " + std::to_string(background) +
                    ", " + std::to_string(opt.max_percentile) + "th percentile " +
                    std::to_string(top) + ")",
                "check that the capture shows a dot pattern on the white cover");
  const double threshold = background + opt.fraction * (top - background);

  cv::Mat mask(image.size(), CV_8UC1);
  for (int y = 0; y < image.rows; ++y) {
    const float* row = image.ptr<float>(y);
    auto* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < image.cols; ++x) m[x] = std::isfinite(row[x]) && row[x] > threshold;
  }
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(mask, labels, stats, centroids, 8, CV_32S);

  std::vector<Blob> blobs;
  for (int label = 1; label < n; ++label) {
    const int area = stats.at<int>(label, cv::CC_STAT_AREA);
    if (area < opt.min_area) continue;
    const int bx = stats.at<int>(label, cv::CC_STAT_LEFT), by = stats.at<int>(label, cv::CC_STAT_TOP);
    const int bw = stats.at<int>(label, cv::CC_STAT_WIDTH), bh = stats.at<int>(label, cv::CC_STAT_HEIGHT);
    // The blurred rim below the threshold carries part of the dot's light: the centroid is
    // taken over the box grown by a margin, so that rim is weighed in symmetrically; pixels of
    // other components are left out so a close neighbour does not pull the centre.
    const int margin = std::max(2, int(std::ceil(0.5 * std::sqrt(double(area)))));
    const int x0 = std::max(0, bx - margin), y0 = std::max(0, by - margin);
    const int x1 = std::min(image.cols - 1, bx + bw - 1 + margin);
    const int y1 = std::min(image.rows - 1, by + bh - 1 + margin);
    Blob b;
    b.area = area;
    b.touches_border = bx == 0 || by == 0 || bx + bw == image.cols || by + bh == image.rows;
    // The local background is the median of the grown box's outline: vignetting makes the
    // background vary over the image, and the outline lies off the dot.
    std::vector<double> ring;
    for (int x = x0; x <= x1; ++x) {
      for (int y : {y0, y1}) {
        const float v = image.at<float>(y, x);
        if (std::isfinite(v) && labels.at<int>(y, x) == 0) ring.push_back(v);
      }
    }
    for (int y = y0 + 1; y < y1; ++y) {
      for (int x : {x0, x1}) {
        const float v = image.at<float>(y, x);
        if (std::isfinite(v) && labels.at<int>(y, x) == 0) ring.push_back(v);
      }
    }
    const double local_bg = ring.empty() ? background : median(ring);
    double sw = 0, sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const int l = labels.at<int>(y, x);
        if (l != 0 && l != label) continue;
        const double v = image.at<float>(y, x);
        if (!std::isfinite(v)) continue;
        const double w = std::max(0.0, v - local_bg);
        sw += w;
        sx += w * x;
        sy += w * y;
        sxx += w * x * x;
        syy += w * y * y;
        sxy += w * x * y;
      }
    if (!(sw > 0)) continue;
    const double cx = sx / sw, cy = sy / sw;
    const double vxx = sxx / sw - cx * cx, vyy = syy / sw - cy * cy, vxy = sxy / sw - cx * cy;
    const double tr = vxx + vyy, det = vxx * vyy - vxy * vxy;
    const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
    const double l1 = tr / 2 + disc, l2 = std::max(1e-12, tr / 2 - disc);
    b.centre = {cx, cy};
    b.elongation = std::sqrt(l1 / l2);
    blobs.push_back(b);
  }
  return blobs;
}

BlobClasses classify_blobs(const std::vector<Blob>& blobs, double anchor_area_ratio) {
  BlobClasses out;
  std::vector<double> areas;
  for (const auto& b : blobs)
    if (!b.touches_border && b.elongation <= 1.8) areas.push_back(b.area);
  double med = median(areas);
  // Anchors are a handful among dozens of dots, so the first median is a dot's area; the
  // second, over blobs near it only, is not moved by merged or spurious large blobs.
  std::vector<double> near;
  for (double a : areas)
    if (a >= 0.4 * med && a <= 1.8 * med) near.push_back(a);
  if (!near.empty()) med = median(near);
  out.median_area = med;
  for (const auto& b : blobs) {
    if (b.touches_border || b.elongation > 1.8) {
      ++out.rejected;
      continue;
    }
    // Between the two classes the boundary is the geometric mean of their expected areas.
    const double r = b.area / med, split = std::sqrt(std::max(1.0, anchor_area_ratio));
    if (r >= 0.4 && r < std::min(1.8, split))
      out.dots.push_back(b.centre);
    else if (r >= std::max(split, 0.5 * anchor_area_ratio) && r <= 1.6 * anchor_area_ratio)
      out.anchors.push_back(b.centre);
    else
      ++out.rejected;
  }
  return out;
}

}  // namespace tl::geometry
