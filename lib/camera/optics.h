#pragma once
// How the light leaving the projector's pixels forms a camera's image: the forward model the
// virtual rig renders with and the response extraction inverts.
//
// The scene is piecewise constant on the projector's pixels (each a uniformly lit unit
// square). A camera pixel records the radiance weighted by its response s(u - x_c): the
// pixel box convolved with the system's point spread (camera/psf.h: a core that may widen
// towards the corners and a halo), which integrates to 1. So each camera pixel is a fixed
// weighted sum of projector pixels; the weights depend only on the mapping (camera/lens.h:
// homography and lens distortion) and the blur, and are computed once:
//  1. Cells: the camera plane is cut into m x m cells per pixel (m = 3 with blur, 1 without),
//     with a margin for the blur. Each cell's footprint (its corners mapped into projector
//     space through the inverse mapping: a quadrilateral, exact for a homography and within
//     ~1e-5 px for a lens's distortion across a third of a pixel) is clipped against every
//     projector pixel it touches: exact box shares.
//  2. Pixels: a camera pixel's weight for a projector pixel is the sum over the cells of its
//     window of (integral of s over the cell, erf closed form, separable per Gaussian) x
//     (cell's share).
//  3. Projector defocus (optional): each pixel's weights convolved with the defocus kernel
//     on the projector grid, for a model of the light as the camera sees it leave a defocused
//     projector's pixels (the virtual rig blurs the light itself instead: a sample scatters it
//     after the blur).
// Without blur this is exact box integration. With blur, a single lit projector pixel's image
// has its centroid at the mapped point to ~0.015 camera pixels, as a real camera's would; a
// blur-free box pixel biases small-spot centroids by up to ~0.08 px (aliasing), which is why
// real colour cameras carry an anti-aliasing filter.

#include <array>
#include <cstdint>
#include <filesystem>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

#include "camera/lens.h"
#include "camera/psf.h"
#include "util/types.h"

namespace tl::camera {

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

// Footprints of every cell through `mapping` (camera -> projector by its inverse). Cells whose
// footprint crosses the horizon see nothing. Deterministic, whatever the thread count.
// The projector may have at most 65536 pixels a side.
Footprints compute_footprints(const Mapping& mapping, const CellGrid& grid);

// Area of the intersection of the convex polygon `quad` (either orientation) with the square
// [x0, x1] x [y0, y1].
double overlap_area(const std::array<cv::Point2d, 4>& quad, double x0, double y0, double x1,
                    double y1);

// The whole image formation for one geometry: built once, applied to every pattern.
class CameraOptics {
 public:
  // Throws tl::Error for an invalid PSF or a negative defocus (sigma in projector pixels).
  CameraOptics(const Mapping& mapping, const Psf& psf, double defocus_px = 0);

  // The same model through a cache folder: read from `cache_dir` when an earlier build of this
  // mapping, PSF and defocus is there (the file is named by their hash and checked against
  // it), else built and written there atomically (a folder that cannot be written is only not
  // used). Bit-identical to building it. For the virtual rig, whose every capture process
  // would otherwise spend most of its time here; an empty `cache_dir` just builds.
  static CameraOptics cached(const Mapping& mapping, const Psf& psf, double defocus_px,
                             const std::filesystem::path& cache_dir);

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
  bool operator==(const CameraOptics&) const = default;
  std::span<const float> pixel_weight(int x, int y) const {
    const std::size_t p = std::size_t(y) * camera_.w + x;
    return {weight_.data() + start_[p], weight_.data() + start_[p + 1]};
  }

 private:
  CameraOptics() = default;

  Size camera_, projector_;
  int cells_per_pixel_ = 1;
  // Camera pixel p = y * camera.w + x owns entries [start_[p], start_[p + 1]).
  std::vector<std::uint32_t> start_;
  std::vector<std::uint32_t> index_;  // projector pixel y * projector.w + x
  std::vector<float> weight_;
};

}  // namespace tl::camera
