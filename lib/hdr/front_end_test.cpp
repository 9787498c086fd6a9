// The acquisition front end end to end on the virtual rig: capture_bracket -> merge_bracket
// -> black level and its 99% rule -> flat field -> demosaic, checked against the rig's
// noise-free truth (sim/virtual_rig.h: signal_rate, background_rate, flat_fielded_radiance).
//
// The rig is examples/rigs/small.json with a 12-bit ADC (full well 65,500 e- at 16 e-/DN)
// and a 32 x 32 checker4 sample; brackets of the sample run to 16 s (translucent light is
// faint), those of the cover to 2 s.
//
// Tolerances, and why:
//  - Radiance: median relative error < 1% over the pixels whose true signal exceeds 1% of
//    its maximum (issue 4); the p95 is reported, not bounded. What remains is shot noise, and
//    it is why the rig has 12 bits: with small.json's 10 bits a pixel bright enough to
//    saturate at 2/30 s has one usable sample of at most ~940 DN (15,000 e-, 0.8% noise), and
//    the medians measured 0.8% after the merge and 1.1% after the flat division (which adds
//    the flat's own noise). The faint grid on the sample is noise-limited the same way: its
//    merge median fell from 1.6% (2 s) to 0.87% (8 s) and 0.65% (16 s), as 1 / sqrt(t),
//    while the median signed error stayed within 0.05%.
//  - Black level: the pedestal within 0.1 DN of black_offset_dn; the mean of the per-pixel
//    black means within 3 standard errors of the rig's mean background rate; per pixel,
//    |mean - truth| below one standard error sqrt(var / n) for 68% +- 4% of the pixels
//    (Student t with n - 1 = 23 degrees of freedom: 67.3%), which checks both the means and
//    the variances the 99% rule relies on.
//  - 99% rule: of the pixels with a true signal of exactly 0, the fraction that survives is
//    what the Student t predicts for n = 24 captures (1.6%), within a factor 1.5; no pixel
//    above 1% of the maximum is zeroed.
//  - Demosaic: against the per-channel truth at least 2 pixels from the borders. Malvar is
//    exact only where the channels are locally affine; on the grid's dots (one projector
//    pixel, about one camera pixel) no pixel is smooth and the interpolation error reaches
//    17% (median), not the merge. So the white patterns are compared where Malvar reproduces
//    the noise-free truth itself within 0.3% (the truth is smooth there), the grid patterns
//    on the mosaic sites (each pixel's own colour, which demosaicing keeps).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <unistd.h>

#include "acquire/bracket.h"
#include "acquire/patterns.h"
#include "demosaic/demosaic.h"
#include "hdr/black.h"
#include "hdr/flat.h"
#include "hdr/merge.h"
#include "sim/material.h"
#include "sim/truth.h"
#include "sim/virtual_rig.h"
#include "support/relative_error.h"

namespace tl::hdr {
namespace {

namespace fs = std::filesystem;

fs::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

constexpr int kBlackCaptures = 24;

using Errors = test_support::RelativeErrors;
using test_support::relative_errors;

std::vector<float> to_vector(const cv::Mat& m) {
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  return std::vector<float>(c.ptr<float>(), c.ptr<float>() + c.total() * c.channels());
}

std::vector<float> mosaic_of(const cv::Mat& rgb, camera::Cfa cfa) {
  std::vector<float> out(rgb.total());
  const std::vector<float> v = to_vector(rgb);
  demosaic::mosaic(v.data(), rgb.cols, rgb.rows, cfa, out.data());
  return out;
}

void report(const std::string& what, const Errors& e) {
  std::printf("[ figures  ] %-34s median %.3f%%  p95 %.3f%%  (%zu pixels)\n", what.c_str(),
              100 * e.median, 100 * e.p95, e.pixels);
}

// One rig for the whole suite: the small rig with a 32 x 32 checker4 sample in the middle
// of its projector, the patterns (black, white, a grid pattern of spacing 21), the black
// levels of both scenes and the flat.
class FrontEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One folder per process: CTest runs each test of the suite as a process of its own, in
    // parallel, and a shared folder would have one's set-up write the truth another is reading
    // (and one's tear-down remove it).
    dir_ = new fs::path(fs::path(::testing::TempDir()) / ("hdr_front_end-" + std::to_string(::getpid())));
    fs::create_directories(*dir_);
    sim::RigOptions o = sim::read_rig(source_dir() / "examples/rigs/small.json");
    o.camera.bit_depth = 12;
    sim::TruthOptions t;
    t.origin_x = 112;
    t.origin_y = 80;
    o.scene.responses = *dir_ / "checker4.h5";
    sim::write_truth(sim::load_material(source_dir() / "examples/materials/checker4.json", "small"),
                     o.scene.responses, t);
    d_ = new sim::VirtualDevices(sim::make_virtual_devices(o, 7));

