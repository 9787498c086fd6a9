// extract_responses through the virtual rig against rig-sim truth: a sample of ground-truth
// responses seen through small.json (noise on), captured with the crude HDR merge of
// sim/crude_hdr.h (hdr-merge is not in yet), demosaiced, extracted with the true homography.
#include "responses/extract.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "sim/crude_hdr.h"
#include "sim/material.h"
#include "sim/rig.h"
#include "sim/truth.h"
#include "sim/virtual_rig.h"
#include "util/error.h"

namespace tl::responses {
namespace {

namespace fs = std::filesystem;

fs::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

struct Scene {
  fs::path dir, truth;
  acquire::PatternSet set;
  geometry::Calibration cal;
  std::map<std::string, exr::Image> images;  // grid captures and "white"
};

// A 64 x 64 sample of `material` at projector (96, 64) of the small rig, K = 15, spacing 15.
Scene capture(const std::string& material, const std::string& tag) {
  Scene s;
  s.dir = fs::temp_directory_path() / ("tl-extract-" + tag + "-" + std::to_string(::getpid()));
  fs::create_directories(s.dir);
  sim::Material m = sim::load_material(source_dir() / "examples/materials" / (material + ".json"), "small");
  m.width = m.height = 64;
  s.truth = s.dir / "truth.h5";
  sim::TruthOptions topt;
  topt.origin_x = 96;
  topt.origin_y = 64;
  sim::write_truth(m, s.truth, topt);

  sim::RigOptions rig_opt = sim::read_rig(source_dir() / "examples/rigs/small.json");
  rig_opt.scene.responses = s.truth;
  acquire::PatternOptions popt;
  popt.projector = rig_opt.projector.resolution;
  popt.roi = {96, 64, 64, 64};
  popt.spacing = 15;
  popt.dot_spacing = 13;
  s.set = acquire::plan_patterns(popt);
  sim::VirtualRig rig(rig_opt, 5);
  s.cal = {rig.homography(), rig.inverse_homography(), rig_opt.projector.resolution,
           rig_opt.camera.resolution};
  rig.set_scene(sim::SceneKind::kCover);
  const cv::Mat white = sim::capture_rate(rig, acquire::render_pattern(s.set, s.set.find("white")));
  const cv::Mat black_cover = sim::capture_rate(rig, acquire::render_pattern(s.set, s.set.find("black")));
  const cv::Mat flat = white - black_cover;
  s.images["white"] = sim::flat_fielded_rgb(white, black_cover, flat, rig_opt.camera.cfa);
  rig.set_scene(sim::SceneKind::kSample);
  const cv::Mat black = sim::capture_rate(rig, acquire::render_pattern(s.set, s.set.find("black")));
  for (const auto& p : s.set.patterns)
    if (p.kind == acquire::PatternKind::kGrid)
      s.images[p.id] = sim::flat_fielded_rgb(sim::capture_rate(rig, acquire::render_pattern(s.set, p)),
                                             black, flat, rig_opt.camera.cfa);
  return s;
}

Comparison extract_and_compare(Scene& s, std::size_t budget, ExtractStats* stats_out = nullptr) {
  ExtractOptions opt;
  opt.kernel_size = 15;
  opt.memory_budget = budget;
  // The cover's albedo (small.json: 0.8) is the reference white: responses come out as Rd.
  const auto white = mean_white(s.images.at("white"), s.cal, s.set.roi);
  opt.white_balance = white_balance_gains(white, {0.8, 0.8, 0.8});
  const fs::path out = s.dir / "measured.h5";
  {
    Writer w(out, extract_info(s.set, opt));
    const ExtractStats st = extract_responses(
        s.set, s.cal, [&](const acquire::Pattern& p) { return s.images.at(p.id); }, w, opt);
    if (stats_out) *stats_out = st;
    w.commit();
  }
  return compare(Reader(out), Reader(s.truth));
}

void expect_close(const std::string& material) {
  Scene s = capture(material, material);
  ExtractStats st;
  const Comparison c = extract_and_compare(s, std::size_t(512) << 20, &st);
  std::printf("[ extract ] %s: %d points, relative error median %.4f p95 %.4f mean %.4f; "
              "energy error median %.4f p95 %.4f\n",
              material.c_str(), c.points, c.median, c.p95, c.mean, c.energy_median, c.energy_p95);
  EXPECT_EQ(c.points, 64 * 64);
  // Energy (each response's sum) is preserved: radiometry, flat field, white balance and the
  // footprint averaging are right. The per-response norm error is NOT yet at the issue's
  // target (median < 3%): the camera (1.1 px per projector pixel, lens blur 0.5 px) blurs the
  // lit pixel's peak, which resampling cannot undo; deconvolving with the known footprint
  // model is the missing step. This bound guards against regressions only.
  EXPECT_LT(c.energy_median, 0.03) << material;
  EXPECT_LT(c.energy_p95, 0.12) << material;
  EXPECT_LT(c.median, 0.6) << material;
  EXPECT_EQ(st.images_read, 225);
  // A budget of one row forces one chunk per row and re-reads; the result is the same.
  const Comparison tight = extract_and_compare(s, 1);
  EXPECT_DOUBLE_EQ(tight.median, c.median);
  fs::remove_all(s.dir);
}

TEST(ExtractResponses, MarbleThroughTheVirtualRig) { expect_close("marble"); }
TEST(ExtractResponses, Checker4ThroughTheVirtualRig) { expect_close("checker4"); }

TEST(ExtractResponses, RefusesKernelAboveSpacingAndIncompleteSets) {
  acquire::PatternOptions popt;
  popt.projector = {256, 192};
  popt.spacing = 5;
  acquire::PatternSet set = acquire::plan_patterns(popt);
  geometry::Calibration cal{cv::Matx33d::eye(), cv::Matx33d::eye(), {256, 192}, {256, 192}};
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
}

}  // namespace
}  // namespace tl::responses
