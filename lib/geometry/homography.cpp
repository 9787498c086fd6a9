#include "geometry/homography.h"

#include <algorithm>
#include <array>
#include <ceres/ceres.h>
#include <cmath>
#include <complex>
#include <limits>
#include <numeric>
#include <opencv2/calib3d.hpp>

#include "geometry/dots.h"
#include "util/error.h"

namespace tl::geometry {

namespace {

using Complex = std::complex<double>;

// A similarity z_cam = a z + b, or a conj(z) + b when mirrored.
struct Similarity {
  Complex a{1, 0}, b{0, 0};
  bool mirrored = false;
  cv::Point2d operator()(cv::Point2d p) const {
    Complex z(p.x, p.y);
    if (mirrored) z = std::conj(z);
    const Complex w = a * z + b;
    return {w.real(), w.imag()};
  }
};

// Least-squares similarity from src to dst; returns its RMS residual.
double fit_similarity(const std::vector<cv::Point2d>& src, const std::vector<cv::Point2d>& dst,
                      bool mirrored, Similarity* out) {
  const std::size_t n = src.size();
  Complex zs{0, 0}, ws{0, 0};
  std::vector<Complex> z(n), w(n);
  for (std::size_t i = 0; i < n; ++i) {
    z[i] = {src[i].x, mirrored ? -src[i].y : src[i].y};
    w[i] = {dst[i].x, dst[i].y};
    zs += z[i];
    ws += w[i];
  }
  zs /= double(n);
  ws /= double(n);
  Complex num{0, 0};
  double den = 0;
  for (std::size_t i = 0; i < n; ++i) {
    num += (w[i] - ws) * std::conj(z[i] - zs);
    den += std::norm(z[i] - zs);
  }
  out->a = den > 0 ? num / den : Complex{1, 0};
  out->b = ws - out->a * zs;
  out->mirrored = mirrored;
  double e = 0;
  for (std::size_t i = 0; i < n; ++i) e += std::norm(out->a * z[i] + out->b - w[i]);
  return std::sqrt(e / double(n));
}

// The smallest distance between two of the pattern's dot centres: the lattice spacing.
double lattice_spacing(const acquire::Pattern& p) {
  double best = std::numeric_limits<double>::infinity();
  const std::size_t n = std::min<std::size_t>(p.dots.size(), 64);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < p.dots.size(); ++j) {
      if (i == j) continue;
      const double dx = p.dots[i][0] - p.dots[j][0], dy = p.dots[i][1] - p.dots[j][1];
      best = std::min(best, std::hypot(dx, dy));
    }
  return best;
}

// Identifies the anchors: of every choice of 4 anchor blobs, assignment to the pattern's
// anchors and handedness, the similarity with the smallest residual. Returns the residual
// relative to the anchors' spacing in the camera.
double identify_anchors(const std::vector<cv::Point2d>& blobs, const std::vector<cv::Point2d>& known,
                        Similarity* best, std::vector<cv::Point2d>* matched) {
  double best_rel = std::numeric_limits<double>::infinity();
  const std::size_t n = blobs.size();
  std::vector<std::size_t> pick(4);
  // Subsets of 4 among at most 8 candidates (more were refused before).
  for (std::size_t i0 = 0; i0 < n; ++i0)
    for (std::size_t i1 = i0 + 1; i1 < n; ++i1)
      for (std::size_t i2 = i1 + 1; i2 < n; ++i2)
        for (std::size_t i3 = i2 + 1; i3 < n; ++i3) {
          std::array<std::size_t, 4> perm{i0, i1, i2, i3};
          do {
            std::vector<cv::Point2d> dst;
            for (auto k : perm) dst.push_back(blobs[k]);
            for (bool mirrored : {false, true}) {
              Similarity s;
              const double rms = fit_similarity(known, dst, mirrored, &s);
              const double rel = rms / std::max(1e-9, std::abs(s.a));
              if (rel < best_rel) {
                best_rel = rel;
                *best = s;
                *matched = dst;
              }
            }
          } while (std::next_permutation(perm.begin(), perm.end()));
        }
  return best_rel;
}

// Assigns detected dots to predictions one-to-one: each prediction takes its nearest detected
// dot when that is within the gate and the prediction is also the dot's nearest.
std::vector<Correspondence> assign(const std::vector<cv::Point2d>& proj,
                                   const std::vector<cv::Point2d>& predicted,
                                   const std::vector<cv::Point2d>& detected, double gate) {
  std::vector<int> nearest_det(predicted.size(), -1), nearest_pred(detected.size(), -1);
  std::vector<double> dp(predicted.size(), gate), dd(detected.size(), gate);
  for (std::size_t i = 0; i < predicted.size(); ++i)
    for (std::size_t j = 0; j < detected.size(); ++j) {
      const double d = std::hypot(predicted[i].x - detected[j].x, predicted[i].y - detected[j].y);
      if (d < dp[i]) dp[i] = d, nearest_det[i] = int(j);
      if (d < dd[j]) dd[j] = d, nearest_pred[j] = int(i);
    }
  std::vector<Correspondence> out;
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    const int j = nearest_det[i];
    if (j >= 0 && nearest_pred[std::size_t(j)] == int(i)) out.push_back({proj[i], detected[std::size_t(j)]});
  }
  return out;
}