    acquire::PatternOptions p;
    p.projector = o.projector.resolution;
    set_ = new acquire::PatternSet(acquire::plan_patterns(p));
    for (const char* id : {"black", "white", "grid-03-04"})
      images_[id] = acquire::render_pattern(*set_, set_->find(id));

    for (auto scene : {sim::SceneKind::kCover, sim::SceneKind::kSample}) {
      rig().set_scene(scene);
      BlackAccumulator acc;
      HdrImage img;
      for (int i = 0; i < kBlackCaptures; ++i) {
        const MergeStats s = merge_bracket(capture("black"), {}, img);
        pedestal_min_ = std::min(pedestal_min_, s.pedestal);
        pedestal_max_ = std::max(pedestal_max_, s.pedestal);
        acc.add(img);
      }
      BlackLevel& b = black_[scene == sim::SceneKind::kSample];
      acc.result(b);
      b.cfa = img.cfa;
    }
    rig().set_scene(sim::SceneKind::kCover);
    flat_ = new HdrImage(merged("white", sim::SceneKind::kCover));
  }
  static void TearDownTestSuite() {
    delete flat_;
    delete set_;
    delete d_;
    fs::remove_all(*dir_);
    delete dir_;
  }

  static sim::VirtualRig& rig() { return *d_->rig; }
  static acquire::RawBracket capture(const std::string& id) {
    acquire::BracketOptions b;
    b.settle_s = 0;
    b.longest_s = rig().scene() == sim::SceneKind::kSample ? 16 : 2;
    return acquire::capture_bracket(*d_->camera, *d_->projector, images_.at(id), id, b);
  }
  // The pattern captured in `scene` and merged with that scene's black level (the rig keeps
  // showing the pattern, so the truth accessors describe it afterwards).
  static HdrImage merged(const std::string& id, sim::SceneKind scene,
                         BlackRuleStats* rule = nullptr) {
    rig().set_scene(scene);
    HdrImage img;
    merge_bracket(capture(id), {}, img);
    const BlackRuleStats s = apply_black(img, black(scene));
    if (rule) *rule = s;
    return img;
  }
  static const BlackLevel& black(sim::SceneKind scene) {
    return black_[scene == sim::SceneKind::kSample];
  }
  static std::vector<std::uint8_t> everywhere() {
    return std::vector<std::uint8_t>(std::size_t(width()) * height(), 1);
  }
  static int width() { return rig().options().camera.resolution.w; }
  static int height() { return rig().options().camera.resolution.h; }

  static inline fs::path* dir_ = nullptr;
  static inline sim::VirtualDevices* d_ = nullptr;
  static inline acquire::PatternSet* set_ = nullptr;
  static inline std::map<std::string, cv::Mat> images_;
  static inline BlackLevel black_[2];
  static inline double pedestal_min_ = 1e9, pedestal_max_ = -1e9;
  static inline HdrImage* flat_ = nullptr;
};

const char* name(sim::SceneKind s) {
  return s == sim::SceneKind::kCover ? "cover" : "sample";
}

TEST_F(FrontEnd, BlackLevelMatchesTheRigsPedestalAndBackground) {
  const double offset = rig().options().camera.black_offset_dn;
  EXPECT_NEAR(pedestal_min_, offset, 0.1);
  EXPECT_NEAR(pedestal_max_, offset, 0.1);
  for (auto scene : {sim::SceneKind::kCover, sim::SceneKind::kSample}) {
    rig().set_scene(scene);
    const std::vector<float> truth = to_vector(rig().background_rate());
    const BlackLevel& b = black(scene);
    ASSERT_EQ(b.count, kBlackCaptures);
    double diff = 0, var = 0;
    std::size_t within = 0;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      diff += b.mean[i] - truth[i];
      var += b.variance[i] / b.count;
      within += std::abs(b.mean[i] - truth[i]) < std::sqrt(b.variance[i] / b.count);
    }
    const double n = double(truth.size());
    const double se = std::sqrt(var) / n;
    const double frac = within / n;
    std::printf(
        "[ figures  ] black (%s): mean error %.2e DN/s, standard error %.2e, "
        "within 1 SE %.1f%%\n",
        name(scene), diff / n, se, 100 * frac);
    EXPECT_LT(std::abs(diff / n), 3 * se) << name(scene);
    EXPECT_NEAR(frac, 0.68, 0.04) << name(scene);
  }
}

