#include "geometry/homography.h"

#include <algorithm>
#include <array>
#include <ceres/ceres.h>
#include <cmath>
#include <complex>
#include <limits>
#include <numeric>
#include <optional>
#include <opencv2/calib3d.hpp>

#include "geometry/dots.h"
#include "io/manifest.h"
#include "util/error.h"

namespace tl::geometry {

using camera::apply;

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

// Reprojection error of one correspondence in camera pixels: the homography acts on
// normalised coordinates (conditioning), x = Tc^-1 Hn Tp x_proj, and the lens bends the result
// (camera/lens.h): r = distort(x) - x_cam. p is Tp x_proj; the camera normaliser Tc is the
// scale s and centroid m.
struct Reprojection {
  Reprojection(cv::Point2d p, cv::Point2d c, double cam_scale, cv::Point2d cam_mean, const camera::LensFrame& f)
      : p_(p), c_(c), s_(cam_scale), m_(cam_mean), f_(f) {}
  template <class T>
  bool operator()(const T* h, const T* lens, T* r) const {
    const T x = h[0] * p_.x + h[1] * p_.y + h[2];
    const T y = h[3] * p_.x + h[4] * p_.y + h[5];
    const T w = h[6] * p_.x + h[7] * p_.y + T(1);
    const T ux = ((x / w) / s_ + m_.x - f_.cx) / f_.scale;
    const T uy = ((y / w) / s_ + m_.y - f_.cy) / f_.scale;
    T dx, dy;
    camera::distort_normalised(lens, ux, uy, &dx, &dy);
    r[0] = f_.cx + f_.scale * dx - c_.x;
    r[1] = f_.cy + f_.scale * dy - c_.y;
    return true;
  }
  cv::Point2d p_, c_;
  double s_;
  cv::Point2d m_;
  camera::LensFrame f_;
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

const char* lens_model_name(LensModel m) {
  switch (m) {
    case LensModel::kNone: return "none";
    case LensModel::kRadial: return "radial";
    case LensModel::kBrown: return "brown";
  }
  return "?";
}

LensModel parse_lens_model(const std::string& name) {
  for (LensModel m : {LensModel::kNone, LensModel::kRadial, LensModel::kBrown})
    if (name == lens_model_name(m)) return m;
  throw Error("unknown lens model " + quote(name), "use none, radial (k1, k2) or brown (k1, k2, p1, p2)");
}

bool FitOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(ransac_px > 0) || !(huber_px > 0)) return fail("the RANSAC threshold and the Huber scale must be positive");
  if (!(first_gate >= 0 && first_gate < 0.5)) return fail("the first RANSAC gate must be in [0, 0.5)");
  if (min_points < 4) return fail("at least 4 points are needed for a homography");
  if (max_iterations < 1) return fail("the refinement needs at least one iteration");
  if (!(max_rms_px > 0)) return fail("the largest accepted RMS residual must be positive");
  return true;
}

