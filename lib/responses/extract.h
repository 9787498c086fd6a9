#pragma once
// extract-responses: the measured Rd from the grid-pattern captures (Peers et al. 2006,
// section 4), rectified into projector (sample) space, white balanced.
//
// What the input images hold: one linear RGB EXR per grid pattern, HDR, black-subtracted and
// flat-fielded (hdr-merge -> demosaic), so a camera pixel's value is the radiance it sees
// divided by the radiance the white cover sends it under full white. The white cover of
// albedo a under the projector's light L sends a L; a sample lit at xi alone sends, from
// projector pixel xo, L(xi) Rd(xi, xo) (responses.h5: Rd is the fraction of the light entering
// at xi that leaves through xo). Since L varies slowly (vignetting) L(xi) = L(xo) within a
// window, so the image at the camera point H xo reads Rd(xi, xo) / a, per colour channel, with
// the projector's colour divided out by the flat field.
//
// Those values are radiances (intensive: per unit area), not energies per camera pixel: a
// projector pixel whose image covers J camera pixels (J = |det dH|) sends J times the light of
// a camera pixel's worth of area, but each of those camera pixels reads the same radiance. So
// the radiance is resampled, not summed: a response value is the mean of the image over the
// footprint H(square xo) of the exit pixel, approximated by s x s bilinear samples at points
// of the projector pixel mapped through H. Averaging over the footprint keeps the camera/
// projector area ratio out of the result (a sum of camera pixels would need dividing by J);
// the camera's own blur (pixel box and lens) remains, as in any measurement.
//
// White balance multiplies channel c by gain[c]; with gain = reference / white (white: the
// white pattern's image on the cover, averaged over the ROI's footprint; reference: the
// cover's albedo), the result is Rd. A hand-given gain replaces that.
//
// Memory: grid pattern (ox, oy) lights the points (ox + i S, oy + j S), so the S patterns
// sharing oy fill exactly the output rows oy, oy + S, ...; those rows are buffered (in chunks
// that fit the budget; a chunk re-reads its S images) and written when their patterns are done.
// So in flight: one image and at most `memory_budget` bytes of rows.

#include <array>
#include <cstddef>
#include <functional>
#include <opencv2/core.hpp>

#include "acquire/patterns.h"
#include "geometry/homography.h"
#include "io/exr.h"
#include "responses/responses.h"
#include "util/progress.h"
#include "util/types.h"

namespace tl::responses {

// Mean of each channel of `white` (RGB) over the camera pixels whose centres map (through
// H^-1) into `roi`. Throws tl::Error for a non-RGB image, one of another size than the
// calibration's camera, or no pixel inside the ROI.
std::array<double, 3> mean_white(const exr::Image& white, const geometry::Calibration& cal, Rect roi);

// gain[c] = reference[c] / white[c]. Throws tl::Error for a white that is not positive.
std::array<double, 3> white_balance_gains(const std::array<double, 3>& white,
                                          const std::array<double, 3>& reference);

struct ExtractOptions {
  int kernel_size = 0;  // K, odd, <= the grid spacing
  int supersample = 3;  // s x s bilinear samples per exit pixel (1: its centre)
  std::array<double, 3> white_balance{1, 1, 1};
  double pixel_pitch_mm = 0.1;
  std::size_t memory_budget = std::size_t(512) << 20;  // bytes of buffered output rows
  // False with a message for an even or non-positive K, supersample < 1, pitch <= 0.
  bool IsValid(std::string* error) const;
};

struct ExtractStats {
  int points = 0;        // grid points in the ROI
  int valid = 0;         // of which measured (window inside the camera image)
  int images_read = 0;   // image reads (patterns times passes)
  int chunks = 0;        // row chunks buffered
};

// Returns the capture of one grid pattern (RGB, camera resolution). Throws what it throws.
using ImageSource = std::function<exr::Image(const acquire::Pattern&)>;

// The Info of the responses extract_responses() writes: the pattern set's ROI, K, pitch, gains.
Info extract_info(const acquire::PatternSet& set, const ExtractOptions& opt);

// Extracts every response of the pattern set's ROI into `out` (opened with extract_info()).
//   [in]  set    its grid patterns must light every ROI pixel exactly once
//   [in]  cal    the homography; its projector and camera sizes must match set and images
// Throws tl::Error for a set that does not cover the ROI, K above the spacing, an image of the
// wrong size or channel count, and what `source` throws (e.g. a missing file).
ExtractStats extract_responses(const acquire::PatternSet& set, const geometry::Calibration& cal,
                               const ImageSource& source, Writer& out, const ExtractOptions& opt,
                               const Progress& progress = {});

struct Comparison {
  int points = 0;  // points valid in both
  double median = 0, p95 = 0, mean = 0;  // of ||R - T|| / ||T|| per response
  double energy_median = 0, energy_p95 = 0;  // of |sum R - sum T| / sum T per channel
};

// Per-response relative error of `measured` against `truth` (same grid and K; tl::Error
// otherwise), over points valid in both, read row by row.
Comparison compare(const Reader& measured, const Reader& truth);

}  // namespace tl::responses