cv::Matx33d normalised(const cv::Mat& h) {
  cv::Matx33d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = h.at<double>(r, c);
  return m * (1.0 / m(2, 2));
}

// Reprojection error of one correspondence in camera pixels, with the homography acting on
// normalised coordinates (conditioning): x_cam = Tc^-1 Hn Tp x_proj, residual scaled back.
struct Reprojection {
  Reprojection(cv::Point2d p, cv::Point2d c, double cam_scale) : p_(p), c_(c), s_(cam_scale) {}
  template <class T>
  bool operator()(const T* h, T* r) const {
    const T x = h[0] * p_.x + h[1] * p_.y + h[2];
    const T y = h[3] * p_.x + h[4] * p_.y + h[5];
    const T w = h[6] * p_.x + h[7] * p_.y + T(1);
    r[0] = (x / w - c_.x) / s_;
    r[1] = (y / w - c_.y) / s_;
    return true;
  }
  cv::Point2d p_, c_;
  double s_;
};

// Similarity normalisation (Hartley): centroid to the origin, mean distance sqrt(2).
cv::Matx33d normaliser(const std::vector<cv::Point2d>& pts, double* scale) {
  cv::Point2d m(0, 0);
  for (const auto& p : pts) m += p;
  m *= 1.0 / double(pts.size());
  double d = 0;
  for (const auto& p : pts) d += std::hypot(p.x - m.x, p.y - m.y);
  d /= double(pts.size());
  *scale = d > 0 ? std::sqrt(2.0) / d : 1;
  return {*scale, 0, -*scale * m.x, 0, *scale, -*scale * m.y, 0, 0, 1};
}

// Collinear projector positions leave the homography undetermined across the line.
void check_not_collinear(const std::vector<cv::Point2d>& ps) {
  cv::Point2d m(0, 0);
  for (const auto& p : ps) m += p;
  m *= 1.0 / double(ps.size());
  double sxx = 0, syy = 0, sxy = 0;
  for (const auto& p : ps) {
    sxx += (p.x - m.x) * (p.x - m.x), syy += (p.y - m.y) * (p.y - m.y), sxy += (p.x - m.x) * (p.y - m.y);
  }
  const double tr = sxx + syy, det = sxx * syy - sxy * sxy;
  const double disc = std::sqrt(std::max(0.0, tr * tr / 4 - det));
  if (!(tr / 2 - disc > 1e-4 * (tr / 2 + disc)))
    throw Error("the matched dots lie on one line; a homography needs a two-dimensional layout",
                "use dot patterns that cover the region of interest in both directions");
}

}  // namespace

