// undo_input_defocus against an independent forward model: responses of an analytic material
// defined everywhere (on and off the grid, inside and beyond the window), lit through the
// defocus taps, then undone on the grid.
#include "responses/defocus.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "camera/psf.h"
#include "factor/test_responses.h"
#include "support/test_util.h"

namespace tl::responses {
namespace {

using test_support::TempDirTest;

constexpr int kW = 14, kH = 12, kK = 9, kR = kK / 2;

// R'(p, d) of a material whose albedo and fall-off vary across the grid and per channel;
// defined for any point and offset.
double truth(int px, int py, int dx, int dy, int c) {
  const double albedo = 0.6 + 0.25 * std::sin(0.35 * px + 0.5) * std::cos(0.27 * py) + 0.05 * c;
  const double reach = 1.1 + 0.4 * std::cos(0.21 * px - 0.3 * py) + 0.3 * c;
  const double r = std::hypot(dx, dy + 0.3 * c);
  return albedo * std::exp(-r / reach) / (reach * reach);
}

Info grid() { return factor::testing::grid(kW, kH, kK); }

// The measured responses: sum_e w(ex) w(ey) R'(p + e, d - e); with `lost` the light beyond
// the grid enters nothing.
std::vector<float> defocused(double sigma, bool lost) {
  const std::vector<double> w = camera::defocus_taps(sigma);
  const int h = int(w.size() / 2);
  std::vector<float> out(grid().row_floats() * kH);
  std::size_t i = 0;
  for (int py = 0; py < kH; ++py)
    for (int px = 0; px < kW; ++px)
      for (int dy = -kR; dy <= kR; ++dy)
        for (int dx = -kR; dx <= kR; ++dx)
          for (int c = 0; c < 3; ++c) {
            double s = 0;
            for (int ey = -h; ey <= h; ++ey)
              for (int ex = -h; ex <= h; ++ex) {
                const int qx = px + ex, qy = py + ey;
                if (lost && (qx < 0 || qx >= kW || qy < 0 || qy >= kH)) continue;
                s += w[std::size_t(ex + h)] * w[std::size_t(ey + h)] * truth(qx, qy, dx - ex, dy - ey, c);
              }
            out[i++] = float(s);
          }
  return out;
}

std::vector<float> exact() {
  std::vector<float> out;
  for (int py = 0; py < kH; ++py)
    for (int px = 0; px < kW; ++px)
      for (int dy = -kR; dy <= kR; ++dy)
        for (int dx = -kR; dx <= kR; ++dx)
          for (int c = 0; c < 3; ++c) out.push_back(float(truth(px, py, dx, dy, c)));
  return out;
}

struct Errors {
  double max_interior = 0, max_border = 0;  // of ||R - T|| / ||T|| per response
};

Errors errors(const std::vector<float>& r, const std::vector<std::uint8_t>& valid) {
  const std::vector<float> t = exact();
  const std::size_t win = std::size_t(kK) * kK * 3;
  Errors e;
  for (int py = 0; py < kH; ++py)
    for (int px = 0; px < kW; ++px) {
      if (!valid[std::size_t(py) * kW + px]) continue;
      double num = 0, den = 0;
      for (std::size_t k = 0; k < win; ++k) {
        const std::size_t i = (std::size_t(py) * kW + px) * win + k;
        num += (double(r[i]) - t[i]) * (double(r[i]) - t[i]);
        den += double(t[i]) * t[i];
      }
      const double err = std::sqrt(num / den);
      const bool border = px == 0 || py == 0 || px == kW - 1 || py == kH - 1;
      (border ? e.max_border : e.max_interior) = std::max(border ? e.max_border : e.max_interior, err);
    }
  return e;
}

class UndoDefocus : public TempDirTest {
 protected:
  // Writes `data` as responses, undoes the defocus, returns the result.
  std::vector<float> undo(const std::vector<float>& data, const DefocusOptions& opt,
                          std::vector<std::uint8_t> valid = {}, DefocusStats* stats = nullptr) {
    if (valid.empty()) valid.assign(std::size_t(kW) * kH, 1);
    const auto in_path = dir_ / "in.h5", out_path = dir_ / "out.h5";
    {
      Writer w(in_path, grid());
      w.write_rows(0, kH, data, valid);
      w.commit();
    }
    const Reader in(in_path);
    Writer out(out_path, grid());
    const DefocusStats s = undo_input_defocus(in, out, opt);
    if (stats) *stats = s;
    out.commit();
    std::vector<float> r(grid().row_floats() * kH);
    Reader(out_path).read_rows(0, kH, r);
    return r;
  }
};

TEST_F(UndoDefocus, RecoversTheResponsesOfASampleThatEndsAtTheGrid) {
  for (double sigma : {0.3, 0.6}) {
    const std::vector<float> measured = defocused(sigma, true);
    const std::vector<std::uint8_t> all(std::size_t(kW) * kH, 1);
    const Errors before = errors(measured, all);
    DefocusOptions opt;
    opt.defocus_px = sigma;
    opt.beyond_grid = BeyondGrid::kNothing;
    const Errors after = errors(undo(measured, opt), all);
    // Left in, the defocus moves 30-60% of each peak into the neighbours' responses.
    EXPECT_GT(before.max_interior, 0.2) << sigma;
    // Undone, what is left is the window's extrapolated tail and lambda.
    EXPECT_LT(after.max_interior, 0.01) << sigma;
    EXPECT_LT(after.max_border, 0.01) << sigma;
  }
}

TEST_F(UndoDefocus, EstimatesTheLightThatEntersPastTheGridFromTheNearestPoints) {
  const std::vector<float> measured = defocused(0.3, false);
  const std::vector<std::uint8_t> all(std::size_t(kW) * kH, 1);
  DefocusOptions opt;
  opt.defocus_px = 0.3;
  const Errors sample = errors(undo(measured, opt), all);
  EXPECT_LT(sample.max_interior, 0.01);
  // The border's points borrow their neighbour's response for the light that entered past
  // the grid; this material's albedo changes by up to 9% from one point to the next.
  EXPECT_LT(sample.max_border, 0.035);
  // Taking that light as lost (the wrong scene) leaves the border's points far off.
  opt.beyond_grid = BeyondGrid::kNothing;
  EXPECT_GT(errors(undo(measured, opt), all).max_border, 0.05);
}

TEST_F(UndoDefocus, PointsNotMeasuredAreBordersAndStayEmpty) {
  std::vector<float> measured = defocused(0.3, false);
  std::vector<std::uint8_t> valid(std::size_t(kW) * kH, 1);
  const int hole = 5 * kW + 6;
  valid[std::size_t(hole)] = 0;
  const std::size_t win = std::size_t(kK) * kK * 3;
  std::fill_n(measured.begin() + std::ptrdiff_t(hole * win), win, 0.0f);
  DefocusOptions opt;
  opt.defocus_px = 0.3;
  const std::vector<float> r = undo(measured, opt, valid);
  EXPECT_TRUE(std::all_of(r.begin() + std::ptrdiff_t(hole * win), r.begin() + std::ptrdiff_t((hole + 1) * win),
                          [](float v) { return v == 0; }));
  EXPECT_LT(errors(r, valid).max_interior, 0.02);
}

TEST_F(UndoDefocus, TheRowBlocksDoNotChangeTheResult) {
  const std::vector<float> measured = defocused(0.6, false);
  DefocusOptions opt;
  opt.defocus_px = 0.6;
  DefocusStats whole, rows;
  const std::vector<float> a = undo(measured, opt, {}, &whole);
  opt.memory_budget = 1;  // one output row per block
  const std::vector<float> b = undo(measured, opt, {}, &rows);
  EXPECT_EQ(whole.blocks, 1);
  EXPECT_EQ(rows.blocks, kH);
  EXPECT_EQ(a, b);
  EXPECT_EQ(whole.rows_per_output_row, 1.0);
  EXPECT_GT(rows.rows_per_output_row, 3.0);  // each row with the rows its lines reach
  // The budget one block takes holds every row at once, however many its halo would add.
  DefocusStats exact, short_of;
  opt.memory_budget = defocus_one_block_bytes(grid());
  EXPECT_EQ(undo(measured, opt, {}, &exact), a);
  EXPECT_EQ(exact.blocks, 1);
  opt.memory_budget -= 1;
  EXPECT_EQ(undo(measured, opt, {}, &short_of), a);
  EXPECT_GT(short_of.blocks, 1);
}

TEST_F(UndoDefocus, ASharpProjectorCopies) {
  const std::vector<float> measured = defocused(0.0, false);
  DefocusStats s;
  EXPECT_EQ(undo(measured, DefocusOptions{}, {}, &s), measured);
  EXPECT_EQ(s.spectrum_min, 1.0);
}

TEST(DefocusSpectrum, FallsWithTheDefocus) {
  EXPECT_EQ(defocus_spectrum_min(0), 1.0);
  const double a = defocus_spectrum_min(0.3), b = defocus_spectrum_min(0.6), c = defocus_spectrum_min(1.0);
  EXPECT_GT(a, 0.25);
  EXPECT_LT(a, 0.45);
  EXPECT_LT(b, a);
  EXPECT_LT(c, b);
}

TEST(DefocusOptions, RefusesImpossibleValues) {
  std::string why;
  DefocusOptions o;
  o.defocus_px = -1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("[0, 5]"), std::string::npos) << why;
  o.defocus_px = NAN;
  EXPECT_FALSE(o.IsValid(&why));
  o = {};
  o.tikhonov = -1;
  EXPECT_FALSE(o.IsValid(&why));
  o.tikhonov = INFINITY;
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace tl::responses