TEST_F(FrontEnd, TheBlackRuleZeroesTrueBlackAndKeepsTheSignal) {
  for (auto scene : {sim::SceneKind::kCover, sim::SceneKind::kSample}) {
    const HdrImage img = merged("grid-03-04", scene);
    const std::vector<float> truth = to_vector(rig().signal_rate());
    const float top = *std::max_element(truth.begin(), truth.end());
    std::size_t black = 0, survived = 0, signal = 0, lost = 0;
    for (std::size_t i = 0; i < truth.size(); ++i) {
      if (truth[i] == 0) {
        ++black;
        survived += img.pixels[i] != 0;
      } else if (truth[i] > 0.01 * top) {
        ++signal;
        lost += img.pixels[i] == 0;
      }
    }
    const double frac = double(survived) / black;
    std::printf(
        "[ figures  ] 99%% rule (%s): %zu of %zu true-black pixels survive (%.2f%%), "
        "%zu of %zu signal pixels zeroed\n",
        name(scene), survived, black, 100 * frac, lost, signal);
    ASSERT_GT(black, 5000u) << name(scene);
    EXPECT_GT(frac, 0.016 / 1.5) << name(scene);
    EXPECT_LT(frac, 0.016 * 1.5) << name(scene);
    EXPECT_EQ(lost, 0u) << name(scene);
  }
}

TEST_F(FrontEnd, TheMergeRecoversTheSignalRate) {
  for (auto scene : {sim::SceneKind::kCover, sim::SceneKind::kSample})
    for (const char* id : {"white", "grid-03-04"}) {
      const HdrImage img = merged(id, scene);
      const Errors e = relative_errors(img.pixels, to_vector(rig().signal_rate()), everywhere());
      report(std::string("merge, black (") + id + ", " + name(scene) + ")", e);
      EXPECT_LT(e.median, 0.01) << id << " " << name(scene);
      EXPECT_GT(e.pixels, 90u);
    }
}

TEST_F(FrontEnd, TheFlatFieldDividesOutTheRigsVignetting) {
  for (auto scene : {sim::SceneKind::kCover, sim::SceneKind::kSample})
    for (const char* id : {"white", "grid-03-04"}) {
      HdrImage img = merged(id, scene);
      apply_flat(img, *flat_);
      const std::vector<float> truth =
          mosaic_of(sim::flat_fielded_radiance(rig()), rig().options().camera.cfa);
      const Errors e = relative_errors(img.pixels, truth, everywhere());
      report(std::string("flat-fielded (") + id + ", " + name(scene) + ")", e);
      EXPECT_LT(e.median, 0.01) << id << " " << name(scene);
    }
}

TEST_F(FrontEnd, DemosaicMatchesThePerChannelRadianceWhereItIsSmooth) {
  const camera::Cfa cfa = rig().options().camera.cfa;
  const int w = width(), h = height();
  for (auto scene : {sim::SceneKind::kCover, sim::SceneKind::kSample})
    for (const std::string id : {"white", "grid-03-04"}) {
      HdrImage img = merged(id, scene);
      apply_flat(img, *flat_);
      std::vector<float> rgb(img.size() * 3);
      demosaic::demosaic(img.pixels.data(), w, h, cfa, rgb.data());
      const std::vector<float> truth = to_vector(sim::flat_fielded_radiance(rig()));
      // Malvar applied to the noise-free truth's own mosaic: where it returns the truth, the
      // truth is smooth enough for the interpolation to be exact.
      const std::vector<float> mosaic = mosaic_of(sim::flat_fielded_radiance(rig()), cfa);
      std::vector<float> ideal(rgb.size());
      demosaic::demosaic(mosaic.data(), w, h, cfa, ideal.data());
      const bool sharp = id != "white";
      std::vector<std::uint8_t> interior(rgb.size(), 0), use(rgb.size(), 0);
      for (int y = 2; y < h - 2; ++y)
        for (int x = 2; x < w - 2; ++x) {
          const std::size_t p = (std::size_t(y) * w + x) * 3;
          bool smooth = true;
          for (int c = 0; c < 3; ++c)
            smooth = smooth && std::abs(ideal[p + c] - truth[p + c]) <= 3e-3 * truth[p + c];
          for (int c = 0; c < 3; ++c) {
            interior[p + c] = 1;
            use[p + c] = sharp ? c == camera::cfa_channel(cfa, x, y) : smooth;
          }
        }
      const Errors all = relative_errors(rgb, truth, interior);
      const Errors e = relative_errors(rgb, truth, use);
      const std::string what = id + ", " + name(scene) + ")";
      report("demosaic, interior (" + what, all);
      report(std::string(sharp ? "demosaic, mosaic sites (" : "demosaic, smooth (") + what, e);
      EXPECT_LT(e.median, 0.01) << what;
      EXPECT_GT(e.pixels, 90u) << what;
    }
}

}  // namespace
}  // namespace tl::hdr
