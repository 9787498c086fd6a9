#include "report/plot.h"

#include <gtest/gtest.h>

#include <cmath>

#include "util/error.h"

namespace tl::plot {
namespace {

TEST(PlotTicks, LinearStepsOfOneTwoOrFive) {
  EXPECT_EQ(ticks(0, 1, false), (std::vector<double>{0, 0.2, 0.4, 0.6000000000000001, 0.8, 1}));
  const auto t = ticks(3, 47, false);
  ASSERT_GE(t.size(), 3u);
  EXPECT_DOUBLE_EQ(t.front(), 0);
  EXPECT_DOUBLE_EQ(t.back(), 50);
  EXPECT_DOUBLE_EQ(t[1] - t[0], 10);
}

TEST(PlotTicks, LogAxisHasWholeDecades) {
  const std::vector<double> want{1e-3, 1e-2, 1e-1, 1};
  const auto got = ticks(0.003, 0.4, true);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(got[i], want[i], want[i] * 1e-12);
  const auto [lo, hi] = axis_range(0.01, 0.01, true);  // one value: up to the next 1-2-5 step
  EXPECT_DOUBLE_EQ(lo, 0.01);
  EXPECT_DOUBLE_EQ(hi, 0.02);
  // Many decades: labelled every few, still covering the range.
  const auto wide = ticks(1e-12, 1, true);
  EXPECT_LE(wide.size(), 9u);
  EXPECT_DOUBLE_EQ(wide.front(), 1e-12);
}

TEST(PlotTicks, AShortLogAxisHasOneTwoFiveTicks) {
  // 0.009 .. 0.025: within two decades, so 1-2-5 steps from 5e-3 to 5e-2.
  const std::vector<double> want{5e-3, 1e-2, 2e-2, 5e-2};
  const auto got = ticks(0.009, 0.025, true);
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(got[i], want[i], want[i] * 1e-12);
  EXPECT_EQ(tick_text(2e-3, true), "2e-3");
  EXPECT_EQ(tick_text(50, true), "50");
}

TEST(PlotTicks, OneValueOnALinearAxisGetsAMargin) {
  const auto [lo, hi] = axis_range(5, 5, false);
  EXPECT_LT(lo, 5);
  EXPECT_GT(hi, 5);
}

TEST(PlotTicks, Text) {
  EXPECT_EQ(tick_text(1e-3, true), "1e-3");
  EXPECT_EQ(tick_text(100, true), "100");
  EXPECT_EQ(tick_text(0.2, false), "0.2");
}

// Pixels of `colour` (BGR, exactly) in the image.
int count(const cv::Mat& img, const cv::Scalar& colour) {
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto p = img.at<cv::Vec3b>(y, x);
      n += p[0] == colour[0] && p[1] == colour[1] && p[2] == colour[2];
    }
  return n;
}

TEST(PlotRender, DrawsEachSeriesInItsColour) {
  Plot p{"t", {"x", false}, {"y", true}, {}};
  p.series.push_back({"a", {1, 2, 3}, {1, 0.1, 0.01}, {255, 0, 0}});
  p.series.push_back({"b", {2}, {0.5}, {0, 0, 255}, false, true});
  const cv::Mat img = plot::render(p, 400, 300);
  EXPECT_EQ(img.cols, 400);
  EXPECT_EQ(img.rows, 300);
  EXPECT_GT(count(img, {255, 0, 0}), 50);
  EXPECT_GT(count(img, {0, 0, 255}), 20);
}

TEST(PlotRender, PointLandsWhereItsValuesSay) {
  // x in [0, 10], y in [1e-2, 1] (log): the marker at (5, 0.1) sits at the middle of both axes.
  Plot p{"", {"", false}, {"", true}, {}};
  p.series.push_back({"", {0, 10}, {0.01, 1}, {200, 200, 200}});
  p.series.push_back({"", {5}, {0.1}, {0, 0, 255}, false, true});
  const cv::Mat img = plot::render(p, 640, 400);
  double sx = 0, sy = 0;
  int n = 0;
  for (int y = 0; y < img.rows; ++y)
    for (int x = 0; x < img.cols; ++x) {
      const auto q = img.at<cv::Vec3b>(y, x);
      if (q[0] == 0 && q[1] == 0 && q[2] == 255) sx += x, sy += y, ++n;
    }
  ASSERT_GT(n, 0);
  // The plot area: x from 78 to 622, y from 36 to 348.
  EXPECT_NEAR(sx / n, 78 + 544 / 2.0, 1.5);
  EXPECT_NEAR(sy / n, 36 + 312 / 2.0, 1.5);
}

TEST(PlotRender, SkipsWhatCannotBeDrawnAndRefusesNothing) {
  Plot p{"empty", {"", true}, {"", false}, {}};
  p.series.push_back({"", {0, -1, NAN}, {1, 2, 3}});
  EXPECT_THROW(plot::render(p), Error);
  p.series.push_back({"", {1, 10}, {1, INFINITY}});  // one point left: (1, 1)
  EXPECT_NO_THROW(plot::render(p));
}

}  // namespace
}  // namespace tl::plot
