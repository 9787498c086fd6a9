#include "responses/extract.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "util/error.h"

namespace tl::responses {

namespace {

void check_image(const exr::Image& img, const geometry::Calibration& cal, const std::string& what) {
  if (img.channels != 3)
    throw Error("the capture of " + quote(what) + " has " + std::to_string(img.channels) +
                    " channels; RGB is needed",
                "pass the demosaiced RGB EXR");
  if (img.width != cal.camera.w || img.height != cal.camera.h)
    throw Error("the capture of " + quote(what) + " is " + to_string(Size{img.width, img.height}) +
                    ", the homography's camera is " + to_string(cal.camera),
                "use captures and a homography from the same camera");
}

// Bilinear sample of channel-interleaved RGB at (x, y); false outside [0, w-1] x [0, h-1].
bool bilinear(const exr::Image& img, cv::Point2d p, float* rgb) {
  if (!(p.x >= 0 && p.y >= 0 && p.x <= img.width - 1 && p.y <= img.height - 1)) return false;
  const int x0 = std::min(int(p.x), img.width - 2 < 0 ? 0 : img.width - 2);
  const int y0 = std::min(int(p.y), img.height - 2 < 0 ? 0 : img.height - 2);
  const double fx = p.x - x0, fy = p.y - y0;
  const int x1 = std::min(x0 + 1, img.width - 1), y1 = std::min(y0 + 1, img.height - 1);
  for (int c = 0; c < 3; ++c)
    rgb[c] = float((1 - fy) * ((1 - fx) * img.at(x0, y0, c) + fx * img.at(x1, y0, c)) +
                   fy * ((1 - fx) * img.at(x0, y1, c) + fx * img.at(x1, y1, c)));
  return true;
}

// One response: the K x K exit pixels around lit pixel (px, py), each the mean of s x s
// bilinear samples of its footprint, times the gains. False when a sample falls off the image.
bool response(const exr::Image& img, const cv::Matx33d& h, int px, int py, const ExtractOptions& opt,
              float* out) {
  const int k = opt.kernel_size, half = k / 2, s = opt.supersample;
  for (int dy = -half; dy <= half; ++dy)
    for (int dx = -half; dx <= half; ++dx) {
      double acc[3] = {0, 0, 0};
      for (int b = 0; b < s; ++b)
        for (int a = 0; a < s; ++a) {
          const cv::Point2d u(px + dx + (a + 0.5) / s - 0.5, py + dy + (b + 0.5) / s - 0.5);
          float v[3];
          if (!bilinear(img, geometry::apply(h, u), v)) return false;
          for (int c = 0; c < 3; ++c) acc[c] += v[c];
        }
      for (int c = 0; c < 3; ++c)
        // Noise makes dark exit pixels slightly negative; Rd is not, and readers refuse it.
        out[window_index(k, dx, dy, c)] = float(std::max(0.0, acc[c] / (s * s) * opt.white_balance[c]));
    }
  return true;
}

}  // namespace

bool ExtractOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (kernel_size < 1 || kernel_size % 2 == 0)
    return fail("the kernel size must be odd and positive, got " + std::to_string(kernel_size));
  if (supersample < 1 || supersample > 16)
    return fail("supersample must be in 1..16, got " + std::to_string(supersample));
  if (!(pixel_pitch_mm > 0)) return fail("the pixel pitch must be positive");
  for (double g : white_balance)
    if (!(g > 0) || !std::isfinite(g)) return fail("white balance gains must be positive and finite");
  return true;
}

std::array<double, 3> mean_white(const exr::Image& white, const geometry::Calibration& cal, Rect roi) {
  check_image(white, cal, "white");
  double sum[3] = {0, 0, 0};
  long n = 0;
  for (int y = 0; y < white.height; ++y)
    for (int x = 0; x < white.width; ++x) {
      const cv::Point2d p = geometry::apply(cal.h_inv, {double(x), double(y)});
      const int px = int(std::lround(p.x)), py = int(std::lround(p.y));
      if (!roi.contains(px, py)) continue;
      for (int c = 0; c < 3; ++c) sum[c] += white.at(x, y, c);
      ++n;
    }
  if (n == 0)
    throw Error("no camera pixel of the white capture lies inside the ROI " + to_string(roi),
                "check that the homography belongs to this rig");
  return {sum[0] / n, sum[1] / n, sum[2] / n};
}

