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
// cv::findHomography with RANSAC drops wrong matches, and Ceres refines the 8 parameters
// (H(2,2) = 1) by the Huber-robust reprojection error in camera pixels.
//
// Coordinates: x_cam ~ H x_proj, pixel (i, j) has its centre at (i, j) on both sides.

#include <filesystem>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/patterns.h"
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

struct FitOptions {
  double ransac_px = 1.0;   // RANSAC inlier threshold, camera pixels
  double huber_px = 0.5;    // scale of the Huber loss of the refinement, camera pixels
  int min_points = 8;       // fewer inliers than this is an error
  int max_iterations = 100; // Ceres iterations
};

struct PatternFit {
  std::string id;
  int inliers = 0;  // correspondences used in the refinement
  int total = 0;    // correspondences found
  int expected = 0;
};

struct HomographyFit {
  cv::Matx33d h = cv::Matx33d::eye();      // projector -> camera, H(2,2) = 1
  cv::Matx33d h_inv = cv::Matx33d::eye();  // camera -> projector, H^-1(2,2) = 1
  double rms_px = 0;  // RMS reprojection residual over the inliers, camera pixels
  double max_px = 0;  // largest inlier residual
  int inliers = 0, total = 0;
  int ceres_iterations = 0;
  std::vector<PatternFit> patterns;
};

// Fits H to the matches of all patterns together.
// Throws tl::Error when fewer than opt.min_points correspondences survive RANSAC, or when
// their projector positions are (nearly) collinear (the homography is then undetermined).
HomographyFit fit_homography(const std::vector<PatternMatch>& matches, const FitOptions& opt = {});

// Maps a point through a homography.
cv::Point2d apply(const cv::Matx33d& h, cv::Point2d p);

// How far two projector -> camera mappings disagree: the distance in camera pixels between
// their images of a (steps + 1) x (steps + 1) grid of points spanning `roi` (corners included).
struct MappingError {
  double rms_px = 0, max_px = 0;
  int points = 0;
};
MappingError compare_mappings(const cv::Matx33d& fitted, const cv::Matx33d& truth, Rect roi,
                              int steps = 16);

// A homography file (homography/1, docs/formats.md) as later tools read it.
struct Calibration {
  cv::Matx33d h = cv::Matx33d::eye();      // projector -> camera
  cv::Matx33d h_inv = cv::Matx33d::eye();  // camera -> projector
  Size projector, camera;
};

// The kind-specific fields of homography/1: "projector", "camera", "homography", "inverse".
void to_json(const Calibration& c, io::Json& out);
// Reads and checks a homography/1 file: tl::Error naming it for a wrong kind, a missing or
// malformed field, a singular matrix or an inverse that does not invert it.
Calibration read_calibration(const fs::path& path);

}  // namespace tl::geometry