cv::Point2d apply(const cv::Matx33d& h, cv::Point2d p) {
  const double w = h(2, 0) * p.x + h(2, 1) * p.y + h(2, 2);
  return {(h(0, 0) * p.x + h(0, 1) * p.y + h(0, 2)) / w, (h(1, 0) * p.x + h(1, 1) * p.y + h(1, 2)) / w};
}

MappingError compare_mappings(const cv::Matx33d& fitted, const cv::Matx33d& truth, Rect roi, int steps) {
  MappingError e;
  double sum = 0;
  for (int j = 0; j <= steps; ++j)
    for (int i = 0; i <= steps; ++i) {
      const cv::Point2d p(roi.x + (roi.w - 1) * double(i) / steps, roi.y + (roi.h - 1) * double(j) / steps);
      const cv::Point2d d = apply(fitted, p) - apply(truth, p);
      const double d2 = d.dot(d);
      sum += d2;
      e.max_px = std::max(e.max_px, std::sqrt(d2));
      ++e.points;
    }
  e.rms_px = std::sqrt(sum / e.points);
  return e;
}

PatternMatch match_dots(const acquire::Pattern& pattern, const cv::Mat& image, const MatchOptions& opt) {
  if (pattern.kind != acquire::PatternKind::kDots)
    throw Error("pattern " + quote(pattern.id) + " is not a dots pattern",
                "pass only the dots-* captures");
  if (pattern.anchors.size() != 4 || pattern.radius <= 0)
    throw Error("dots pattern " + quote(pattern.id) + " does not hold 4 anchors",
                "regenerate the pattern set with proj-pattern");
  const double ratio = std::pow(double(pattern.anchor_radius) / pattern.radius, 2);
  const BlobClasses blobs = classify_blobs(detect_dots(image), ratio);
  PatternMatch out;
  out.id = pattern.id;
  out.expected = int(pattern.dots.size() + pattern.anchors.size());
  out.detected = int(blobs.dots.size() + blobs.anchors.size());
  out.rejected = blobs.rejected;
  if (blobs.anchors.size() < 4 || blobs.anchors.size() > 8)
    throw Error("found " + std::to_string(blobs.anchors.size()) + " anchor dots in the capture of " +
                    quote(pattern.id) + ", expected 4 (" + std::to_string(blobs.dots.size()) +
                    " regular dots)",
                "check that the capture shows the dots pattern, in focus, unsaturated, with the "
                "anchors inside the camera image");

  std::vector<cv::Point2d> known_anchors;
  for (const auto& a : pattern.anchors) known_anchors.emplace_back(a[0], a[1]);
  Similarity sim;
  std::vector<cv::Point2d> anchor_cam;
  const double rel = identify_anchors(blobs.anchors, known_anchors, &sim, &anchor_cam);
  const double spacing = lattice_spacing(pattern);
  // A perspective view bends the L a little; a residual of a tenth of the spacing is not that.
  if (!(rel < 0.1 * spacing))
    throw Error("the anchor dots of " + quote(pattern.id) + " do not form the pattern's L "
                    "(residual " + std::to_string(rel) + " projector pixels)",
                "check that the capture belongs to this pattern and shows all four anchors");

  std::vector<cv::Point2d> proj;
  for (const auto& d : pattern.dots) proj.emplace_back(d[0], d[1]);
  cv::Point2d centre(0, 0);
  for (const auto& a : known_anchors) centre += a * 0.25;
  const double gate = opt.gate * spacing * std::abs(sim.a);

  // Grow the match outwards: a similarity from 4 anchors predicts nearby dots well, and each
  // homography refit on what matched predicts the next ring.
  cv::Matx33d h = cv::Matx33d::eye();
  bool have_h = false;
  std::vector<Correspondence> matched;
  for (double radius = 3 * spacing;; radius *= 2) {
    std::vector<cv::Point2d> near, predicted;
    for (const auto& p : proj)
      if (std::hypot(p.x - centre.x, p.y - centre.y) <= radius) {
        near.push_back(p);
        predicted.push_back(have_h ? apply(h, p) : sim(p));
      }
    matched = assign(near, predicted, blobs.dots, gate);
    const bool all = near.size() == proj.size();
    if (matched.size() + 4 >= 8) {
      std::vector<cv::Point2d> src, dst;
      for (const auto& m : matched) src.push_back(m.projector), dst.push_back(m.camera);
      src.insert(src.end(), known_anchors.begin(), known_anchors.end());
      dst.insert(dst.end(), anchor_cam.begin(), anchor_cam.end());
      const cv::Mat found = cv::findHomography(src, dst, 0);
      if (!found.empty()) {
        h = normalised(found);
        have_h = true;
      }
    }
    if (all) break;
  }
  for (std::size_t i = 0; i < 4; ++i) matched.push_back({known_anchors[i], anchor_cam[i]});
  out.matches = std::move(matched);
  return out;
}

