#include "responses/defocus.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "camera/psf.h"
#include "util/error.h"
#include "util/format.h"

namespace tl::responses {

namespace {

constexpr int kPasses = 2;  // end estimates: from the measured values, then the corrected

// Per line length n = 1..K: (A^T A + lambda I)^-1 A^T of the taps truncated to the line,
// row-major n x n, float. What the taps reach beyond the line's ends is estimated (solve()).
class LineSolver {
 public:
  LineSolver(const std::vector<double>& taps, int k, double lambda) : taps_(taps), h_(int(taps.size() / 2)) {
    m_.resize(std::size_t(k) + 1);
    for (int n = 1; n <= k; ++n) {
      Eigen::MatrixXd a = Eigen::MatrixXd::Zero(n, n);
      for (int i = 0; i < n; ++i)
        for (int e = -h_; e <= h_; ++e)
          if (i + e >= 0 && i + e < n) a(i, i + e) = taps[std::size_t(e + h_)];
      const Eigen::MatrixXd normal = a.transpose() * a + lambda * Eigen::MatrixXd::Identity(n, n);
      const Eigen::MatrixXd inv = normal.ldlt().solve(a.transpose());
      auto& out = m_[std::size_t(n)];
      out.resize(std::size_t(n) * n);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) out[std::size_t(i) * n + j] = float(inv(i, j));
    }
  }
  int half() const { return h_; }

  // One run of a line through exit o: its n points s..s+n-1, window half-width r, the grid's
  // last index `last` along this axis, `lost`: the light beyond the grid enters nothing.
  //   in(p, d), est(p, d), out(p, d): pointers to point p's element at offset d (along this
  //   axis) in the data being corrected, the estimate, and the result.
  // Beyond an end the taps reach, in this order of precedence: nothing (the grid's end, lost);
  // the window's end (exits farther than r from their point: the tail, extrapolated
  // geometrically from the end point's own fall-off at the window's edge); a point off the grid or not measured
  // (its response taken equal to the run's end point's at the same offset).
  template <typename In, typename Est, typename Out>
  void solve(int o, int s, int n, int r, int last, bool lost, In in, Est est, Out out) const {
    const int e0 = s, e1 = s + n - 1;  // the run's end points
    const bool lost_left = lost && e0 == 0, lost_right = lost && e1 == last;
    const bool tail_left = e0 == o - r, tail_right = e1 == o + r;
    // The tail's fall-off per step beyond each end: the end point's own response at the
    // window's edge over its value one step in, in [0, 1].
    const auto ratio = [&](int end, int edge, int in_step) {
      if (r == 0) return 0.0;
      const double a = *est(end, edge), b = *est(end, edge + in_step);
      return b > 0 && a > 0 ? std::min(1.0, a / b) : 0.0;
    };
    const double q_left = tail_left ? ratio(e0, r, -1) : 0, q_right = tail_right ? ratio(e1, -r, 1) : 0;
    double rhs[256];  // n <= K <= 255 (check_kernel)
    for (int i = 0; i < n; ++i) {
      double b = *in(s + i, o - s - i);
      for (int e = -h_; e <= h_; ++e) {
        const int j = i + e;  // the point s + j, off the run when j < 0 or j >= n
        if (j >= 0 && j < n) continue;
        const bool left = j < 0;
        if (left ? lost_left : lost_right) continue;
        const int end = left ? e0 : e1, beyond = left ? -j : j - (n - 1);
        double v;
        if (left ? tail_left : tail_right)
          v = *est(end, o - end) * std::pow(left ? q_left : q_right, beyond);
        else
          v = *est(end, std::clamp(o - s - j, -r, r));
        b -= taps_[std::size_t(e + h_)] * v;
      }
      rhs[i] = b;
    }
    const float* m = m_[std::size_t(n)].data();
    for (int i = 0; i < n; ++i) {
      double v = 0;
      for (int j = 0; j < n; ++j) v += double(m[std::size_t(i) * n + j]) * rhs[j];
      *out(s + i, o - s - i) = float(v);
    }
  }

