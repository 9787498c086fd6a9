#pragma once
// Where a projector pixel lands in the camera: the pinhole image H x_proj of a planar scene,
// bent by the lens (Brown-Conrady distortion). One model for the virtual rig that renders
// through it, the calibration that estimates it and every stage that reads images through it.
//
// Distortion acts on the ideal camera point x (pixels) about the image centre c, in
// coordinates normalised by the camera's width W (OpenCV's coefficients for a lens whose
// focal length in pixels is the image width, about 53 degrees across):
//   u = (x - c) / W,  r^2 = |u|^2
//   u_d = u (1 + k1 r^2 + k2 r^4) + (2 p1 u_x u_y + p2 (r^2 + 2 u_x^2),
//                                    p1 (r^2 + 2 u_y^2) + 2 p2 u_x u_y)
//   x_d = c + W u_d
// The principal point is the image centre: a projective plane-to-plane calibration cannot tell
// an offset centre from the homography and tangential terms, and the fit needs no more.
//
// Pixel coordinates: pixel (i, j) has its centre at (i, j) on both sides.

#include <opencv2/core.hpp>
#include <string>

#include "util/types.h"

namespace tl::camera {

struct Distortion {
  double k1 = 0, k2 = 0;  // radial
  double p1 = 0, p2 = 0;  // tangential (decentring)

  bool none() const { return k1 == 0 && k2 == 0 && p1 == 0 && p2 == 0; }
  bool operator==(const Distortion&) const = default;
  // False with a message for a non-finite coefficient or one beyond what a lens does
  // (|k1|, |k2| <= 1, |p1|, |p2| <= 0.1), where the model stops being invertible on the frame.
  bool IsValid(std::string* error) const;
};

// The normalised distortion u -> u_d above, for any scalar type (Ceres' jets in the fit).
// coeffs: k1, k2, p1, p2.
template <class T>
void distort_normalised(const T* coeffs, const T& ux, const T& uy, T* dx, T* dy) {
  const T r2 = ux * ux + uy * uy;
  const T radial = T(1) + coeffs[0] * r2 + coeffs[1] * r2 * r2;
  *dx = ux * radial + T(2) * coeffs[2] * ux * uy + coeffs[3] * (r2 + T(2) * ux * ux);
  *dy = uy * radial + coeffs[2] * (r2 + T(2) * uy * uy) + T(2) * coeffs[3] * ux * uy;
}

// The image centre and the normalisation length of a camera of `size`.
struct LensFrame {
  double cx = 0, cy = 0, scale = 1;
  explicit LensFrame(Size camera)
      : cx((camera.w - 1) / 2.0), cy((camera.h - 1) / 2.0), scale(camera.w > 0 ? camera.w : 1) {}
};

// Ideal (pinhole) camera point -> where the lens puts it.
cv::Point2d distort(const Distortion& d, Size camera, cv::Point2d ideal);
// The inverse, by Newton's method (a few steps to 1e-12 px for any lens IsValid accepts, on
// and near the frame). NaN where it does not converge (far outside the frame).
cv::Point2d undistort(const Distortion& d, Size camera, cv::Point2d distorted);

// The projector -> camera mapping: x_cam = distort(H x_proj). homography/2 (docs/formats.md)
// stores it; homography/1 files read as distortion-free.
struct Mapping {
  cv::Matx33d h = cv::Matx33d::eye();      // projector -> ideal camera, H(2,2) = 1
  cv::Matx33d h_inv = cv::Matx33d::eye();  // ideal camera -> projector, H^-1(2,2) = 1
  Size projector, camera;
  Distortion distortion;

  cv::Point2d to_camera(cv::Point2d projector_point) const;
  // NaN where the point lies beyond the projector's horizon or the lens model's reach.
  cv::Point2d to_projector(cv::Point2d camera_point) const;
  // Camera pixels per projector pixel (area) at a projector point: |det d to_camera / dp|.
  double density(cv::Point2d projector_point) const;
};

// A distortion-free mapping of `h` (normalised to H(2,2) = 1; its inverse computed).
Mapping pinhole(const cv::Matx33d& h, Size projector, Size camera);

// Maps a point through a homography (H(2,2) need not be 1).
cv::Point2d apply(const cv::Matx33d& h, cv::Point2d p);

// How far two mappings disagree: the distance in camera pixels between their images of a
// (steps + 1) x (steps + 1) grid of projector points spanning `roi` (corners included).
struct MappingError {
  double rms_px = 0, max_px = 0;
  int points = 0;
};
MappingError compare_mappings(const Mapping& fitted, const Mapping& truth, Rect roi,
                              int steps = 16);

}  // namespace tl::camera
