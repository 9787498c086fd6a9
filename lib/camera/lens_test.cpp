#include "camera/lens.h"

#include <gtest/gtest.h>

#include <cmath>

namespace tl::camera {
namespace {

const Size kCamera{320, 240};

TEST(Lens, UndistortInvertsDistortOverTheFrameAndBeyond) {
  const Distortion d{-0.08, 0.02, 0.0008, -0.0005};
  double worst = 0;
  for (double y = -20; y <= 260; y += 7)
    for (double x = -20; x <= 340; x += 7) {
      const cv::Point2d p(x, y), q = undistort(d, kCamera, distort(d, kCamera, p));
      worst = std::max(worst, std::hypot(q.x - p.x, q.y - p.y));
    }
  EXPECT_LT(worst, 1e-9);
}

TEST(Lens, BarrelDistortionPullsTheCornersInAndLeavesTheCentre) {
  const Distortion d{-0.08, 0, 0, 0};
  const cv::Point2d centre(159.5, 119.5);
  EXPECT_NEAR(cv::norm(distort(d, kCamera, centre) - centre), 0, 1e-12);
  // u = (x - c) / W: the corner at (-0.498, -0.373), r^2 = 0.388; it moves by k1 r^2 |u| W.
  const cv::Point2d corner(0, 0), moved = distort(d, kCamera, corner);
  const double r2 = (159.5 * 159.5 + 119.5 * 119.5) / (320.0 * 320.0);
  EXPECT_NEAR(cv::norm(moved - corner), 0.08 * r2 * std::hypot(159.5, 119.5), 1e-9);
  EXPECT_GT(moved.x, 0);  // inwards
  EXPECT_GT(cv::norm(moved - corner), 1.0);
}

TEST(Lens, MappingGoesBothWaysAndMeasuresItsDensity) {
  Mapping m = pinhole(cv::Matx33d(2.5, 0.1, 20, -0.1, 2.5, 10, 1e-4, -5e-5, 1), {104, 80}, kCamera);
  m.distortion = {-0.08, 0.02, 0.0008, -0.0005};
  for (double y : {0.0, 40.0, 79.0})
    for (double x : {0.0, 52.0, 103.0}) {
      const cv::Point2d p(x, y), q = m.to_projector(m.to_camera(p));
      EXPECT_LT(cv::norm(q - p), 1e-9) << x << "," << y;
    }
  // A pinhole of scale 2.5 has 6.25 camera pixels per projector pixel at its centre, about.
  const Mapping pin = pinhole(cv::Matx33d(2.5, 0, 30, 0, 2.5, 20, 0, 0, 1), {104, 80}, kCamera);
  EXPECT_NEAR(pin.density({50, 40}), 6.25, 1e-9);
  EXPECT_EQ(compare_mappings(pin, pin, Rect{0, 0, 104, 80}).max_px, 0);
}

TEST(Lens, ImpossibleCoefficientsAreRefusedByName) {
  std::string why;
  EXPECT_TRUE((Distortion{-0.3, 0.1, 0.01, -0.01}).IsValid(&why));
  EXPECT_FALSE((Distortion{2, 0, 0, 0}).IsValid(&why));
  EXPECT_NE(why.find("k1"), std::string::npos);
  EXPECT_FALSE((Distortion{0, 0, 0, NAN}).IsValid(&why));
  EXPECT_NE(why.find("p2"), std::string::npos);
}

}  // namespace
}  // namespace tl::camera