namespace {

// Ceres' refinement of H (normalised) and the lens on the correspondences `use`.
struct Refined {
  std::array<double, 8> h{};
  std::array<double, 4> lens{};
  int iterations = 0;
  bool converged = false;
  std::string message;
};

Refined refine(const std::vector<cv::Point2d>& src, const std::vector<cv::Point2d>& dst,
               const std::vector<std::size_t>& use, const cv::Matx33d& tp, double sc, cv::Point2d cm,
               const camera::LensFrame& frame, const Refined& start, const FitOptions& opt) {
  Refined out = start;
  ceres::Problem problem;
  for (auto i : use) {
    const cv::Point2d p = apply(tp, src[i]);
    problem.AddResidualBlock(new ceres::AutoDiffCostFunction<Reprojection, 2, 8, 4>(
                                 new Reprojection(p, dst[i], sc, cm, frame)),
                             new ceres::HuberLoss(opt.huber_px), out.h.data(), out.lens.data());
  }
  if (opt.lens == LensModel::kNone) {
    problem.SetParameterBlockConstant(out.lens.data());
  } else if (opt.lens == LensModel::kRadial) {
    problem.SetManifold(out.lens.data(), new ceres::SubsetManifold(4, {2, 3}));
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
  out.iterations = int(summary.iterations.size());
  out.converged = summary.IsSolutionUsable() && summary.termination_type == ceres::CONVERGENCE;
  out.message = summary.message;
  return out;
}

Calibration mapping_of(const Refined& r, const cv::Matx33d& tp, const cv::Matx33d& tc, Size projector,
                       Size camera) {
  const cv::Matx33d hn(r.h[0], r.h[1], r.h[2], r.h[3], r.h[4], r.h[5], r.h[6], r.h[7], 1);
  Calibration c = pinhole(tc.inv() * hn * tp, projector, camera);
  c.distortion = {r.lens[0], r.lens[1], r.lens[2], r.lens[3]};
  return c;
}

}  // namespace

HomographyFit fit_homography(const std::vector<PatternMatch>& matches, Size projector, Size camera,
                             const FitOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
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
  // A homography alone first, at a gate the lens's bending fits in.
  const double gate = opt.lens == LensModel::kNone
                          ? opt.ransac_px
                          : std::max(opt.ransac_px, opt.first_gate * std::hypot(camera.w, camera.h) / 2);
  std::vector<std::uint8_t> mask;
  const cv::Mat found = cv::findHomography(src, dst, cv::RANSAC, gate, mask, 4000, 0.999);
  if (found.empty())
    throw Error("no homography fits the " + std::to_string(src.size()) + " matched dots",
                "check that the captures show the dot patterns on a flat white cover");
  std::vector<std::size_t> in;
  for (std::size_t i = 0; i < mask.size(); ++i)
    if (mask[i]) in.push_back(i);
  auto check_inliers = [&](const std::vector<std::size_t>& used) {
    if (int(used.size()) < opt.min_points)
      throw Error("only " + std::to_string(used.size()) + " of " + std::to_string(src.size()) +
                      " matched dots agree on one mapping, at least " + std::to_string(opt.min_points) +
                      " are needed",
                  "check the dot captures (exposure, focus, the pattern set they belong to)");
    std::vector<cv::Point2d> pts;
    for (auto i : used) pts.push_back(src[i]);
    check_not_collinear(pts);
  };
  check_inliers(in);
  std::vector<cv::Point2d> ps, cs;
  for (auto i : in) ps.push_back(src[i]), cs.push_back(dst[i]);
  double sp = 1, sc = 1;
  const cv::Matx33d tp = normaliser(ps, &sp), tc = normaliser(cs, &sc);
  const cv::Point2d cm(-tc(0, 2) / sc, -tc(1, 2) / sc);
  const camera::LensFrame frame(camera);
  cv::Matx33d hn = tc * normalised(found) * tp.inv();
  hn *= 1.0 / hn(2, 2);
  Refined r;
  r.h = {hn(0, 0), hn(0, 1), hn(0, 2), hn(1, 0), hn(1, 1), hn(1, 2), hn(2, 0), hn(2, 1)};
  // Refine, take the inliers again under the whole model, and refine on them until they
  // settle (twice or three times in practice).
  std::vector<double> residual(src.size());
  int iterations = 0;
  for (int round = 0;; ++round) {
    r = refine(src, dst, in, tp, sc, cm, frame, r, opt);
    iterations += r.iterations;
    if (!r.converged)
      throw Error("the mapping's refinement did not converge (" + r.message + ")",
                  "check the dot captures for gross outliers, or fit with --lens none or radial");
    const Calibration c = mapping_of(r, tp, tc, projector, camera);
    std::vector<std::size_t> next;
    for (std::size_t i = 0; i < src.size(); ++i) {
      const cv::Point2d q = c.to_camera(src[i]);
      residual[i] = std::hypot(q.x - dst[i].x, q.y - dst[i].y);
      if (residual[i] <= opt.ransac_px) next.push_back(i);
    }
    if (next == in || round == 4) break;
    check_inliers(next);
    in = std::move(next);
  }

  HomographyFit fit;
  fit.mapping = mapping_of(r, tp, tc, projector, camera);
  fit.ceres_iterations = iterations;
  fit.patterns.resize(matches.size());
  for (std::size_t k = 0; k < matches.size(); ++k) {
    fit.patterns[k].id = matches[k].id;
    fit.patterns[k].total = int(matches[k].matches.size());
    fit.patterns[k].expected = matches[k].expected;
  }
  double sum = 0;
  std::vector<double> used;
  for (auto i : in) {
    sum += residual[i] * residual[i];
    fit.max_px = std::max(fit.max_px, residual[i]);
    used.push_back(residual[i]);
    ++fit.patterns[std::size_t(owner[i])].inliers;
  }
  std::sort(used.begin(), used.end());
  fit.p95_px = used[std::min(used.size() - 1, std::size_t(0.95 * double(used.size())))];
  fit.inliers = int(in.size());
  fit.total = int(src.size());
  fit.rms_px = std::sqrt(sum / double(in.size()));
  if (std::string bad; !fit.mapping.distortion.IsValid(&bad))
    throw Error("the fitted lens distortion is out of range (" + bad + ")",
                "the dots must cover the frame for the lens's higher terms to show (project them over "
                "the whole projector, or aim it at more of the frame); check that the captures show the "
                "dot patterns on a flat white cover; or fit fewer terms with --lens radial or none");
  if (!(fit.rms_px <= opt.max_rms_px)) {
    char b[200];
    std::snprintf(b, sizeof b, "the mapping fits the dots with an RMS residual of %.3f px, above the %.3g px a "
                  "diffuse cover's dots give", fit.rms_px, opt.max_rms_px);
    throw Error(b, "check that the cover is flat and did not move between the dot captures, that the dots are "
                   "in focus, or fit with --lens brown (more distortion terms); --max-rms-px accepts more");
  }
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
  const bool pair = doc.contains(field) && doc[field].is_array() && doc[field].size() == 2;
  const std::optional<int> w = pair ? io::json_int(doc[field][0], 1) : std::nullopt,
                           h = pair ? io::json_int(doc[field][1], 1) : std::nullopt;
  if (!w || !h)
    throw Error(quote(source) + ": " + field + " must be [width, height], each at least 1",
                "rewrite it with homography-fit");
  return {*w, *h};
}

}  // namespace

