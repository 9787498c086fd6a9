#pragma once
// How the light leaving the projector's pixels forms the virtual camera's image.
//
// The scene is piecewise constant on the projector's pixels (each a uniformly lit unit
// square). A camera pixel records the radiance weighted by its response s(u - x_c): the
// pixel box convolved with the lens' Gaussian blur of sigma psf_sigma_px (the lens and the
// sensor's anti-aliasing filter; cut at kPsfCutSigmas), s = box ⊗ G_sigma, which integrates
// to 1. So each camera pixel is a fixed weighted sum of projector pixels; the weights depend
// only on the geometry and are computed once:
//  1. Cells: the camera plane is cut into m x m cells per pixel (m = 3 with blur, 1 without),
//     with a margin for the blur. Each cell's footprint (its square mapped into projector
//     space through H^-1, a convex quadrilateral since a homography keeps edges straight) is
//     clipped against every projector pixel it touches: exact box shares. (Within a cell the
//     homography's Jacobian is taken as constant; a rig's perspective changes it by ~1e-4
//     across a pixel.)
//  2. Pixels: a camera pixel's weight for a projector pixel is the sum over the cells of its
//     window of (integral of s over the cell, erf closed form, separable) x (cell's share).
// Without blur this is exact box integration. With blur, a single lit projector pixel's image
// has its centroid at H x to ~0.015 camera pixels, as a real camera's would; a blur-free box
// pixel biases small-spot centroids by up to ~0.08 px (aliasing), which is why real colour
// cameras carry an anti-aliasing filter.

#include <array>
#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "util/types.h"

namespace tl::sim {

// Cells of the camera plane: cell (u, v) covers camera coordinates
// [x0 + u * step, x0 + (u + 1) * step] x [y0 + v * step, y0 + (v + 1) * step].
struct CellGrid {
  Size size;
  double x0 = -0.5, y0 = -0.5, step = 1;
};

struct Footprints {
  CellGrid grid;
  Size projector;
  // Cell c = v * grid.size.w + u owns entries [start[c], start[c + 1]).
  std::vector<std::uint32_t> start;
  std::vector<std::uint32_t> xy;  // projector pixel x | y << 16
  std::vector<float> weight;      // share of the cell's footprint; a cell's shares sum to
                                  // <= 1 (< 1 where the footprint leaves the projector)
};

// Footprints of every cell for `projector_to_camera` (H: x_cam ~ H x_proj). Cells whose
// footprint crosses the horizon see nothing. Deterministic, whatever the thread count.
// The projector may have at most 65536 pixels a side.
Footprints compute_footprints(const cv::Matx33d& projector_to_camera, Size projector,
                              const CellGrid& grid);

// The lens blur is a Gaussian cut at this many sigmas (and renormalised): compact support
// keeps a pixel's weights few (about 8 at the paper's geometry) and the responses of all
// pixels summing to 1, so energy is conserved exactly. Centroids do not move (checked against
// a 4-sigma cut).
constexpr double kPsfCutSigmas = 2.0;

// Integral of the pixel response s = box ⊗ G_sigma (1-d factor; G cut at kPsfCutSigmas) over
// [a, b], in pixels from the pixel's centre. sigma = 0 gives the plain box.
double pixel_response_integral(double a, double b, double sigma);

// Area of the intersection of the convex polygon `quad` (either orientation) with the square
// [x0, x1] x [y0, y1].
double overlap_area(const std::array<cv::Point2d, 4>& quad, double x0, double y0, double x1,
                    double y1);

// The whole image formation for one geometry: built once, applied to every pattern.
class CameraOptics {
 public:
  CameraOptics(const cv::Matx33d& projector_to_camera, Size projector, Size camera,
               double psf_sigma_px);

  // Radiance reaching each camera pixel (weighted by its response) from the light leaving
  // each projector pixel: CV_32FC3 projector resolution -> CV_32FC3 camera resolution.
  cv::Mat image(const cv::Mat& projector_radiance) const;

  int cells_per_pixel() const { return cells_per_pixel_; }
  // Stored weights (8 bytes each), for memory figures.
  std::size_t weights() const { return index_.size(); }
  // Sum of camera pixel (x, y)'s weights: 1 where it sees only projector pixels, less where
  // part of its response falls outside the projector's image.
  double weight_sum(int x, int y) const;
  // Camera pixel (x, y)'s weights: the projector pixels it sees (index y * projector.w + x,
  // row-major) and their weights; the same entries image() sums.
  std::span<const std::uint32_t> pixel_index(int x, int y) const {
    const std::size_t p = std::size_t(y) * camera_.w + x;
    return {index_.data() + start_[p], index_.data() + start_[p + 1]};
  }
  std::span<const float> pixel_weight(int x, int y) const {
    const std::size_t p = std::size_t(y) * camera_.w + x;
    return {weight_.data() + start_[p], weight_.data() + start_[p + 1]};
  }

 private:
  Size camera_, projector_;
  int cells_per_pixel_ = 1;
  // Camera pixel p = y * camera.w + x owns entries [start_[p], start_[p + 1]).
  std::vector<std::uint32_t> start_;
  std::vector<std::uint32_t> index_;  // projector pixel y * projector.w + x
  std::vector<float> weight_;
};

}  // namespace tl::sim
