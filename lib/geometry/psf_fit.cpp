#include "geometry/psf_fit.h"

#include <ceres/ceres.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <map>

#include "camera/optics.h"
#include "util/error.h"

namespace tl::geometry {

namespace {

// The fit's bounds. The patches are cut for the widest blur they allow.
constexpr double kMaxHaloSigma = 3.0;  // camera pixels
constexpr double kMaxDefocus = 1.0;    // projector pixels
constexpr double kMaxCoreSigma = 2.5;  // camera pixels, anywhere on the frame
constexpr int kCells = 3;              // cells per camera pixel and axis, as camera/optics.h
// Cells beyond a pixel's edge its response can reach: 2 sigma of the widest Gaussian.
constexpr int kMargin = 6;  // pixels, >= kPsfCutSigmas * max(kMaxHaloSigma, kMaxCoreSigma)

// The parameters the fit moves, in this order. The halo's is its excess over the core's
// widest sigma, so that the halo stays the wider of the two (camera/psf.h).
enum { kSigma, kGrowth, kHaloWeight, kHaloExcess, kDefocus, kParams };

camera::Psf psf_of(const double* p) {
  camera::Psf psf;
  psf.sigma_px = std::max(0.0, p[kSigma]);
  psf.growth = p[kGrowth];
  psf.halo_weight = std::clamp(p[kHaloWeight], 0.0, 0.5);
  const double core = std::max(psf.sigma_at(0), psf.sigma_at(1));
  psf.halo_sigma_px = std::min(kMaxHaloSigma, core + std::max(0.05, p[kHaloExcess]));
  return psf;
}

// Taps of one Gaussian's pixel response over the window of (2 kMargin + 1) kCells cells
// starting kMargin pixels before the pixel (camera/psf.h: window_taps, as camera/optics.h uses
// them), and the range [lo, hi) where they are not zero.
struct Taps {
  std::vector<double> t;
  int lo = 0, hi = 0;
};

Taps taps_of(double sigma) {
  Taps out;
  out.t = camera::window_taps(sigma, kMargin, kCells);
  out.lo = int(out.t.size()), out.hi = 0;
  for (int k = 0; k < int(out.t.size()); ++k)
    if (out.t[std::size_t(k)] != 0) out.lo = std::min(out.lo, k), out.hi = k + 1;
  return out;
}

// What one patch of camera pixels needs to be rendered for any blur: its cells' footprints in
// a patch of the projector, the pattern's light there, and the data.
struct Patch {
  Rect cam;                          // camera pixels
  int cells_w = 0, cells_h = 0;      // its cell grid, kMargin pixels beyond each side
  Rect proj;                         // projector pixels whose light can reach it
  cv::Mat light;                     // the pattern over proj, 0..1, CV_64FC1
  std::vector<std::uint32_t> start;  // cell c owns [start[c], start[c + 1])
  std::vector<std::uint32_t> index;  // into proj, row-major
  std::vector<float> share;
  double radius = 0;         // frame radius of the patch's centre
  std::vector<double> data;  // cam.w * cam.h mosaic values (NaN: not usable)
  std::vector<int> channel;  // their colours
};

Patch make_patch(const cv::Mat& pattern, double white_level, const camera::Mapping& mapping,
                 Rect cam) {
  Patch p;
  p.cam = cam;
  p.cells_w = (cam.w + 2 * kMargin) * kCells;
  p.cells_h = (cam.h + 2 * kMargin) * kCells;
  camera::CellGrid grid;
  grid.size = {p.cells_w, p.cells_h};
  grid.x0 = cam.x - 0.5 - kMargin;
  grid.y0 = cam.y - 0.5 - kMargin;
  grid.step = 1.0 / kCells;
  const camera::Footprints f = camera::compute_footprints(mapping, grid);
  int x0 = INT32_MAX, y0 = INT32_MAX, x1 = -1, y1 = -1;
  for (std::uint32_t xy : f.xy) {
    const int x = int(xy & 0xffff), y = int(xy >> 16);
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  if (x1 < 0) {  // the patch sees no projector pixel
    p.proj = {0, 0, 1, 1};
  } else {
    const int d = int(std::ceil(camera::kPsfCutSigmas * kMaxDefocus));
    x0 = std::max(0, x0 - d), y0 = std::max(0, y0 - d);
    x1 = std::min(mapping.projector.w - 1, x1 + d), y1 = std::min(mapping.projector.h - 1, y1 + d);
    p.proj = {x0, y0, x1 - x0 + 1, y1 - y0 + 1};
  }
  if (x1 < 0)
    p.light = cv::Mat::zeros(1, 1, CV_64FC1);
  else
    pattern(cv::Rect(p.proj.x, p.proj.y, p.proj.w, p.proj.h))
        .convertTo(p.light, CV_64F, 1.0 / white_level);
  p.start = f.start;
  p.index.resize(f.xy.size());
  for (std::size_t e = 0; e < f.xy.size(); ++e)
    p.index[e] = std::uint32_t((int(f.xy[e] >> 16) - p.proj.y) * p.proj.w + int(f.xy[e] & 0xffff) -
                               p.proj.x);
  p.share = f.weight;
  p.radius =
      camera::frame_radius(mapping.camera, cam.x + (cam.w - 1) / 2.0, cam.y + (cam.h - 1) / 2.0);
  return p;
}

// The patch's image under (psf, defocus), cam.w * cam.h values into `out`.
void render(const Patch& p, const camera::Psf& psf, double defocus, std::vector<double>& out) {
  // The projector's light spread by its defocus (the patch holds every pixel whose spread
  // reaches the footprints; beyond the projector there is none).
  const cv::Mat spread = camera::apply_defocus(p.light, defocus);
  const double* lit = spread.ptr<double>();
  // The light on each cell.
  const std::size_t cells = std::size_t(p.cells_w) * p.cells_h;
  std::vector<double> cell(cells, 0.0);
  for (std::size_t c = 0; c < cells; ++c) {
    double a = 0;
    for (std::uint32_t e = p.start[c]; e < p.start[c + 1]; ++e) a += p.share[e] * lit[p.index[e]];
    cell[c] = a;
  }
  // Each pixel's response over its window of cells, per Gaussian, separably.
  out.assign(std::size_t(p.cam.w) * p.cam.h, 0.0);
  std::vector<double> tmp(std::size_t(p.cells_h) * p.cam.w);
  auto add = [&](double sigma, double weight) {
    if (weight <= 0) return;
    const Taps t = taps_of(sigma);
    for (int v = 0; v < p.cells_h; ++v)
      for (int x = 0; x < p.cam.w; ++x) {
        const double* row = cell.data() + std::size_t(v) * p.cells_w + std::size_t(x) * kCells;
        double a = 0;
        for (int k = t.lo; k < t.hi; ++k) a += t.t[std::size_t(k)] * row[k];
        tmp[std::size_t(v) * p.cam.w + x] = a;
      }
    for (int y = 0; y < p.cam.h; ++y)
      for (int x = 0; x < p.cam.w; ++x) {
        double a = 0;
        for (int k = t.lo; k < t.hi; ++k)
          a += t.t[std::size_t(k)] * tmp[std::size_t(y * kCells + k) * p.cam.w + x];
        out[std::size_t(y) * p.cam.w + x] += weight * a;
      }
  };
  add(psf.sigma_at(p.radius), 1 - psf.halo_weight);
  add(psf.halo_sigma_px, psf.halo_weight);
}

// The data's best fit by amplitude per colour and a background, given the model's shape:
// residuals data - fit (0 where data is NaN). Returns the sum of squares.
double project(const Patch& p, const std::vector<double>& shape, double* residuals) {
  const std::size_t n = p.data.size();
  // Unknowns: a_R, a_G, a_B, b.
  Eigen::Matrix4d ata = Eigen::Matrix4d::Zero();
  Eigen::Vector4d atb = Eigen::Vector4d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p.data[i])) continue;
    Eigen::Vector4d row = Eigen::Vector4d::Zero();
    row[p.channel[i]] = shape[i];
    row[3] = 1;
    ata += row * row.transpose();
    atb += row * p.data[i];
  }
  for (int c = 0; c < 3; ++c)
    if (ata(c, c) == 0) ata(c, c) = 1;  // a colour the patch does not hold
  const Eigen::Vector4d x = ata.ldlt().solve(atb);
  double ss = 0;
  for (std::size_t i = 0; i < n; ++i) {
    double r = 0;
    if (std::isfinite(p.data[i])) r = p.data[i] - (x[p.channel[i]] * shape[i] + x[3]);
    if (residuals) residuals[i] = r;
    ss += r * r;
  }
  return ss;
}

