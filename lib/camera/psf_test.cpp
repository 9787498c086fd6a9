#include "camera/psf.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

namespace tl::camera {
namespace {

TEST(Psf, CutVarianceIsTheTruncatedGaussiansSecondMoment) {
  // Numerically: the second moment of exp(-z^2/2) on [-2, 2], normalised.
  double m0 = 0, m2 = 0;
  for (double z = -2; z <= 2; z += 1e-5) {
    const double g = std::exp(-z * z / 2);
    m0 += g;
    m2 += z * z * g;
  }
  EXPECT_NEAR(cut_variance(1.0), m2 / m0, 1e-6);
  EXPECT_NEAR(cut_variance(0.5), 0.25 * m2 / m0, 1e-6);
  EXPECT_EQ(cut_variance(0), 0);
}

TEST(Psf, WidthsCombineTheCoreTheHaloAndTheDefocus) {
  const Psf psf{0.5, 0.3, 0.1, 1.5};
  EXPECT_DOUBLE_EQ(psf.sigma_at(1), 0.65);
  EXPECT_DOUBLE_EQ(psf.reach_sigma(), 1.5);
  const double w0 = psf_width(psf, 0);
  EXPECT_NEAR(w0 * w0, 0.9 * cut_variance(0.5) + 0.1 * cut_variance(1.5), 1e-12);
  EXPECT_GT(psf_width(psf, 1), w0);
  const double s = system_width(psf, 0.3, 2.5, 0);
  EXPECT_NEAR(s * s, w0 * w0 + cut_variance(0.3) * 6.25, 1e-12);
  EXPECT_NEAR(frame_radius({320, 240}, 0, 0), std::hypot(159.5, 119.5) / 200, 1e-12);
}

TEST(Psf, DefocusTapsConserveLightAndSpreadIt) {
  EXPECT_EQ(defocus_taps(0), std::vector<double>{1.0});
  const std::vector<double> t = defocus_taps(0.3);
  ASSERT_EQ(t.size(), 3u);  // cut at 2 sigma = 0.6: the neighbours only
  EXPECT_NEAR(std::accumulate(t.begin(), t.end(), 0.0), 1, 1e-15);
  EXPECT_NEAR(t[0], t[2], 1e-15);
  EXPECT_GT(t[1], 0.75);  // most of a pixel's light stays on it
  EXPECT_GT(t[0], 0.01);
  cv::Mat light = cv::Mat::zeros(9, 9, CV_32FC3);
  light.at<cv::Vec3f>(4, 4) = {1, 2, 3};
  const cv::Mat blurred = apply_defocus(light, 0.3);
  const cv::Scalar sum = cv::sum(blurred);
  EXPECT_NEAR(sum[0], 1, 1e-6);
  EXPECT_NEAR(sum[2], 3, 1e-6);
  EXPECT_NEAR(blurred.at<cv::Vec3f>(4, 3)[1], 2 * t[0] * t[1], 1e-6);
}

TEST(Psf, ImpossibleModelsAreRefused) {
  std::string why;
  EXPECT_TRUE((Psf{0.5, 0.3, 0.08, 1.6}).IsValid(&why));
  EXPECT_FALSE((Psf{-1, 0, 0, 0}).IsValid(&why));
  EXPECT_FALSE((Psf{0.5, 0, 0.6, 2}).IsValid(&why));
  EXPECT_NE(why.find("halo weight"), std::string::npos);
  EXPECT_FALSE((Psf{0.5, 0, 0.1, 0.4}).IsValid(&why));  // a halo narrower than the core
  EXPECT_NE(why.find("wider"), std::string::npos);
}

}  // namespace
}  // namespace tl::camera
