// The homography fit against the virtual rig's true projector -> camera homography, for a
// rotated/tilted view, a steeply rotated one and a mirrored one.
#include "geometry/homography.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <opencv2/imgproc.hpp>

#include "acquire/patterns.h"
#include "demosaic/demosaic.h"
#include "geometry/dots.h"
#include "sim/rig.h"
#include "sim/virtual_rig.h"
#include "util/error.h"

namespace tl::geometry {
namespace {

std::filesystem::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? std::filesystem::path(s) : std::filesystem::path(__FILE__).parent_path().parent_path().parent_path();
}

sim::RigOptions small_rig() { return sim::read_rig(source_dir() / "examples/rigs/small.json"); }

// A steep rotation, a smaller scale and a stronger tilt than small.json.
sim::RigOptions rotated_rig() {
  sim::RigOptions rig = small_rig();
  rig.geometry.rotation_deg = 97;
  rig.geometry.scale = 0.8;
  rig.geometry.translation = {-3, 4};
  rig.geometry.perspective = {-0.0002, 0.00015};
  return rig;
}

// small.json seen in a mirror: H composed with x -> (W - 1) - x, det < 0.
sim::RigOptions mirrored_rig() {
  sim::RigOptions rig = small_rig();
  const cv::Matx33d h = rig.homography();
  const double w = rig.projector.resolution.w;
  const cv::Matx33d flip(-1, 0, w - 1, 0, 1, 0, 0, 0, 1);
  rig.geometry.explicit_matrix = true;
  rig.geometry.matrix = h * flip;
  return rig;
}

acquire::PatternSet patterns_for(const sim::RigOptions& rig) {
  acquire::PatternOptions opt;
  opt.projector = rig.projector.resolution;
  opt.spacing = 5;
  return acquire::plan_patterns(opt);
}

cv::Mat luminance(const cv::Mat& rgb) {
  cv::Mat y(rgb.size(), CV_32FC1);
  for (int r = 0; r < rgb.rows; ++r)
    for (int c = 0; c < rgb.cols; ++c) {
      const auto v = rgb.at<cv::Vec3f>(r, c);
      y.at<float>(r, c) = (v[0] + v[1] + v[2]) / 3;
    }
  return y;
}

// A crude HDR frame of the shown pattern: the mean of `n` grabbed frames at one unsaturated
// exposure, black offset subtracted, divided by the exposure, demosaiced (Malvar).
cv::Mat grabbed_rgb(sim::VirtualRig& rig, int n) {
  const auto& cam = rig.options().camera;
  rig.set_exposure(0.03);
  const int w = cam.resolution.w, h = cam.resolution.h;
  std::vector<float> mosaic(std::size_t(w) * h, 0);
  for (int k = 0; k < n; ++k) {
    const acquire::Frame f = rig.grab();
    for (std::size_t i = 0; i < mosaic.size(); ++i)
      mosaic[i] += float((f.pixels[i] - cam.black_offset_dn) / (f.exposure_s * n));
  }
  cv::Mat rgb(h, w, CV_32FC3);
  demosaic::demosaic(mosaic.data(), w, h, cam.cfa, rgb.ptr<float>());
  return rgb;
}

HomographyFit fit_on(const sim::RigOptions& rig_opt, bool noisy, int seed = 7) {
  const acquire::PatternSet set = patterns_for(rig_opt);
  sim::VirtualRig rig(rig_opt, std::uint64_t(seed));
  std::vector<PatternMatch> matches;
  for (const auto& p : set.patterns) {
    if (p.kind != acquire::PatternKind::kDots) continue;
    rig.show(acquire::render_pattern(set, p));
    const cv::Mat rgb = noisy ? grabbed_rgb(rig, 4) : rig.camera_radiance();
    matches.push_back(match_dots(p, luminance(rgb)));
    EXPECT_GE(matches.back().matches.size(), std::size_t(0.9 * matches.back().expected)) << p.id;
  }
  return fit_homography(matches, rig_opt.projector.resolution, rig_opt.camera.resolution);
}

void expect_accurate(const sim::RigOptions& rig, bool noisy, const char* name) {
  const HomographyFit fit = fit_on(rig, noisy);
  const double err =
      camera::compare_mappings(fit.mapping, rig.mapping(), rig.geometry.effective_roi(rig.projector.resolution)).rms_px;
  std::printf("[ homography ] %s %s: grid RMS error %.4f px, residual RMS %.4f max %.4f, %d/%d inliers\n",
              name, noisy ? "noisy" : "noise-free", err, fit.rms_px, fit.max_px, fit.inliers, fit.total);
  EXPECT_LT(err, 0.1) << name;
  EXPECT_LT(fit.rms_px, 0.3) << name;
  EXPECT_GE(fit.inliers, fit.total * 9 / 10);
  const cv::Matx33d id = fit.mapping.h * fit.mapping.h_inv;
  EXPECT_NEAR(id(0, 0) / id(2, 2), 1, 1e-9);
}

TEST(Homography, CompareMappingsMeasuresTheGridDisplacement) {
  auto map = [](const cv::Matx33d& h) { return camera::pinhole(h, {200, 200}, {200, 200}); };
  const cv::Matx33d id = cv::Matx33d::eye();
  const cv::Matx33d shifted(1, 0, 0.3, 0, 1, -0.4, 0, 0, 1);
  const camera::MappingError e = camera::compare_mappings(map(shifted), map(id), Rect{10, 20, 50, 40});
  EXPECT_EQ(e.points, 17 * 17);
  EXPECT_NEAR(e.rms_px, 0.5, 1e-12);
  EXPECT_NEAR(e.max_px, 0.5, 1e-12);
  const cv::Matx33d scaled(1.01, 0, 0, 0, 1.01, 0, 0, 0, 1);
  const camera::MappingError s = camera::compare_mappings(map(scaled), map(id), Rect{0, 0, 101, 101}, 4);
  EXPECT_NEAR(s.max_px, 0.01 * std::sqrt(2.0) * 100, 1e-9);  // the far corner
  EXPECT_EQ(camera::compare_mappings(map(id), map(id), Rect{0, 0, 8, 8}).rms_px, 0);
}

TEST(Homography, SmallRigNoiseFree) { expect_accurate(small_rig(), false, "small"); }
TEST(Homography, SmallRigNoisyGrabbedDemosaiced) { expect_accurate(small_rig(), true, "small"); }
TEST(Homography, RotatedTiltedRigNoisy) { expect_accurate(rotated_rig(), true, "rotated"); }
TEST(Homography, MirroredRigNoisy) {
  const sim::RigOptions rig = mirrored_rig();
  ASSERT_LT(cv::determinant(rig.homography()), 0);
  expect_accurate(rig, true, "mirrored");
}

TEST(Homography, MissingAndSpuriousDotsAreTolerated) {
  const sim::RigOptions rig_opt = small_rig();
  const acquire::PatternSet set = patterns_for(rig_opt);
  sim::VirtualRig rig(rig_opt, 3);
  std::vector<PatternMatch> matches;
  for (const auto& p : set.patterns) {
    if (p.kind != acquire::PatternKind::kDots) continue;
    rig.show(acquire::render_pattern(set, p));
    cv::Mat y = luminance(rig.camera_radiance());
    // Blot out a few dots and add bright specks of dot size where none should be.
    for (std::size_t k = 0; k < p.dots.size(); k += 7) {
      const cv::Point2d c = camera::apply(rig.homography(), {double(p.dots[k][0]), double(p.dots[k][1])});
      cv::circle(y, cv::Point(int(c.x), int(c.y)), 6, cv::Scalar(0.0005), -1);
    }
    cv::circle(y, cv::Point(12, 12), 3, cv::Scalar(0.7), -1);
    cv::circle(y, cv::Point(300, 225), 3, cv::Scalar(0.7), -1);
    matches.push_back(match_dots(p, y));
  }
  const HomographyFit fit = fit_homography(matches, rig_opt.projector.resolution, rig_opt.camera.resolution);
  EXPECT_LT(camera::compare_mappings(fit.mapping, rig_opt.mapping(), Rect{0, 0, 256, 192}).rms_px, 0.1);
}

TEST(Homography, TooFewDotsIsAnError) {
  PatternMatch m;
  m.id = "dots-0";
  for (int i = 0; i < 5; ++i) m.matches.push_back({{double(i), double(i * i)}, {double(i), double(i * i)}});
  EXPECT_THROW(fit_homography({m}, {200, 200}, {200, 200}), Error);
}

TEST(Homography, CollinearDotsAreAnError) {
  PatternMatch m;
  m.id = "dots-0";
  for (int i = 0; i < 20; ++i) m.matches.push_back({{double(10 * i), 5.0}, {double(11 * i), 7.0}});
  try {
    fit_homography({m}, {200, 200}, {200, 200});
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("line"), std::string::npos) << e.what();
  }
}

TEST(Homography, ABlankImageHasNoAnchors) {
  const sim::RigOptions rig_opt = small_rig();
  const acquire::PatternSet set = patterns_for(rig_opt);
  cv::Mat y(240, 320, CV_32FC1, cv::Scalar(0.01));
  y.at<float>(100, 100) = 1;
  for (const auto& p : set.patterns)
    if (p.kind == acquire::PatternKind::kDots) {
      EXPECT_THROW(match_dots(p, y), Error);
      break;
    }
}

}  // namespace
}  // namespace tl::geometry