 private:
  std::vector<double> taps_;
  int h_;
  std::vector<std::vector<float>> m_;
};

// Calls f(first, count) for each run of consecutive valid indices in [a, b].
template <typename Valid, typename F>
void for_each_run(int a, int b, Valid valid, F f) {
  int s = a;
  while (s <= b) {
    while (s <= b && !valid(s)) ++s;
    int e = s;
    while (e <= b && valid(e)) ++e;
    if (e > s) f(s, e - s);
    s = e;
  }
}

// Layout of a block of grid rows: [rows][W][K][K][3].
struct Layout {
  int w, k, r;
  std::size_t at(int row, int px, int dx, int dy, int c) const {
    return (((std::size_t(row) * w + px) * k + (dy + r)) * k + (dx + r)) * 3 + std::size_t(c);
  }
};

// Along x, in place: every line o_x = p_x + d_x of each of `rows` rows of `buf` (grid rows
// first_row...), kPasses times. `tmp` holds a row's estimate.
void pass_x(float* buf, int rows, int first_row, const Layout& l, std::span<const std::uint8_t> valid,
            const LineSolver& solver, bool lost) {
  const std::size_t row_floats = std::size_t(l.w) * l.k * l.k * 3;
#pragma omp parallel
  {
    std::vector<float> in(row_floats), est(row_floats);
#pragma omp for schedule(static)
    for (int row = 0; row < rows; ++row) {
      float* data = buf + std::size_t(row) * row_floats;
      std::copy(data, data + row_floats, in.data());
      const std::uint8_t* v = valid.data() + std::size_t(first_row + row) * l.w;
      for (int pass = 0; pass < kPasses; ++pass) {
        std::copy(pass == 0 ? in.data() : data, (pass == 0 ? in.data() : data) + row_floats, est.data());
        for (int dy = -l.r; dy <= l.r; ++dy)
          for (int c = 0; c < 3; ++c) {
            const auto at = [&](float* base) {
              return [&l, base, dy, c](int p, int d) { return base + l.at(0, p, d, dy, c); };
            };
            for (int ox = -l.r; ox < l.w + l.r; ++ox)
              for_each_run(std::max(0, ox - l.r), std::min(l.w - 1, ox + l.r), [&](int p) { return v[p] != 0; },
                           [&](int s, int n) { solver.solve(ox, s, n, l.r, l.w - 1, lost, at(in.data()), at(est.data()), at(data)); });
          }
      }
    }
  }
}

// Along y: the lines o_y = p_y + d_y through the output rows [y0, y1) of `buf` (grid rows
// [first_row, first_row + rows): every row those lines and their boundary estimates reach,
// clipped to the grid), in place: rows [y0, y1) end corrected, the others are left as they
// were. A line (px, dx, c) reads and writes only its own entries, so each is gathered into a
// thread's scratch, corrected there through every pass and its rows [y0, y1) put back: one
// block buffer instead of three (data, estimate, result), and the same values.
void pass_y(float* buf, int rows, int first_row, int y0, int y1, int height, const Layout& l,
            std::span<const std::uint8_t> valid, const LineSolver& solver, bool lost) {
  const std::size_t line_floats = std::size_t(rows) * l.k;  // [row][dy]
  const int last_row = first_row + rows - 1;
  const long lines = long(l.w) * l.k * 3;
#pragma omp parallel
  {
    std::vector<float> in(line_floats), est(line_floats), out(line_floats);
#pragma omp for schedule(static)
    for (long t = 0; t < lines; ++t) {
      const int px = int(t / (l.k * 3)), dx = int(t / 3 % l.k) - l.r, c = int(t % 3);
      const auto entry = [&](int row, int dy) -> float& { return buf[l.at(row, px, dx, dy, c)]; };
      for (int row = 0; row < rows; ++row)
        for (int dy = -l.r; dy <= l.r; ++dy) in[std::size_t(row) * l.k + (dy + l.r)] = entry(row, dy);
      std::copy(in.begin(), in.end(), est.begin());
      std::fill(out.begin(), out.end(), 0.0f);
      const auto at = [&](float* base) {
        return [&l, base, first_row](int p, int d) { return base + std::size_t(p - first_row) * l.k + (d + l.r); };
      };
      for (int pass = 0; pass < kPasses; ++pass) {
        // A pass feeds the next one's estimates at the runs' ends: h more lines on either side.
        const int extra = (kPasses - 1 - pass) * solver.half();
        const int olo = y0 - l.r - extra, ohi = y1 - 1 + l.r + extra;
        for (int oy = olo; oy <= ohi; ++oy)
          for_each_run(std::max(first_row, oy - l.r), std::min(last_row, oy + l.r),
                       [&](int py) { return valid[std::size_t(py) * l.w + px] != 0; },
                       [&](int s, int n) { solver.solve(oy, s, n, l.r, height - 1, lost, at(in.data()), at(est.data()), at(out.data())); });
        if (pass + 1 < kPasses) std::copy(out.begin(), out.end(), est.begin());
      }
      for (int row = y0 - first_row; row < y1 - first_row; ++row)
        for (int dy = -l.r; dy <= l.r; ++dy) entry(row, dy) = out[std::size_t(row) * l.k + (dy + l.r)];
    }
  }
}

void check_kernel(const Info& info) {
  if (info.kernel_size > 255)
    throw Error("the defocus correction supports K up to 255, the responses have K = " +
                std::to_string(info.kernel_size));
}

}  // namespace