std::array<double, 3> white_balance_gains(const std::array<double, 3>& white,
                                          const std::array<double, 3>& reference) {
  std::array<double, 3> g{};
  for (int c = 0; c < 3; ++c) {
    if (!(white[c] > 0) || !std::isfinite(white[c]))
      throw Error("the white capture's mean in channel " + std::to_string(c) + " is " +
                      std::to_string(white[c]) + "; white balance needs it positive",
                  "check the white capture, or give the gains with --gains");
    g[c] = reference[c] / white[c];
  }
  return g;
}

Info extract_info(const acquire::PatternSet& set, const ExtractOptions& opt) {
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
  Info info;
  info.roi = set.roi;
  info.width = set.roi.w;
  info.height = set.roi.h;
  info.kernel_size = opt.kernel_size;
  info.pixel_pitch_mm = opt.pixel_pitch_mm;
  info.white_balance = opt.white_balance;
  return info;
}

ExtractStats extract_responses(const acquire::PatternSet& set, const geometry::Calibration& cal,
                               const ImageSource& source, Writer& out, const ExtractOptions& opt,
                               const Progress& progress) {
  std::string why;
  if (!opt.IsValid(&why)) throw Error(why);
  if (opt.kernel_size > set.spacing)
    throw Error("the kernel size " + std::to_string(opt.kernel_size) + " is larger than the grid spacing " +
                    std::to_string(set.spacing) + ": neighbouring lit points would fall in one window",
                "use --kernel-size " + std::to_string(set.spacing % 2 ? set.spacing : set.spacing - 1) +
                    " or less, or acquire with a larger spacing");
  if (cal.projector != set.projector)
    throw Error("the homography is for a " + to_string(cal.projector) + " projector, the patterns for " +
                    to_string(set.projector),
                "fit the homography with this pattern set's rig");
  const Rect roi = set.roi;
  const Info& info = out.info();
  // Which pattern lights each ROI pixel: all must be lit exactly once.
  std::vector<int> owner(std::size_t(roi.w) * roi.h, -1);
  std::map<int, std::vector<int>> by_row_origin;  // origin_y -> patterns
  for (std::size_t k = 0; k < set.patterns.size(); ++k) {
    const auto& p = set.patterns[k];
    if (p.kind != acquire::PatternKind::kGrid) continue;
    by_row_origin[p.origin_y].push_back(int(k));
    for (int j = 0; j < p.count_y; ++j)
      for (int i = 0; i < p.count_x; ++i) {
        const int x = p.origin_x + i * p.step, y = p.origin_y + j * p.step;
        if (!roi.contains(x, y)) continue;
        int& o = owner[std::size_t(y - roi.y) * roi.w + (x - roi.x)];
        if (o >= 0)
          throw Error("projector pixel (" + std::to_string(x) + ", " + std::to_string(y) +
                          ") is lit by two grid patterns", "regenerate the pattern set with proj-pattern");
        o = int(k);
      }
  }
  for (int y = 0; y < roi.h; ++y)
    for (int x = 0; x < roi.w; ++x)
      if (owner[std::size_t(y) * roi.w + x] < 0)
        throw Error("the grid patterns do not cover the ROI: projector pixel (" + std::to_string(roi.x + x) +
                        ", " + std::to_string(roi.y + y) + ") is never lit",
                    "pass the complete pattern set (all S x S grid patterns)");

  ExtractStats stats;
  stats.points = roi.w * roi.h;
  const std::size_t row_floats = info.row_floats();
  const std::size_t row_bytes = row_floats * sizeof(float) + std::size_t(roi.w);
  const std::size_t chunk_rows = std::max<std::size_t>(1, opt.memory_budget / row_bytes);
  const std::size_t window = info.window() * 3;
  int groups_done = 0;
  for (const auto& [oy, members] : by_row_origin) {
    std::vector<int> rows;  // ROI rows this group fills
    for (int y = oy; y < roi.y + roi.h; y += set.spacing)
      if (y >= roi.y) rows.push_back(y - roi.y);
    for (std::size_t r0 = 0; r0 < rows.size(); r0 += chunk_rows) {
      const std::size_t n = std::min(chunk_rows, rows.size() - r0);
      std::vector<float> buf(n * row_floats, 0.0f);
      std::vector<std::uint8_t> valid(n * std::size_t(roi.w), 0);
      ++stats.chunks;
      for (int k : members) {
        const auto& p = set.patterns[std::size_t(k)];
        const exr::Image img = source(p);
        check_image(img, cal, p.id);
        ++stats.images_read;
        for (std::size_t r = 0; r < n; ++r) {
          const int y = rows[r0 + r];
          for (int i = 0; i < p.count_x; ++i) {
            const int px = p.origin_x + i * p.step, py = roi.y + y;
            if (!roi.contains(px, py)) continue;
            const std::size_t col = std::size_t(px - roi.x);
            float* dst = buf.data() + r * row_floats + col * window;
            if (response(img, cal.h, px, py, opt, dst))
              valid[r * roi.w + col] = 1;
            else
              std::fill(dst, dst + window, 0.0f);
          }
        }
      }
      for (std::size_t r = 0; r < n; ++r) {
        out.write_rows(rows[r0 + r], 1, std::span<const float>(buf.data() + r * row_floats, row_floats),
                       std::span<const std::uint8_t>(valid.data() + r * roi.w, std::size_t(roi.w)));
        for (std::size_t x = 0; x < std::size_t(roi.w); ++x) stats.valid += valid[r * roi.w + x];
      }
    }
    ++groups_done;
    if (progress && !progress(double(groups_done) / double(by_row_origin.size()), "extracting"))
      throw Cancelled();
  }
  return stats;
}