struct PatchCost {
  const Patch* patch;
  std::array<bool, kParams> free;
  const double* fixed;
  bool operator()(double const* const* params, double* residuals) const {
    double p[kParams];
    for (int i = 0; i < kParams; ++i) p[i] = free[i] ? params[0][i] : fixed[i];
    std::vector<double> shape;
    render(*patch, psf_of(p), std::clamp(p[kDefocus], 0.0, kMaxDefocus), shape);
    project(*patch, shape, residuals);
    return true;
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
  return v[v.size() / 2];
}

}  // namespace

bool PsfFitOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (max_dots < 8)
    return fail("at least 8 dots are needed, got max_dots " + std::to_string(max_dots));
  if (max_iterations < 1) return fail("the fit needs at least one iteration");
  if (!(max_residual > 0)) return fail("the largest accepted residual must be positive");
  return true;
}

cv::Mat render_patch(const cv::Mat& pattern_image, double white_level,
                     const camera::Mapping& mapping, const camera::Psf& psf, double defocus_px,
                     Rect camera_patch) {
  const Patch p = make_patch(pattern_image, white_level, mapping, camera_patch);
  std::vector<double> img;
  render(p, psf, defocus_px, img);
  cv::Mat out(camera_patch.h, camera_patch.w, CV_64FC1);
  for (int y = 0; y < camera_patch.h; ++y)
    for (int x = 0; x < camera_patch.w; ++x)
      out.at<double>(y, x) = img[std::size_t(y) * camera_patch.w + x];
  return out;
}