HomographyFit fit_homography(const std::vector<PatternMatch>& matches, const FitOptions& opt) {
  std::vector<cv::Point2d> src, dst;
  std::vector<int> owner;
  for (std::size_t k = 0; k < matches.size(); ++k)
    for (const auto& m : matches[k].matches) {
      src.push_back(m.projector);
      dst.push_back(m.camera);
      owner.push_back(int(k));
    }
  if (int(src.size()) < opt.min_points)
    throw Error("only " + std::to_string(src.size()) + " dots were matched, at least " +
                    std::to_string(opt.min_points) + " are needed",
                "check the dot captures (exposure, focus, the pattern set they belong to)");
  check_not_collinear(src);
  std::vector<std::uint8_t> mask;
  const cv::Mat found = cv::findHomography(src, dst, cv::RANSAC, opt.ransac_px, mask, 4000, 0.999);
  if (found.empty())
    throw Error("no homography fits the " + std::to_string(src.size()) + " matched dots",
                "check that the captures show the dot patterns on a flat white cover");
  std::vector<std::size_t> in;
  for (std::size_t i = 0; i < mask.size(); ++i)
    if (mask[i]) in.push_back(i);
  if (int(in.size()) < opt.min_points)
    throw Error("only " + std::to_string(in.size()) + " of " + std::to_string(src.size()) +
                    " matched dots agree on one homography, at least " +
                    std::to_string(opt.min_points) + " are needed",
                "check the dot captures (exposure, focus, the pattern set they belong to)");
  {
    std::vector<cv::Point2d> used;
    for (auto i : in) used.push_back(src[i]);
    check_not_collinear(used);
  }
  std::vector<cv::Point2d> ps, cs;
  for (auto i : in) ps.push_back(src[i]), cs.push_back(dst[i]);
  double sp = 1, sc = 1;
  const cv::Matx33d tp = normaliser(ps, &sp), tc = normaliser(cs, &sc);
  cv::Matx33d hn = tc * normalised(found) * tp.inv();
  hn *= 1.0 / hn(2, 2);
  std::array<double, 8> x{hn(0, 0), hn(0, 1), hn(0, 2), hn(1, 0), hn(1, 1), hn(1, 2), hn(2, 0), hn(2, 1)};
  ceres::Problem problem;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const cv::Point2d p = apply(tp, ps[i]), c = apply(tc, cs[i]);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Reprojection, 2, 8>(new Reprojection(p, c, sc)),
                             new ceres::HuberLoss(opt.huber_px), x.data());
  }
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opt.max_iterations;
  so.num_threads = 1;  // one thread: the same bits whatever the machine
  so.logging_type = ceres::SILENT;
  so.function_tolerance = 1e-14;
  so.parameter_tolerance = 1e-14;
  so.gradient_tolerance = 1e-16;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable())
    throw Error("the homography refinement failed: " + summary.message,
                "check the dot captures for gross outliers");
  hn = cv::Matx33d(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], 1);

  HomographyFit fit;
  fit.h = tc.inv() * hn * tp;
  fit.h *= 1.0 / fit.h(2, 2);
  fit.h_inv = fit.h.inv();
  fit.h_inv *= 1.0 / fit.h_inv(2, 2);
  fit.ceres_iterations = int(summary.iterations.size());
  fit.patterns.resize(matches.size());
  for (std::size_t k = 0; k < matches.size(); ++k) {
    fit.patterns[k].id = matches[k].id;
    fit.patterns[k].total = int(matches[k].matches.size());
    fit.patterns[k].expected = matches[k].expected;
  }
  double sum = 0;
  for (auto i : in) {
    const cv::Point2d q = apply(fit.h, src[i]);
    const double e = std::hypot(q.x - dst[i].x, q.y - dst[i].y);
    sum += e * e;
    fit.max_px = std::max(fit.max_px, e);
    ++fit.patterns[std::size_t(owner[i])].inliers;
  }
  fit.inliers = int(in.size());
  fit.total = int(src.size());
  fit.rms_px = std::sqrt(sum / double(in.size()));
  return fit;
}

