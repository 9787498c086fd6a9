// The blur estimated from dot captures against the virtual rig's truth (examples/rigs/
// realistic.json: a core that widens towards the corners, a halo, a defocused projector), and
// the renderer the fit uses against the camera model the rig renders with.
#include "geometry/psf_fit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "camera/optics.h"
#include "geometry/dots.h"
#include "geometry/homography.h"
#include "sim/rig.h"
#include "sim/virtual_rig.h"
#include "util/error.h"

namespace tl::geometry {
namespace {

std::filesystem::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? std::filesystem::path(s)
           : std::filesystem::path(__FILE__).parent_path().parent_path().parent_path();
}

sim::RigOptions realistic() {
  return sim::read_rig(source_dir() / "examples/rigs/realistic.json");
}

std::vector<const acquire::Pattern*> dots_of(const acquire::PatternSet& set) {
  std::vector<const acquire::Pattern*> out;
  for (const auto& p : set.patterns)
    if (p.kind == acquire::PatternKind::kDots) out.push_back(&p);
  return out;
}

acquire::PatternSet dot_patterns(const sim::RigOptions& rig, Rect dot_roi = {}, int spacing = 16,
                                 int shifts = 2) {
  acquire::PatternOptions opt;
  opt.projector = rig.projector.resolution;
  opt.spacing = 15;
  opt.dot_roi = dot_roi;
  opt.dot_spacing = spacing;
  opt.dot_shifts = shifts;
  return acquire::plan_patterns(opt);
}

// The dots of every dots pattern of `set` matched in the rig's noise-free images.
std::vector<PatternMatch> matched_dots(const sim::RigOptions& opt, const acquire::PatternSet& set) {
  sim::VirtualRig rig(opt, 1);
  std::vector<PatternMatch> matches;
  for (const acquire::Pattern* p : dots_of(set)) {
    rig.show(acquire::render_pattern(set, *p));
    cv::Mat y;
    cv::extractChannel(rig.camera_radiance(), y, 1);
    matches.push_back(match_dots(*p, y));
  }
  return matches;
}


// The flat-fielded mosaic of one pattern on the cover, noise-free: the pattern's own light over
// the white's, per pixel (what hdr-merge --black --flat gives up to a colour's scale).
cv::Mat flat_fielded(sim::VirtualRig& rig, const acquire::PatternSet& set,
                     const acquire::Pattern& p) {
  rig.show(acquire::render_pattern(set, set.find("white")));
  const cv::Mat white = rig.signal_rate();
  rig.show(acquire::render_pattern(set, p));
  cv::Mat out;
  cv::divide(rig.signal_rate(), white, out);
  return out;
}

TEST(PsfFit, TheRendererIsTheCameraModelTheRigRendersWith) {
  const sim::RigOptions rig = realistic();
  const acquire::PatternSet set = dot_patterns(rig);
  const acquire::Pattern& p = set.find("dots-0");
  const cv::Mat pattern = acquire::render_pattern(set, p);
  cv::Mat rgb;
  cv::Mat values;
  pattern.convertTo(values, CV_32F, 1.0 / 255);
  cv::merge(std::vector<cv::Mat>{values, values, values}, rgb);
  const Rect patch{120, 90, 40, 30};
  const double defocus = rig.projector.defocus_px;
  auto worst_difference = [&](const camera::Psf& psf) {
    const cv::Mat full = camera::CameraOptics(rig.mapping(), psf, defocus).image(rgb);
    const cv::Mat mine = render_patch(pattern, 255, rig.mapping(), psf, defocus, patch);
    double worst = 0;
    for (int y = 0; y < patch.h; ++y)
      for (int x = 0; x < patch.w; ++x)
        worst = std::max(worst, std::fabs(mine.at<double>(y, x) -
                                          full.at<cv::Vec3f>(patch.y + y, patch.x + x)[1]));
    return worst;
  };
  // The same model up to float rounding (the dots' light is 1)...
  camera::Psf flat = rig.camera.psf();
  flat.growth = 0;
  EXPECT_LT(worst_difference(flat), 2e-6);
  // ... and with the core growing towards the corners, the patch takes it at its centre's
  // radius: across 40 pixels the core changes by ~1%, the image by ~0.1% of the dots' light.
  EXPECT_LT(worst_difference(rig.camera.psf()), 2e-3);
}

TEST(PsfFit, RecoversTheRealisticRigsBlurFromNoiseFreeDots) {
  const sim::RigOptions opt = realistic();
  const acquire::PatternSet set = dot_patterns(opt);
  sim::VirtualRig rig(opt, 1);
  std::vector<DotCapture> captures;
  for (const acquire::Pattern* p : dots_of(set))
    captures.push_back({p, flat_fielded(rig, set, *p), opt.camera.cfa, p->id});
  const PsfFit fit = fit_psf(captures, opt.mapping());
  const camera::Psf truth = opt.camera.psf();
  const double scale = std::sqrt(opt.mapping().density({52, 40}));
  const double tc = camera::system_width(truth, opt.projector.defocus_px, scale, 0);
  const double tk = camera::system_width(truth, opt.projector.defocus_px, scale, 1);
  std::printf(
      "[ psf ] sigma %.4f (%.4f) growth %.3f (%.3f) halo %.4f (%.4f) at %.3f (%.3f) defocus %.4f "
      "(%.4f); "
      "width %.4f / %.4f (truth %.4f / %.4f); residual %.5f, %d dots\n",
      fit.psf.sigma_px, truth.sigma_px, fit.psf.growth, truth.growth, fit.psf.halo_weight,
      truth.halo_weight, fit.psf.halo_sigma_px, truth.halo_sigma_px, fit.defocus_px,
      opt.projector.defocus_px, fit.width_centre_px, fit.width_corner_px, tc, tk, fit.residual,
      fit.dots);
  // Noise-free and in the model's family: the parameters themselves come back.
  EXPECT_NEAR(fit.width_centre_px, tc, 0.01 * tc);
  EXPECT_NEAR(fit.width_corner_px, tk, 0.01 * tk);
  EXPECT_NEAR(fit.psf.sigma_px, truth.sigma_px, 0.03);
  EXPECT_NEAR(fit.psf.growth, truth.growth, 0.05);
  EXPECT_NEAR(fit.psf.halo_weight, truth.halo_weight, 0.01);
  EXPECT_NEAR(fit.defocus_px, opt.projector.defocus_px, 0.03);
  EXPECT_LT(fit.residual, 0.01);
}

TEST(PsfFit, ACaptureWithoutDotsOrTooFewDotsIsAClearError) {
  const sim::RigOptions opt = realistic();
  const acquire::PatternSet set = dot_patterns(opt);
  const acquire::Pattern& p = set.find("dots-0");
  const cv::Mat blank = cv::Mat::zeros(240, 320, CV_32FC1);
  try {
    fit_psf({{&p, blank, opt.camera.cfa, "blank.exr"}}, opt.mapping());
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("no light"), std::string::npos) << e.what();
  }
  // A mapping that puts the dots off the frame leaves none to fit.
  camera::Mapping off = opt.mapping();
  off.h = cv::Matx33d(1, 0, 400, 0, 1, 0, 0, 0, 1) * off.h;
  try {
    fit_psf({{&p, blank, opt.camera.cfa, "blank.exr"}}, off);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("at least 8"), std::string::npos) << e.what();
  }
  EXPECT_THROW(fit_psf({{&set.find("white"), blank, opt.camera.cfa, "w.exr"}}, opt.mapping()),
               Error);
}