PsfFit fit_psf(const std::vector<DotCapture>& captures, const camera::Mapping& mapping,
               const PsfFitOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
  const Size cam = mapping.camera;
  const double scale =
      std::sqrt(mapping.density({mapping.projector.w / 2.0, mapping.projector.h / 2.0}));

  // Candidate dots: every regular dot whose patch lies inside the frame, binned over the frame
  // so that the ones taken spread evenly (centre and corners alike: the blur varies).
  struct Candidate {
    std::size_t capture;
    cv::Point2d at;  // camera
    double radius_px;
  };
  constexpr int kBinsX = 12, kBinsY = 9;
  std::map<int, std::vector<Candidate>> bins;
  for (std::size_t k = 0; k < captures.size(); ++k) {
    const DotCapture& c = captures[k];
    if (!c.pattern || c.pattern->kind != acquire::PatternKind::kDots)
      throw Error(quote(c.name) + " is not the capture of a dots pattern",
                  "pass the dots-* captures only");
    if (c.mosaic.type() != CV_32FC1 || c.mosaic.cols != cam.w || c.mosaic.rows != cam.h)
      throw Error(
          quote(c.name) + " is not a one-channel " + to_string(cam) + " mosaic",
          "pass the HDR mosaics (hdr-merge's output) of the camera the mapping was fitted for");
    for (const auto& d : c.pattern->dots) {
      const cv::Point2d at = mapping.to_camera({double(d[0]), double(d[1])});
      if (!std::isfinite(at.x)) continue;
      const double radius_px =
          (c.pattern->radius + 0.5 + camera::kPsfCutSigmas * kMaxDefocus) * scale +
          camera::kPsfCutSigmas * kMaxHaloSigma + 1;
      if (at.x - radius_px < 0 || at.y - radius_px < 0 || at.x + radius_px > cam.w - 1 ||
          at.y + radius_px > cam.h - 1)
        continue;
      const int bx = std::clamp(int(at.x / cam.w * kBinsX), 0, kBinsX - 1);
      const int by = std::clamp(int(at.y / cam.h * kBinsY), 0, kBinsY - 1);
      bins[by * kBinsX + bx].push_back({k, at, radius_px});
    }
  }
  std::vector<Candidate> chosen;
  for (std::size_t round = 0; int(chosen.size()) < opt.max_dots; ++round) {
    bool any = false;
    for (auto& [bin, list] : bins)
      if (round < list.size() && int(chosen.size()) < opt.max_dots) {
        // Take a bin's dots spread over its captures: stride through the list.
        const std::size_t i = (round * 7919) % list.size();
        chosen.push_back(list[i]);
        list.erase(list.begin() + std::ptrdiff_t(i));
        any = true;
      }
    if (!any) break;
  }
  if (chosen.size() < 8)
    throw Error(
        "only " + std::to_string(chosen.size()) +
            " dots lie inside the camera frame with room for "
            "their blur; the PSF fit needs at least 8",
        "project dots over more of the frame (proj-pattern --dot-roi, more --dot-shifts) or check "
        "that the mapping belongs to these captures");

  std::vector<Patch> patches;
  patches.reserve(chosen.size());
  std::map<std::size_t, cv::Mat> rendered;
  double data_ss = 0;
  int pixels = 0;
  for (const Candidate& c : chosen) {
    const DotCapture& dc = captures[c.capture];
    auto it = rendered.find(c.capture);
    if (it == rendered.end()) {
      // The pattern exactly as proj-pattern draws it, in values 0..1.
      acquire::PatternSet one;
      one.projector = mapping.projector;
      it = rendered.emplace(c.capture, acquire::render_pattern(one, *dc.pattern)).first;
    }
    const int r = int(std::ceil(c.radius_px));
    const Rect box{int(std::lround(c.at.x)) - r, int(std::lround(c.at.y)) - r, 2 * r + 1,
                   2 * r + 1};
    Patch p = make_patch(it->second, it->second.depth() == CV_16U ? 65535.0 : 255.0, mapping, box);
    p.data.resize(std::size_t(box.w) * box.h);
    p.channel.resize(p.data.size());
    for (int y = 0; y < box.h; ++y)
      for (int x = 0; x < box.w; ++x) {
        const std::size_t i = std::size_t(y) * box.w + x;
        p.data[i] = dc.mosaic.at<float>(box.y + y, box.x + x);
        p.channel[i] = camera::cfa_channel(dc.cfa, box.x + x, box.y + y);
        if (std::isfinite(p.data[i])) data_ss += p.data[i] * p.data[i], ++pixels;
      }
    patches.push_back(std::move(p));
  }
  if (!(data_ss > 0))
    throw Error("the dot captures hold no light where the mapping puts the dots",
                "check that the captures show the dot patterns on the white cover and belong to "
                "this mapping");

  // Start from a sharp core and a faint halo (so the halo's sigma has a gradient).
  double x[kParams] = {0.6, 0.0, opt.fit_halo ? 0.05 : 0.0, 0.9, opt.fit_defocus ? 0.2 : 0.0};
  const std::array<bool, kParams> free{true, opt.fit_growth, opt.fit_halo, opt.fit_halo,
                                       opt.fit_defocus};
  const double fixed[kParams] = {x[0], x[1], x[2], x[3], x[4]};
  ceres::Problem problem;
  for (const Patch& p : patches) {
    auto* cost = new ceres::DynamicNumericDiffCostFunction<PatchCost, ceres::CENTRAL>(
        new PatchCost{&p, free, fixed});
    cost->AddParameterBlock(kParams);
    cost->SetNumResiduals(int(p.data.size()));
    problem.AddResidualBlock(cost, nullptr, x);
  }
  problem.SetParameterLowerBound(x, kSigma, 0.05);
  problem.SetParameterUpperBound(x, kSigma, kMaxCoreSigma);
  problem.SetParameterLowerBound(x, kGrowth, -0.5);
  problem.SetParameterUpperBound(x, kGrowth, 2.0);
  problem.SetParameterLowerBound(x, kHaloWeight, 0.0);
  problem.SetParameterUpperBound(x, kHaloWeight, 0.45);
  problem.SetParameterLowerBound(x, kHaloExcess, 0.1);
  problem.SetParameterUpperBound(x, kHaloExcess, kMaxHaloSigma);
  problem.SetParameterLowerBound(x, kDefocus, 0.0);
  problem.SetParameterUpperBound(x, kDefocus, kMaxDefocus);
  std::vector<int> constant;
  for (int i = 0; i < kParams; ++i)
    if (!free[i]) constant.push_back(i);
  if (!constant.empty()) problem.SetManifold(x, new ceres::SubsetManifold(kParams, constant));
  ceres::Solver::Options so;
  so.linear_solver_type = ceres::DENSE_QR;
  so.max_num_iterations = opt.max_iterations;
  so.num_threads = 1;  // the same bits whatever the machine
  so.logging_type = ceres::SILENT;
  so.function_tolerance = 1e-10;
  so.parameter_tolerance = 1e-9;
  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (!summary.IsSolutionUsable() || summary.termination_type == ceres::NO_CONVERGENCE)
    throw Error("the PSF fit did not converge in " + std::to_string(summary.iterations.size()) +
                    " iterations (" + summary.message + ")",
                "check that the dots are in focus and unsaturated, or fit fewer parameters "
                "(--no-halo, --no-defocus)");

  PsfFit fit;
  fit.psf = psf_of(x);
  if (fit.psf.halo_weight < 1e-4) fit.psf.halo_weight = 0, fit.psf.halo_sigma_px = 0;
  fit.defocus_px = std::clamp(x[kDefocus], 0.0, kMaxDefocus);
  fit.dots = int(patches.size());
  fit.pixels = pixels;
  fit.iterations = int(summary.iterations.size());
  fit.scale = scale;
  // The residual, and what noise alone leaves: the spread of the residuals where the model
  // holds (almost) no light, scaled to every pixel.
  double ss = 0;
  std::vector<double> dark;
  std::vector<double> shape, res;
  for (const Patch& p : patches) {
    render(p, fit.psf, fit.defocus_px, shape);
    res.resize(shape.size());
    ss += project(p, shape, res.data());
    const double top = *std::max_element(shape.begin(), shape.end());
    for (std::size_t i = 0; i < shape.size(); ++i)
      if (std::isfinite(p.data[i]) && shape[i] < 1e-3 * top) dark.push_back(std::fabs(res[i]));
  }
  fit.residual = std::sqrt(ss / data_ss);
  // The median absolute residual over dark pixels is 0.6745 sigma of Gaussian noise there
  // (shot noise makes lit pixels noisier: this is a lower bound).
  const double sigma = median(dark) / 0.6745;
  fit.noise_floor = std::sqrt(sigma * sigma * pixels / data_ss);
  fit.width_centre_px = camera::system_width(fit.psf, fit.defocus_px, scale, 0);
  fit.width_corner_px = camera::system_width(fit.psf, fit.defocus_px, scale, 1);
  if (!(fit.residual <= opt.max_residual)) {
    char b[240];
    std::snprintf(b, sizeof b,
                  "the PSF model fits the dot captures with a relative residual of %.3f (noise "
                  "alone would leave about %.3f), above the %.3g accepted",
                  fit.residual, fit.noise_floor, opt.max_residual);
    throw Error(
        b,
        "check that the dots are in focus and unsaturated and the cover did not move since the "
        "mapping was fitted; --max-residual accepts more");
  }
  return fit;
}

