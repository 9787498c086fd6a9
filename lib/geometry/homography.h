#pragma once
// The projector -> camera homography from dot calibration patterns on the white cover
// (Peers et al. 2006, section 4: dot centres vs their known projector positions, a robust
// fit, refined by minimising the reprojection error).
//
// Per dot pattern, match_dots() detects the dots (geometry/dots.h), identifies the L of four
// anchors, which fixes rotation, scale and mirroring (a similarity, tried over every
// assignment of the four blobs and both handednesses), predicts every lattice dot from it,
// assigns detected dots to predictions one-to-one within a distance gate, and grows the match
// outwards from the anchors, refitting a homography as it goes so that tilt does not push far
// dots out of the gate. fit_homography() then takes the matches of all patterns together:
// cv::findHomography with RANSAC (at a gate wide enough for the lens's bending) drops wrong
// matches, Ceres refines the 8 parameters of H (H(2,2) = 1) jointly with the lens
// distortion (camera/lens.h: k1, k2, p1, p2) by the Huber-robust reprojection error in camera
// pixels, the inliers are taken again under the whole model at the RANSAC threshold, and the
// fit is repeated on them.
//
// Coordinates: x_cam = distort(H x_proj), pixel (i, j) has its centre at (i, j) on both sides.

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/patterns.h"
#include "camera/lens.h"
#include "io/manifest.h"
#include "util/types.h"

namespace tl::geometry {

namespace fs = std::filesystem;

struct Correspondence {
  cv::Point2d projector;  // the dot's centre, projector pixels
  cv::Point2d camera;     // its detected centre, camera pixels
};

struct PatternMatch {
  std::string id;  // the pattern's id ("dots-0")
  std::vector<Correspondence> matches;
  int expected = 0;  // dots + anchors the pattern holds
  int detected = 0;  // blobs kept as dots or anchors
  int rejected = 0;  // blobs of the wrong size or shape
};

struct MatchOptions {
  // A detected dot is assigned to a predicted one closer than gate x the dot spacing (in
  // camera pixels). Below one half, so that a dot can never be taken for its neighbour.
  double gate = 0.3;
};

// Matches the dots of one dots pattern in its camera image.
//   [in]  pattern  a PatternKind::kDots pattern (centres and anchors in projector pixels)
//   [in]  image    CV_32FC1 linear capture of the pattern on the white cover
// Throws tl::Error naming the pattern when fewer than 4 anchors are found, when they do not
// form the pattern's L, or the pattern is not a dots pattern.
PatternMatch match_dots(const acquire::Pattern& pattern, const cv::Mat& image,
                        const MatchOptions& opt = {});

// Which lens distortion coefficients the fit estimates (the others stay 0).
enum class LensModel { kNone, kRadial, kBrown };  // none; k1, k2; k1, k2, p1, p2
const char* lens_model_name(LensModel m);          // "none", "radial", "brown"
LensModel parse_lens_model(const std::string& name);  // tl::Error for anything else

struct FitOptions {
  double ransac_px = 1.0;   // inlier threshold under the whole model, camera pixels
  // The first RANSAC, under a homography alone, needs a gate wide enough for the lens's
  // bending (k1 = -0.1 moves a corner of the frame by several pixels): this fraction of the
  // camera's half-diagonal, at least ransac_px.
  double first_gate = 0.03;
  double huber_px = 0.5;    // scale of the Huber loss of the refinement, camera pixels
  int min_points = 8;       // fewer inliers than this is an error
  int max_iterations = 200; // Ceres iterations
  LensModel lens = LensModel::kBrown;
  // An RMS residual above this (camera pixels) is an error: dot centroids on a diffuse
  // cover land within a few hundredths of a pixel, so a residual this large means a model
  // that does not fit (a moved cover, a curved one, more distortion than the model holds).
  double max_rms_px = 0.5;
  bool IsValid(std::string* error) const;
};

struct PatternFit {
  std::string id;
  int inliers = 0;  // correspondences used in the refinement
  int total = 0;    // correspondences found
  int expected = 0;
};

struct HomographyFit {
  camera::Mapping mapping;  // H, H^-1, the lens distortion; the sizes given to the fit
  double rms_px = 0;  // RMS reprojection residual over the inliers, camera pixels
  double max_px = 0;  // largest inlier residual
  double p95_px = 0;  // 95th percentile of the inliers' residuals
  int inliers = 0, total = 0;
  int ceres_iterations = 0;
  std::vector<PatternFit> patterns;
};

// Fits the mapping to the matches of all patterns together.
//   [in] projector, camera  the sizes (the lens frame is the camera's, camera/lens.h)
// Throws tl::Error when fewer than opt.min_points correspondences survive RANSAC, when their
// projector positions are (nearly) collinear (the homography is then undetermined), when the
// refinement does not converge or its RMS residual exceeds opt.max_rms_px.
HomographyFit fit_homography(const std::vector<PatternMatch>& matches, Size projector, Size camera,
                             const FitOptions& opt = {});

// A homography file as later tools read it: homography/2 (docs/formats.md) holds the lens
// distortion beside H; homography/1 (written before) reads as distortion-free.
using Calibration = camera::Mapping;

using camera::pinhole;

// The kind-specific fields of homography/2: "projector", "camera", "homography", "inverse",
// "distortion" {k1, k2, p1, p2, "frame": "centre, width-normalised"}.
void to_json(const Calibration& c, io::Json& out);
// Reads and checks a homography/1 or /2 file: tl::Error naming it for a wrong kind, a missing
// or malformed field, a singular matrix, an inverse that does not invert it or a distortion
// out of range.
Calibration read_calibration(const fs::path& path);

}  // namespace tl::geometry