namespace {

io::Json matrix_json(const cv::Matx33d& m) {
  io::Json rows = io::Json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return rows;
}

cv::Matx33d matrix_from(const io::Json& j, const std::string& field, const std::string& source) {
  cv::Matx33d m;
  if (!j.is_array() || j.size() != 3)
    throw Error(quote(source) + ": " + field + " must be 3 rows of 3 numbers",
                "rewrite it with homography-fit");
  for (int r = 0; r < 3; ++r) {
    const auto& row = j[std::size_t(r)];
    if (!row.is_array() || row.size() != 3)
      throw Error(quote(source) + ": " + field + " must be 3 rows of 3 numbers",
                  "rewrite it with homography-fit");
    for (int c = 0; c < 3; ++c) {
      if (!row[std::size_t(c)].is_number() || !std::isfinite(row[std::size_t(c)].get<double>()))
        throw Error(quote(source) + ": " + field + " holds a value that is not a finite number",
                    "rewrite it with homography-fit");
      m(r, c) = row[std::size_t(c)].get<double>();
    }
  }
  return m;
}

Size size_from(const io::Json& doc, const std::string& field, const std::string& source) {
  if (!doc.contains(field) || !doc[field].is_array() || doc[field].size() != 2 ||
      !doc[field][0].is_number_integer() || !doc[field][1].is_number_integer() ||
      doc[field][0].get<int>() < 1 || doc[field][1].get<int>() < 1)
    throw Error(quote(source) + ": " + field + " must be [width, height]",
                "rewrite it with homography-fit");
  return {doc[field][0].get<int>(), doc[field][1].get<int>()};
}

}  // namespace

void to_json(const Calibration& c, io::Json& out) {
  out["projector"] = {c.projector.w, c.projector.h};
  out["camera"] = {c.camera.w, c.camera.h};
  out["homography"] = matrix_json(c.h);
  out["inverse"] = matrix_json(c.h_inv);
}

Calibration read_calibration(const fs::path& path) {
  const io::Json doc = io::read_manifest(path, "homography");
  const std::string source = path.string();
  Calibration c;
  c.projector = size_from(doc, "projector", source);
  c.camera = size_from(doc, "camera", source);
  if (!doc.contains("homography") || !doc.contains("inverse"))
    throw Error(quote(source) + ": homography and inverse are required", "rewrite it with homography-fit");
  c.h = matrix_from(doc["homography"], "homography", source);
  c.h_inv = matrix_from(doc["inverse"], "inverse", source);
  const cv::Matx33d id = c.h * c.h_inv;
  const double s = id(2, 2);
  double worst = 0;
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(id(r, k) / s - (r == k ? 1.0 : 0.0)));
  if (!(std::abs(cv::determinant(c.h)) > 0) || !(worst < 1e-6))
    throw Error(quote(source) + ": the inverse does not invert the homography (or it is singular)",
                "rewrite it with homography-fit");
  return c;
}

}  // namespace tl::geometry