namespace {

double number_field(const io::Json& j, const char* key, const std::string& source,
                    const std::string& where) {
  if (!j.is_object() || !j.contains(key) || !j[key].is_number() ||
      !std::isfinite(j[key].get<double>()))
    throw Error(quote(source) + ": " + where + key + " must be a finite number",
                "rewrite it with psf-fit");
  return j[key].get<double>();
}

}  // namespace

void to_json(const PsfModel& m, io::Json& out) {
  out["psf"] = {{"model", "core + halo (camera/psf.h)"},
                {"sigma_px", m.psf.sigma_px},
                {"growth", m.psf.growth},
                {"halo_weight", m.psf.halo_weight},
                {"halo_sigma_px", m.psf.halo_sigma_px}};
  out["defocus_px"] = m.defocus_px;
}

PsfModel read_psf_model(const std::filesystem::path& path) {
  const io::Json doc = io::read_manifest(path, "psf");
  const std::string source = path.string();
  if (!doc.contains("psf"))
    throw Error(quote(source) + ": psf is required", "rewrite it with psf-fit");
  const io::Json& p = doc["psf"];
  PsfModel m;
  m.psf.sigma_px = number_field(p, "sigma_px", source, "psf.");
  m.psf.growth = number_field(p, "growth", source, "psf.");
  m.psf.halo_weight = number_field(p, "halo_weight", source, "psf.");
  m.psf.halo_sigma_px = number_field(p, "halo_sigma_px", source, "psf.");
  m.defocus_px = number_field(doc, "defocus_px", source, "");
  if (std::string why; !m.psf.IsValid(&why))
    throw Error(quote(source) + ": " + why, "rewrite it with psf-fit");
  if (!(m.defocus_px >= 0 && m.defocus_px <= 5))
    throw Error(quote(source) + ": defocus_px must be in [0, 5]", "rewrite it with psf-fit");
  return m;
}

}  // namespace tl::geometry