Comparison compare(const Reader& measured, const Reader& truth) {
  const Info& a = measured.info();
  const Info& b = truth.info();
  if (a.width != b.width || a.height != b.height || a.kernel_size != b.kernel_size || !(a.roi == b.roi))
    throw Error("the truth " + quote(truth.path().string()) + " has another grid, ROI or kernel size",
                "compare with the truth of the same sample and K");
  const auto va = measured.valid(), vb = truth.valid();
  std::vector<float> ra(a.row_floats()), rb(b.row_floats());
  std::vector<double> errors, energy;
  const std::size_t window = a.window() * 3;
  for (int y = 0; y < a.height; ++y) {
    measured.read_rows(y, 1, ra);
    truth.read_rows(y, 1, rb);
    for (int x = 0; x < a.width; ++x) {
      const std::size_t i = std::size_t(y) * a.width + x;
      if (!va[i] || !vb[i]) continue;
      double num = 0, den = 0;
      for (std::size_t k = 0; k < window; ++k) {
        const double d = double(ra[x * window + k]) - rb[x * window + k];
        num += d * d;
        den += double(rb[x * window + k]) * rb[x * window + k];
      }
      if (den > 0) errors.push_back(std::sqrt(num / den));
      for (int c = 0; c < 3; ++c) {
        double sa = 0, sb = 0;
        for (std::size_t k = std::size_t(c); k < window; k += 3) sa += ra[x * window + k], sb += rb[x * window + k];
        if (sb > 0) energy.push_back(std::abs(sa - sb) / sb);
      }
    }
  }
  Comparison c;
  c.points = int(errors.size());
  if (errors.empty()) return c;
  std::sort(errors.begin(), errors.end());
  c.median = errors[errors.size() / 2];
  c.p95 = errors[std::min(errors.size() - 1, std::size_t(0.95 * double(errors.size())))];
  double s = 0;
  for (double e : errors) s += e;
  c.mean = s / double(errors.size());
  std::sort(energy.begin(), energy.end());
  if (!energy.empty()) {
    c.energy_median = energy[energy.size() / 2];
    c.energy_p95 = energy[std::min(energy.size() - 1, std::size_t(0.95 * double(energy.size())))];
  }
  return c;
}

}  // namespace tl::responses