TEST(PsfFit, TheMappingWithTheLensBeatsAPinholeOnADistortedRig) {
  const sim::RigOptions opt = realistic();
  const std::vector<PatternMatch> matches = matched_dots(opt, dot_patterns(opt));
  const Rect roi{0, 0, 104, 80};
  FitOptions lens;
  const HomographyFit with =
      fit_homography(matches, opt.projector.resolution, opt.camera.resolution, lens);
  FitOptions none;
  none.lens = LensModel::kNone;
  none.ransac_px = 20;  // a pinhole misses the bent dots by pixels: keep them all
  none.max_rms_px = 100;
  const HomographyFit without =
      fit_homography(matches, opt.projector.resolution, opt.camera.resolution, none);
  const camera::MappingError e = camera::compare_mappings(with.mapping, opt.mapping(), roi);
  const camera::MappingError p = camera::compare_mappings(without.mapping, opt.mapping(), roi);
  std::printf(
      "[ lens ] with the lens: RMS %.4f max %.4f px (residual %.4f, k1 %.4f); pinhole: RMS %.3f "
      "max %.3f px\n",
      e.rms_px, e.max_px, with.rms_px, with.mapping.distortion.k1, p.rms_px, p.max_px);
  EXPECT_LT(e.rms_px, 0.05);
  EXPECT_LT(e.max_px, 0.2);
  EXPECT_GT(p.rms_px, 10 * e.rms_px);
  EXPECT_NEAR(with.mapping.distortion.k1, opt.camera.distortion.k1, 0.02);
  // The pinhole's own residual shows that it does not fit.
  EXPECT_GT(without.rms_px, 5 * with.rms_px);
}

TEST(PsfFit, DotsInASmallPartOfTheFrameAreRefusedWhenTheLensRunsOff) {
  // The camera sees the projector at 1.2 camera pixels per projector pixel and the dots cover
  // its middle only (normalised radius below 0.15), where k2 r^4 does not show: the fit says so
  // and what to do rather than keep a lens that bends the unseen frame arbitrarily.
  sim::RigOptions opt = realistic();
  opt.geometry.scale = 1.2;
  const Rect middle{16, 8, 72, 64};
  opt.geometry.roi = middle;
  const std::vector<PatternMatch> matches = matched_dots(opt, dot_patterns(opt, middle, 13, 4));
  try {
    fit_homography(matches, opt.projector.resolution, opt.camera.resolution);
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("distortion is out of range"), std::string::npos) << e.what();
    EXPECT_NE(e.message().find("cover the frame"), std::string::npos) << e.message();
  }
}

}  // namespace
}  // namespace tl::geometry
