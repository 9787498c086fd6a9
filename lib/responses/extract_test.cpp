// extract_responses through the virtual rig against rig-sim truth: a sample of ground-truth
// responses seen through small.json (noise on), captured with the crude HDR merge of
// tests/support/crude_hdr.h, demosaiced, extracted with the true mapping and blur
// (tests/support/extract_scene.h). bench/extract.cpp measures more cases.
#include "responses/extract.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <vector>

#include "support/extract_scene.h"
#include "util/error.h"

namespace tl::responses {
namespace {

namespace fs = std::filesystem;
using fixture::Scene;
using fixture::SceneOptions;

// The inversion as the tool runs it on this scene: its K, the rig's true PSF and mosaic.
ExtractOptions true_model(const Scene& s, int kernel_size) {
  ExtractOptions opt;
  opt.kernel_size = kernel_size;
  opt.psf = s.rig.camera.psf();
  opt.cfa = s.rig.camera.cfa;
  return opt;
}

// A 64 x 64 sample of `material` at projector (96, 64) of small.json (rotated 3 degrees,
// scale 1.1, tilted; noise, gain and vignetting on), K = 15, spacing 15; `scale` replaces the
// rig's (with a camera large enough to see the projector).
struct Figures {
  Comparison inverted, resampled;
  Comparison window;  // the window solver at the sparse weight, where `solver` was kPattern
  ExtractStats stats;
};

Figures extract(const std::string& material, double scale = 0,
                ExtractOptions::Solver solver = ExtractOptions::Solver::kWindow) {
  SceneOptions so;
  so.material = material;
  if (scale > 0)
    so.edit = [scale](sim::RigOptions& r) {
      r.geometry.scale = scale;
      r.camera.resolution = {int(r.projector.resolution.w * scale * 1.15) + 8,
                             int(r.projector.resolution.h * scale * 1.15) + 8};
    };
  Scene s;
  fixture::capture(so, s);
  ExtractOptions opt = true_model(s, 15);
  opt.solver = solver;
  Figures f;
  f.inverted = fixture::extract_and_compare(s, opt, &f.stats);
  const Comparison& c = f.inverted;
  if (f.stats.solver == "pattern") {
    ExtractOptions w = opt;
    w.solver = ExtractOptions::Solver::kWindow;
    w.tikhonov = kTikhonovSparse;
    ExtractStats ws;
    f.window = fixture::extract_and_compare(s, w, &ws);
    EXPECT_EQ(ws.solver, "window");
    std::printf("[ extract ] %s, scale %.2f: window solver (tikhonov %g) median %.4f p95 %.4f\n", material.c_str(),
                s.rig.geometry.scale, ws.tikhonov, f.window.median, f.window.p95);
  }
  ExtractOptions plain = opt;
  plain.invert = false;
  f.resampled = fixture::extract_and_compare(s, plain);
  std::printf("[ extract ] %s, scale %.2f: %d points, relative error median %.4f p95 %.4f mean %.4f; "
              "energy error median %.4f p95 %.4f; CGLS iterations mean %.1f max %d, %d unconverged, "
              "residual median %.4f; resampled: median %.4f p95 %.4f\n",
              material.c_str(), s.rig.geometry.scale, c.points, c.median, c.p95, c.mean, c.energy_median,
              c.energy_p95, f.stats.iterations_mean, f.stats.iterations_max, f.stats.unconverged,
              f.stats.residual_median, f.resampled.median, f.resampled.p95);
  EXPECT_EQ(c.points, 64 * 64);
  EXPECT_EQ(f.stats.valid, 64 * 64);
  EXPECT_EQ(f.stats.images_read, 225);
  EXPECT_EQ(f.stats.unconverged, 0);
  // Energy (each response's sum) is preserved: radiometry, flat field, white balance and the
  // footprint averaging are right, and the fit keeps the resampled sums.
  EXPECT_LT(c.energy_median, 0.03) << material;
  EXPECT_LT(c.energy_p95, 0.12) << material;
  // A budget of one row forces one chunk per row and re-reads; the result is the same.
  opt.memory_budget = 1;
  const Comparison tight = fixture::extract_and_compare(s, opt);
  EXPECT_DOUBLE_EQ(tight.median, c.median);
  EXPECT_DOUBLE_EQ(tight.p95, c.p95);
  return f;
}

// At small.json's 1.1 camera pixels per projector pixel the Bayer mosaic holds 0.3 red, 0.6
// green and 0.3 blue samples per unknown: no channel is determined on its own, and the
// issue's target (median < 3%, p95 < 8%) is NOT met here; the coupled fit (channels tied by
// their shapes) reaches a third to a half of the resampling's error (median: marble 13.5%,
// checker4 22.6%). These bounds guard against regressions.
void expect_better(const std::string& material) {
  const Figures f = extract(material);
  EXPECT_TRUE(f.stats.native[0] && f.stats.native[1] && f.stats.native[2]);
  // Red and blue are coupled to green: solved per window, with the sparse mosaic's weight.
  EXPECT_EQ(f.stats.solver, "window");
  EXPECT_DOUBLE_EQ(f.stats.tikhonov, kTikhonovSparse);
  EXPECT_LT(f.inverted.median, 0.25) << material;
  EXPECT_LT(f.inverted.p95, 0.40) << material;
  EXPECT_GT(f.resampled.median, 1.5 * f.inverted.median) << material;
}

TEST(ExtractResponses, MarbleThroughTheVirtualRig) { expect_better("marble"); }
TEST(ExtractResponses, Checker4ThroughTheVirtualRig) { expect_better("checker4"); }

// Where the mosaic samples every channel densely enough (scale 2.5: 1.6 red samples per
// unknown) the independent fit of each channel to its own samples reaches the target.
TEST(ExtractResponses, MeetsTheTargetWhereTheMosaicSuffices) {
  const Figures f = extract("marble", 2.5, ExtractOptions::Solver::kPattern);
  EXPECT_TRUE(f.stats.native[0] && f.stats.native[1] && f.stats.native[2]);
  EXPECT_LT(f.inverted.median, 0.03);
  EXPECT_LT(f.inverted.p95, 0.08);
  // Every channel dense: the pattern solver at the dense weight does at least as well as the
  // window solver at the sparse one (it is exact where CG stops at its tolerance, and sees
  // every pixel).
  EXPECT_EQ(f.stats.solver, "pattern");
  EXPECT_DOUBLE_EQ(f.stats.tikhonov, kTikhonovDense);
  EXPECT_GT(f.stats.factor_nonzeros, 0u);
  EXPECT_LT(f.inverted.median, 1.02 * f.window.median);
  EXPECT_LT(f.inverted.p95, 1.02 * f.window.p95);
  EXPECT_GT(f.resampled.median, 0.1);  // the camera's blur, which resampling keeps
}

// An ROI at the projector's corner: the windows of its first rows and columns reach past the
// projector's edge, where the pattern solver has no unknowns. There the responses are 0 (no
// camera pixel measures light beyond the projector), the rest finite, and a second run (on
// memory the first one freed) gives the same values.
TEST(ExtractResponses, PatternSolverWindowsPastTheProjectorsEdgeAreZero) {
  SceneOptions so;
  so.roi_x = so.roi_y = 1;
  so.size = 64;  // the fixture's homography needs its dots
  so.kernel_size = so.spacing = 5;
  Scene s;
  fixture::capture(so, s);
  ExtractOptions opt = true_model(s, 5);
  opt.solver = ExtractOptions::Solver::kPattern;
  opt.coupling = 0;
  ExtractStats st;
  fixture::extract_and_compare(s, opt, &st);
  ASSERT_EQ(st.solver, "pattern");
  EXPECT_EQ(st.valid, 64 * 64);
  const fs::path first = s.dir / "first.h5";
  fs::copy_file(s.dir / "measured.h5", first);
  fixture::extract_and_compare(s, opt);
  const Reader a(first), b(s.dir / "measured.h5");
  const Info& info = a.info();
  std::vector<float> ra(info.row_floats()), rb(info.row_floats());
  int beyond = 0;
  for (int y = 0; y < info.height; ++y) {
    a.read_rows(y, 1, ra);
    b.read_rows(y, 1, rb);
    for (std::size_t i = 0; i < ra.size(); ++i) {
      ASSERT_TRUE(std::isfinite(ra[i])) << "row " << y;
      ASSERT_EQ(ra[i], rb[i]) << "row " << y;
    }
    for (int x = 0; x < info.width; ++x)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          // Projector pixel (1 + x + dx, 1 + y + dy) is outside when either is negative.
          if (1 + x + dx >= 0 && 1 + y + dy >= 0) continue;
          ++beyond;
          for (int c = 0; c < 3; ++c)
            EXPECT_EQ(ra[std::size_t(x) * info.window() * 3 + window_index(5, dx, dy, c)], 0.0f)
                << "(" << x << ", " << y << ") offset (" << dx << ", " << dy << ")";
        }
  }
  EXPECT_GT(beyond, 0);
}

// The coupling's weights differ per point: no single normal matrix, so no pattern solve.
TEST(ExtractResponses, PatternSolverRefusesCoupledChannels) {
  SceneOptions so;
  so.size = 64;
  so.kernel_size = so.spacing = 5;
  Scene s;
  fixture::capture(so, s);
  ExtractOptions opt = true_model(s, 5);
  opt.solver = ExtractOptions::Solver::kPattern;
  try {
    fixture::extract_and_compare(s, opt);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot tie"), std::string::npos) << e.what();
  }
  // Uncoupled, the same sparse mosaic solves by pattern (red and blue fitted to the
  // demosaiced image, scaled to the resampled sums) and agrees with the window solver.
  opt.coupling = 0;
  ExtractStats ps, ws;
  const Comparison p = fixture::extract_and_compare(s, opt, &ps);
  opt.solver = ExtractOptions::Solver::kWindow;
  const Comparison w = fixture::extract_and_compare(s, opt, &ws);
  EXPECT_EQ(ps.solver, "pattern");
  EXPECT_EQ(ws.solver, "window");
  EXPECT_EQ(ps.valid, 64 * 64);
  EXPECT_LT(p.median, 1.1 * w.median);
  EXPECT_LT(p.energy_median, 0.03);
}

TEST(ExtractResponses, RefusesKernelAboveSpacingAndIncompleteSets) {
  acquire::PatternOptions popt;
  popt.projector = {256, 192};
  popt.spacing = 5;
  acquire::PatternSet set = acquire::plan_patterns(popt);
  geometry::Calibration cal = camera::pinhole(cv::Matx33d::eye(), {256, 192}, {256, 192});
  ExtractOptions opt;
  opt.kernel_size = 7;
  const fs::path out = fs::temp_directory_path() / ("tl-extract-err-" + std::to_string(::getpid()) + ".h5");
  auto src = [](const acquire::Pattern&) { return exr::Image(256, 192, 3); };
  {
    Writer w(out, extract_info(set, opt));
    EXPECT_THROW(extract_responses(set, cal, src, w, opt), Error);
  }
  opt.kernel_size = 5;
  const auto first_grid = std::find_if(set.patterns.begin(), set.patterns.end(), [](const acquire::Pattern& p) {
    return p.kind == acquire::PatternKind::kGrid;
  });
  set.patterns.erase(first_grid);
  {
    Writer w(out, extract_info(set, opt));
    try {
      extract_responses(set, cal, src, w, opt);
      FAIL() << "no error";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("do not cover"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(white_balance_gains({1, 0, 1}, {1, 1, 1}), Error);
  // The inversion's options are checked before anything is read.
  for (auto edit : std::vector<std::function<void(ExtractOptions&)>>{
           [](ExtractOptions& o) { o.psf.sigma_px = -1; }, [](ExtractOptions& o) { o.margin = -1; },
           [](ExtractOptions& o) { o.tikhonov = NAN; }, [](ExtractOptions& o) { o.max_iterations = 0; },
           [](ExtractOptions& o) { o.tolerance = 0; }}) {
    ExtractOptions bad = opt;
    edit(bad);
    std::string why;
    EXPECT_FALSE(bad.IsValid(&why));
    EXPECT_THROW(extract_info(set, bad), Error) << why;
  }
}

TEST(ExtractResponses, SolverNamesParseAndOthersAreRefused) {
  using Solver = ExtractOptions::Solver;
  EXPECT_EQ(parse_solver("auto"), Solver::kAuto);
  EXPECT_EQ(parse_solver("window"), Solver::kWindow);
  EXPECT_EQ(parse_solver("pattern"), Solver::kPattern);
  EXPECT_THROW(parse_solver("Pattern"), tl::Error);
  EXPECT_THROW(parse_solver(""), tl::Error);
}

}  // namespace
}  // namespace tl::responses
