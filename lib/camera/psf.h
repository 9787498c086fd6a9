#pragma once
// The blur of a projector-camera system: what one point of light becomes on the sensor.
//
// Two parts, both energy-conserving:
//  - the camera's point spread (lens, anti-aliasing filter, sensor diffusion), in camera
//    pixels: a Gaussian core whose sigma grows towards the corners, plus a wider Gaussian halo
//    holding a fraction w of the light,
//      psf(u; r) = (1 - w) G(u; s(r)) + w G(u; s_h),   s(r) = s0 (1 + g r^2),
//    r the distance from the image centre over the half-diagonal (1 in the corners); every
//    Gaussian is cut at kPsfCutSigmas and renormalised, so each pixel's response has compact
//    support and the responses of all pixels sum to 1 everywhere.
//  - the projector's defocus: the light of one projector pixel lands on the scene spread by a
//    Gaussian of sigma d projector pixels. On the projector's grid that is the separable
//    kernel defocus_taps(d): tap k is the share of a pixel's light (its unit box blurred by the
//    Gaussian) that falls on the pixel k away.
// A camera pixel's response s = box (x) psf; camera/optics.h integrates it over each cell of
// the camera plane and each projector pixel's footprint.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "util/types.h"

namespace tl::camera {

// The Gaussians are cut at this many sigmas (and renormalised): compact support keeps a
// pixel's weights few (about 8 at the paper's geometry with a core alone) and energy exactly
// conserved. Centroids do not move (checked against a 4-sigma cut).
constexpr double kPsfCutSigmas = 2.0;

struct Psf {
  double sigma_px = 0;       // s0: the core's sigma at the image centre (0: the pixel box)
  double growth = 0;         // g: the core's sigma is s0 (1 + g r^2)
  double halo_weight = 0;    // w: the halo's share of the light, [0, 0.5]
  double halo_sigma_px = 0;  // s_h

  bool operator==(const Psf&) const = default;
  double sigma_at(double r) const { return sigma_px * (1 + growth * r * r); }
  // The largest sigma anywhere on the frame (r <= 1): how far a pixel's response reaches.
  double reach_sigma() const;
  // False with a message for negative or non-finite values, a core above 5 px, growth beyond
  // [-0.5, 2], a halo weight beyond [0, 0.5], a halo not wider than the core, or one above
  // 8 px.
  bool IsValid(std::string* error) const;
};

// Integral over [a, b] (pixels from the pixel's centre) of the 1-d pixel response
// box (x) G_sigma, G cut at kPsfCutSigmas. sigma = 0 gives the plain box.
double pixel_response_integral(double a, double b, double sigma);

// The pixel response box (x) G_sigma integrated over each cell of a pixel's window along one
// axis: `cells` cells per pixel, the window spanning the pixel and `margin` pixels on either
// side ((2 margin + 1) cells values, the first cell starting at -1/2 - margin). Normalised to
// sum to 1 (it does up to rounding; dividing makes a flat field exactly flat).
std::vector<double> window_taps(double sigma, int margin, int cells);

// The variance (pixels^2) of a Gaussian of `sigma` cut at kPsfCutSigmas and renormalised.
double cut_variance(double sigma);

// The RMS width (per axis, pixels) of the camera's point spread at radius r, box excluded:
// sqrt((1 - w) cut_variance(s(r)) + w cut_variance(s_h)).
double psf_width(const Psf& psf, double r);

// The system's blur seen by the camera at radius r: the camera's point spread and the
// projector's defocus, which the camera sees magnified by `scale` (camera pixels per
// projector pixel, linear): sqrt(psf_width^2 + d^2 scale^2), box excluded.
double system_width(const Psf& psf, double defocus_px, double scale, double r);

// Normalised radius of point (x, y) of an image of `size` (a camera's frame, a projector's):
// its distance from the image centre over the half-diagonal, 1 in the corners. The PSF's
// growth and the lenses' vignetting are laid over it.
double frame_radius(Size size, double x, double y);

// The projector's defocus on its own grid: taps[k], k = 0..2n, for offsets k - n; they sum
// to 1. sigma 0 gives {1}.
std::vector<double> defocus_taps(double sigma);

// `light` (a float image of any channel count on the projector's grid) with each pixel's light
// spread by the defocus (separable, zero beyond the image's edge: that light lands off the
// scene), in the same type; sigma 0 returns `light` itself, not a copy.
cv::Mat apply_defocus(const cv::Mat& light, double sigma);

}  // namespace tl::camera
