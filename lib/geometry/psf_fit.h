#pragma once
// The system's blur estimated from the dot calibration captures on the white cover.
//
// The cover scatters nothing below its surface, so the image of a dot pattern is the
// pattern's light seen through the camera model (camera/optics.h): each projector pixel's
// light spread by the projector's defocus, carried through its footprint under the fitted
// mapping, integrated over each camera pixel's response. What is unknown is the blur
// (camera/psf.h): the core's sigma at the centre and its growth towards the corners, the
// halo's weight and sigma, and the projector's defocus. fit_psf() renders, for candidate
// parameters, a patch of camera pixels around each of a spread of dots, exactly as the model
// would (footprints computed once per patch; the blur by separable sums over the patch's
// cells), and Ceres fits the parameters to the flat-fielded HDR mosaics of the captures with
// each dot's own amplitude per colour and background solved in closed form (variable
// projection; the flat field leaves a different scale per colour). The mosaics are used as
// they are, every pixel on its own colour: a demosaic's interpolation of a sharp dot is not
// the camera's blur.
//
// The camera's blur and the projector's defocus both widen a dot; at a camera that resolves
// the projector pixels (2 or more camera pixels per projector pixel) their shapes differ (the
// defocus acts on the projector's grid), at coarser sampling they trade against each other,
// and what the responses need, the system's width (camera/psf.h: system_width), is still well
// determined.

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/patterns.h"
#include "camera/cfa.h"
#include "camera/lens.h"
#include "camera/psf.h"
#include "io/manifest.h"

namespace tl::geometry {

// One dots pattern's capture on the white cover.
struct DotCapture {
  const acquire::Pattern* pattern = nullptr;  // a PatternKind::kDots pattern
  cv::Mat mosaic;  // CV_32FC1 camera resolution: black-subtracted, flat-fielded HDR mosaic
  camera::Cfa cfa = camera::Cfa::kMono;  // the mosaic's layout
  std::string name;                      // for messages (the file)
};

struct PsfFitOptions {
  int max_dots = 240;        // dots used, spread evenly over the frame (all when fewer)
  bool fit_growth = true;    // the core's growth towards the corners
  bool fit_halo = true;      // a halo beside the core
  bool fit_defocus = true;   // the projector's defocus
  int max_iterations = 100;  // Ceres iterations
  // The relative RMS residual ||data - model|| / ||data|| over the patches above which the fit
  // is an error: the model does not describe the captures (dots out of focus beyond the
  // model, a moving or non-diffuse cover, a wrong mapping).
  double max_residual = 0.15;
  bool IsValid(std::string* error) const;
};

struct PsfFit {
  camera::Psf psf;
  double defocus_px = 0;   // projector pixels
  int dots = 0;            // dots fitted
  int pixels = 0;          // mosaic pixels in their patches
  double residual = 0;     // relative RMS residual ||data - model|| / ||data||
  double noise_floor = 0;  // the same residual the captures' noise alone would leave
                           // (estimated from the patches' background pixels)
  int iterations = 0;
  double scale = 1;  // camera pixels per projector pixel (linear) at the centre
  // The system's RMS width (camera/psf.h: system_width) at the centre and in the corners.
  double width_centre_px = 0, width_corner_px = 0;
};

// Fits the blur to the captures under `mapping` (homography-fit's).
// Throws tl::Error naming the capture for one that is not CV_32FC1 at the mapping's camera
// size, a pattern that is not a dots pattern, too few dots inside the frame (fewer than 8),
// captures without signal, a fit that does not converge, or a residual above
// opt.max_residual.
PsfFit fit_psf(const std::vector<DotCapture>& captures, const camera::Mapping& mapping,
               const PsfFitOptions& opt = {});

// The renderer fit_psf() uses, for tests: the noise-free image of `pattern_image` (projector
// resolution, any type, values / white_level) through `mapping`, `psf` and `defocus_px` at
// the camera pixels [x0, x0 + w) x [y0, y0 + h), CV_64FC1.
cv::Mat render_patch(const cv::Mat& pattern_image, double white_level,
                     const camera::Mapping& mapping, const camera::Psf& psf, double defocus_px,
                     Rect camera_patch);

// psf/1 (docs/formats.md): the kind-specific fields "psf" {sigma_px, growth, halo_weight,
// halo_sigma_px}, "defocus_px", "camera", "projector"; and back, with every value checked
// (tl::Error naming the file).
struct PsfModel {
  camera::Psf psf;
  double defocus_px = 0;
};
void to_json(const PsfModel& m, io::Json& out);
PsfModel read_psf_model(const std::filesystem::path& path);

}  // namespace tl::geometry