bool DefocusOptions::IsValid(std::string* error) const {
  if (!(defocus_px >= 0 && defocus_px <= 5)) {
    if (error) *error = "the projector defocus must be in [0, 5] projector pixels, got " + format_number(defocus_px);
    return false;
  }
  if (!(tikhonov >= 0) || !std::isfinite(tikhonov)) {
    if (error) *error = "the defocus regularisation must be finite and >= 0, got " + format_number(tikhonov);
    return false;
  }
  return true;
}

double defocus_spectrum_min(double defocus_px) {
  const std::vector<double> t = camera::defocus_taps(defocus_px);
  const int h = int(t.size() / 2);
  double lo = 1;
  constexpr int kSteps = 256;
  for (int s = 0; s <= kSteps; ++s) {
    const double w = std::numbers::pi * s / kSteps;
    double f = 0;
    for (int k = -h; k <= h; ++k) f += t[std::size_t(k + h)] * std::cos(k * w);
    lo = std::min(lo, f);
  }
  return lo < 0 ? -lo * lo : lo * lo;
}

DefocusStats undo_input_defocus(const Reader& in, Writer& out, const DefocusOptions& opt,
                                const Progress& progress) {
  if (std::string why; !opt.IsValid(&why)) throw Error(why);
  const Info& info = in.info();
  check_kernel(info);
  const Layout l{info.width, info.kernel_size, info.kernel_size / 2};
  const std::vector<std::uint8_t> valid = in.valid();
  DefocusStats stats;
  stats.spectrum_min = defocus_spectrum_min(opt.defocus_px);
  const bool sharp = !(opt.defocus_px > 0);
  const bool lost = opt.beyond_grid == BeyondGrid::kNothing;
  const std::vector<double> taps = camera::defocus_taps(opt.defocus_px);
  const std::optional<LineSolver> solver =
      sharp ? std::nullopt : std::optional<LineSolver>(std::in_place, taps, info.kernel_size, opt.tikhonov);
  // B output rows need the lines through them (2r rows on either side) and the lines that
  // feed their boundary estimates (h more per pass after the first); one buffer of those.
  const std::size_t row_bytes = info.row_floats() * sizeof(float);
  const int halo = sharp ? 0 : 2 * l.r + (kPasses - 1) * solver->half();
  // Every row at once when they fit (the halo is clipped to the grid).
  const long fit = opt.memory_budget >= defocus_one_block_bytes(info)
                       ? long(info.height)
                       : long(opt.memory_budget / row_bytes) - 2L * halo;
  const int block = int(std::clamp<long>(fit, 1, info.height));
  std::vector<float> buf;
  long rows_read = 0;
  for (int y0 = 0; y0 < info.height; y0 += block) {
    const int y1 = std::min(info.height, y0 + block);
    const int r0 = std::max(0, y0 - halo), r1 = std::min(info.height, y1 + halo);
    rows_read += r1 - r0;
    const std::size_t rows_floats = std::size_t(r1 - r0) * info.row_floats();
    buf.assign(rows_floats, 0.0f);
    in.read_rows(r0, r1 - r0, buf);
    float* first = buf.data() + std::size_t(y0 - r0) * info.row_floats();
    if (!sharp) {
      pass_x(buf.data(), r1 - r0, r0, l, valid, *solver, lost);
      pass_y(buf.data(), r1 - r0, r0, y0, y1, info.height, l, valid, *solver, lost);
    }
    const std::size_t count = std::size_t(y1 - y0) * info.row_floats();
    for (std::size_t i = 0; i < count; ++i)
      if (first[i] < 0) {
        first[i] = 0;
        ++stats.clipped;
      }
    out.write_rows(y0, y1 - y0, std::span<const float>(first, count),
                   std::span<const std::uint8_t>(valid.data() + std::size_t(y0) * info.width,
                                                 std::size_t(y1 - y0) * info.width));
    ++stats.blocks;
    report(progress, double(y1) / info.height, "undoing the projector's defocus");
  }
  stats.rows_per_output_row = info.height > 0 ? double(rows_read) / info.height : 1;
  return stats;
}

std::size_t defocus_one_block_bytes(const Info& info) {
  return std::size_t(info.height) * info.row_floats() * sizeof(float);
}

}  // namespace tl::responses
