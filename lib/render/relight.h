#pragma once
// Relighting: the sample's outgoing radiance under an image projected onto it,
//   Lo(xo)_c = sum over xi of Li(xi)_c Rd(xi, xo)_c,
// for measured responses or any factored model (factor::Model), over the sample grid.
//
// The projected image is in projector space; light_on_grid() maps it onto the grid (one
// projector pixel per grid point): either it covers the responses' ROI, which is cut out of
// it, or it is resampled onto the grid as a whole (area averaging). Values are linear: EXR
// as stored, PNG decoded from sRGB (or read as linear values / white level, the way the
// virtual rig's projector reads its patterns).
//
// Units: Li is the light entering per grid texel; a response is the fraction of it leaving
// through each exit texel (responses.h), so Lo is the light leaving per texel, same unit.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>

#include "factor/model.h"
#include "io/exr.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::render {

namespace fs = std::filesystem;

enum class Fit {
  kCrop,    // the image is at projector resolution (at least up to the ROI): cut out the ROI
  kResize,  // the whole image is scaled onto the grid (area average): "project it onto the sample"
};
enum class PngDecode { kSrgb, kLinear };

// "crop" / "resize", "srgb" / "linear"; false for anything else.
bool fit_from_string(const std::string& s, Fit* fit);
bool png_decode_from_string(const std::string& s, PngDecode* decode);
std::string to_string(Fit fit);
std::string to_string(PngDecode decode);

// The sRGB transfer function inverted (IEC 61966-2-1): encoded value in [0, 1] -> linear.
double srgb_to_linear(double v);
double linear_to_srgb(double v);

// Reads a projector-space image as linear RGB: EXR (Y or RGB, linear) or PNG (8 or 16 bit,
// grey, RGB or RGBA; alpha ignored) decoded by `png`. Throws tl::Error naming the file when
// it cannot be read, is of another type, or holds negative or non-finite values.
exr::Image read_light(const fs::path& path, PngDecode png = PngDecode::kSrgb);

// `image` (linear RGB, projector space) on the grid of `info`: W x H x 3.
// Throws tl::Error when `fit` is kCrop and the image does not contain the ROI.
exr::Image light_on_grid(const exr::Image& image, const responses::Info& info, Fit fit);

struct RelightOptions {
  std::size_t block_bytes = std::size_t(32) << 20;  // model rows evaluated at once
};

// Lo over the grid of `model` lit by `light` (W x H x 3, linear, on the grid).
// Memory: one block of model rows plus the W x H image (accumulated in double). Only lit
// points' responses are evaluated where fewer than half of a block's points are lit (sparse
// images), the block's rows through Model::rows otherwise. Deterministic
// whatever the number of threads: each output row is summed by one thread in a fixed order.
// Throws tl::Error when the sizes differ or the light has negative or non-finite values,
// errors of the model (damaged file) as they are, tl::Cancelled when `progress` stops it.
exr::Image relight(const factor::Model& model, const exr::Image& light,
                   const RelightOptions& opt = {}, const Progress& progress = {});

// a against reference b (same size and channels): ||a - b|| / ||b|| and the RMSE over every
// pixel and channel, and b's peak. tl::Error when the sizes differ or b is all zero.
struct Comparison {
  double relative_error = 0;
  double rmse = 0;
  double peak = 0;
};
Comparison compare(const exr::Image& a, const exr::Image& b);

// An 8-bit sRGB PNG of `image` for viewing: linear values scaled so that `white` maps to 1
// (0: preview_white(image)), clipped, sRGB-encoded. Written atomically.
void write_preview(const fs::path& path, const exr::Image& image, double white = 0);
// The same picture as an 8-bit OpenCV image (BGR, or grey for one channel).
cv::Mat preview_image(const exr::Image& image, double white = 0);
// The image's 99.5th percentile value (1 for a black image): a preview's white.
double preview_white(const exr::Image& image);
// The value at fraction q (0..1) of `values` in sorted order: index min(n - 1, q n); 0 for none.
double quantile(std::vector<float> values, double q);
// An 8-bit image (grey or BGR) as a PNG file, written atomically (restat).
void write_png(const fs::path& path, const cv::Mat& image);

}  // namespace tl::render