void to_json(const Calibration& c, io::Json& out) {
  out["projector"] = {c.projector.w, c.projector.h};
  out["camera"] = {c.camera.w, c.camera.h};
  out["homography"] = matrix_json(c.h);
  out["inverse"] = matrix_json(c.h_inv);
  out["distortion"] = {{"model", "brown-conrady"},
                       {"centre", "image centre"},
                       {"normalised_by", "camera width"},
                       {"k1", c.distortion.k1},
                       {"k2", c.distortion.k2},
                       {"p1", c.distortion.p1},
                       {"p2", c.distortion.p2}};
}

Calibration read_calibration(const fs::path& path) {
  const io::Json doc = io::read_manifest(path, "homography", 2);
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
  if (doc.contains("distortion")) {
    const io::Json& d = doc["distortion"];
    double* fields[] = {&c.distortion.k1, &c.distortion.k2, &c.distortion.p1, &c.distortion.p2};
    const char* names[] = {"k1", "k2", "p1", "p2"};
    for (int i = 0; i < 4; ++i) {
      if (!d.is_object() || !d.contains(names[i]) || !d[names[i]].is_number() ||
          !std::isfinite(d[names[i]].get<double>()))
        throw Error(quote(source) + ": distortion." + names[i] + " must be a finite number",
                    "rewrite it with homography-fit");
      *fields[i] = d[names[i]].get<double>();
    }
    if (std::string why; !c.distortion.IsValid(&why))
      throw Error(quote(source) + ": distortion." + why, "rewrite it with homography-fit");
  } else if (doc.value("schema", "") != "homography/1") {
    throw Error(quote(source) + ": distortion is required in homography/2", "rewrite it with homography-fit");
  }
  return c;
}

}  // namespace tl::geometry
