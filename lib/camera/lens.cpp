#include "camera/lens.h"

#include <cmath>

#include "util/format.h"

namespace tl::camera {

bool Distortion::IsValid(std::string* error) const {
  auto fail = [&](const char* name, double v, const char* range) {
    if (error) *error = std::string(name) + " is " + format_number(v) + "; it must be " + range;
    return false;
  };
  if (!(std::isfinite(k1) && std::fabs(k1) <= 1)) return fail("k1", k1, "in [-1, 1]");
  if (!(std::isfinite(k2) && std::fabs(k2) <= 1)) return fail("k2", k2, "in [-1, 1]");
  if (!(std::isfinite(p1) && std::fabs(p1) <= 0.1)) return fail("p1", p1, "in [-0.1, 0.1]");
  if (!(std::isfinite(p2) && std::fabs(p2) <= 0.1)) return fail("p2", p2, "in [-0.1, 0.1]");
  return true;
}

cv::Point2d distort(const Distortion& d, Size camera, cv::Point2d ideal) {
  if (d.none()) return ideal;
  const LensFrame f(camera);
  const double c[4] = {d.k1, d.k2, d.p1, d.p2};
  double dx, dy;
  distort_normalised(c, (ideal.x - f.cx) / f.scale, (ideal.y - f.cy) / f.scale, &dx, &dy);
  return {f.cx + f.scale * dx, f.cy + f.scale * dy};
}

cv::Point2d undistort(const Distortion& d, Size camera, cv::Point2d distorted) {
  if (d.none()) return distorted;
  const LensFrame f(camera);
  const double c[4] = {d.k1, d.k2, d.p1, d.p2};
  const double tx = (distorted.x - f.cx) / f.scale, ty = (distorted.y - f.cy) / f.scale;
  double ux = tx, uy = ty;
  for (int it = 0; it < 20; ++it) {
    double fx, fy;
    distort_normalised(c, ux, uy, &fx, &fy);
    const double ex = fx - tx, ey = fy - ty;
    if (std::fabs(ex) < 1e-15 && std::fabs(ey) < 1e-15) break;
    // Jacobian of the distortion at u, analytically.
    const double r2 = ux * ux + uy * uy, radial = 1 + d.k1 * r2 + d.k2 * r2 * r2;
    const double dr = 2 * d.k1 + 4 * d.k2 * r2;  // d radial / d (r^2), times 2 below
    const double jxx = radial + ux * dr * ux + 2 * d.p1 * uy + 6 * d.p2 * ux;
    const double jxy = ux * dr * uy + 2 * d.p1 * ux + 2 * d.p2 * uy;
    const double jyx = uy * dr * ux + 2 * d.p1 * ux + 2 * d.p2 * uy;
    const double jyy = radial + uy * dr * uy + 6 * d.p1 * uy + 2 * d.p2 * ux;
    const double det = jxx * jyy - jxy * jyx;
    if (!(std::fabs(det) > 1e-12)) return {NAN, NAN};
    ux -= (jyy * ex - jxy * ey) / det;
    uy -= (jxx * ey - jyx * ex) / det;
    if (!std::isfinite(ux) || !std::isfinite(uy)) return {NAN, NAN};
  }
  double fx, fy;
  distort_normalised(c, ux, uy, &fx, &fy);
  if (!(std::hypot(fx - tx, fy - ty) * f.scale < 1e-6)) return {NAN, NAN};
  return {f.cx + f.scale * ux, f.cy + f.scale * uy};
}

cv::Point2d apply(const cv::Matx33d& h, cv::Point2d p) {
  const double w = h(2, 0) * p.x + h(2, 1) * p.y + h(2, 2);
  return {(h(0, 0) * p.x + h(0, 1) * p.y + h(0, 2)) / w,
          (h(1, 0) * p.x + h(1, 1) * p.y + h(1, 2)) / w};
}

Mapping pinhole(const cv::Matx33d& h, Size projector, Size camera) {
  Mapping m;
  m.h = h * (1.0 / h(2, 2));
  m.h_inv = m.h.inv();
  m.h_inv *= 1.0 / m.h_inv(2, 2);
  m.projector = projector;
  m.camera = camera;
  return m;
}

cv::Point2d Mapping::to_camera(cv::Point2d p) const {
  return distort(distortion, camera, apply(h, p));
}

cv::Point2d Mapping::to_projector(cv::Point2d c) const {
  const cv::Point2d ideal = undistort(distortion, camera, c);
  if (!std::isfinite(ideal.x)) return ideal;
  const cv::Vec3d m = h_inv * cv::Vec3d(ideal.x, ideal.y, 1);
  if (!(m[2] > 0)) return {NAN, NAN};
  return {m[0] / m[2], m[1] / m[2]};
}

double Mapping::density(cv::Point2d p) const {
  constexpr double e = 0.5;
  const cv::Point2d ax = to_camera(p + cv::Point2d(e, 0)) - to_camera(p - cv::Point2d(e, 0));
  const cv::Point2d ay = to_camera(p + cv::Point2d(0, e)) - to_camera(p - cv::Point2d(0, e));
  return std::fabs(ax.cross(ay)) / (4 * e * e);
}

MappingError compare_mappings(const Mapping& fitted, const Mapping& truth, Rect roi, int steps) {
  MappingError e;
  double sum = 0;
  for (int j = 0; j <= steps; ++j)
    for (int i = 0; i <= steps; ++i) {
      const cv::Point2d p(roi.x + (roi.w - 1) * double(i) / steps,
                          roi.y + (roi.h - 1) * double(j) / steps);
      const cv::Point2d d = fitted.to_camera(p) - truth.to_camera(p);
      const double d2 = d.dot(d);
      sum += d2;
      e.max_px = std::max(e.max_px, std::sqrt(d2));
      ++e.points;
    }
  e.rms_px = std::sqrt(sum / e.points);
  return e;
}

}  // namespace tl::camera
