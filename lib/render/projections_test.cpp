#include "render/projections.h"

#include <gtest/gtest.h>

#include <cmath>
#include <opencv2/imgcodecs.hpp>

#include "factor/responses_model.h"
#include "factor/test_responses.h"
#include "support/test_util.h"

namespace tl::render {
namespace {

using factor::testing::grid;

class Projections : public test_support::TempDirTest {};

double mean(const exr::Image& im) {
  double s = 0;
  for (float v : im.pixels) s += v;
  return s / double(im.pixels.size());
}

TEST_F(Projections, TheStandardSetIsWhiteStripesAndAChecker) {
  const auto set = standard_projections(grid(16, 12, 5));
  ASSERT_EQ(set.size(), 4u);
  EXPECT_EQ(set[0].name, "white");
  EXPECT_EQ(mean(set[0].light), 1.0);
  EXPECT_EQ(set[1].name, "stripes-2");
  EXPECT_EQ(set[1].light.at(0, 3, 1), 1.0f);
  EXPECT_EQ(set[1].light.at(1, 3, 1), 0.0f);
  EXPECT_EQ(set[2].name, "stripes-8");
  EXPECT_EQ(set[2].light.at(3, 0, 0), 1.0f);
  EXPECT_EQ(set[2].light.at(4, 0, 0), 0.0f);
  EXPECT_EQ(set[3].name, "checker-8");
  EXPECT_EQ(set[3].light.at(0, 0, 2), 1.0f);
  EXPECT_EQ(set[3].light.at(4, 0, 2), 0.0f);
  EXPECT_EQ(set[3].light.at(4, 4, 2), 1.0f);
  for (std::size_t i = 1; i < set.size(); ++i) EXPECT_DOUBLE_EQ(mean(set[i].light), 0.5) << set[i].name;
}

TEST_F(Projections, AnImageIsResizedOntoTheGridFromSrgb) {
  cv::Mat png(24, 32, CV_8UC3, cv::Scalar(255, 255, 255));
  png(cv::Rect(0, 0, 16, 24)).setTo(cv::Scalar(0, 0, 0));
  ASSERT_TRUE(cv::imwrite((dir_ / "half.png").string(), png));
  const Projection p = image_projection("half", dir_ / "half.png", grid(8, 6, 3));
  EXPECT_EQ(p.name, "half");
  EXPECT_EQ(p.light.width, 8);
  EXPECT_EQ(p.light.at(1, 2, 0), 0.0f);
  EXPECT_NEAR(p.light.at(6, 2, 0), 1.0, 1e-6);
}

// A model k times the reference relights k times as bright.
using factor::testing::smooth_value;

TEST_F(Projections, RelightingErrorIsZeroForTheReferenceAndTheScaleOfAScaledModel) {
  const auto info = grid(12, 10, 5);
  factor::testing::write_responses(dir_ / "r.h5", info, smooth_value);
  factor::testing::write_responses(dir_ / "s.h5", info, [](int x, int y, int dx, int dy, int c) {
    return 1.1f * smooth_value(x, y, dx, dy, c);
  });
  const factor::ResponsesModel reference(dir_ / "r.h5"), scaled_model(dir_ / "s.h5");
  const auto set = standard_projections(info);
  const RelightEvaluation same = evaluate_relighting(reference, reference, set);
  ASSERT_EQ(same.pairs.size(), set.size());
  EXPECT_EQ(same.mean_error, 0.0);
  const RelightEvaluation off = evaluate_relighting(scaled_model, reference, set);
  for (const auto& p : off.pairs) EXPECT_NEAR(p.error.relative_error, 0.1, 1e-5) << p.name;
  EXPECT_NEAR(off.mean_error, 0.1, 1e-5);
  const io::Json j = relighting_json(off);
  EXPECT_EQ(j["projections"].size(), 4u);
  EXPECT_EQ(j["projections"][1]["name"], "stripes-2");
  EXPECT_NEAR(j["mean"].get<double>(), 0.1, 1e-5);
  // Another grid is refused.
  factor::testing::write_responses(dir_ / "o.h5", grid(12, 9, 5), smooth_value);
  const factor::ResponsesModel other(dir_ / "o.h5");
  EXPECT_THROW(evaluate_relighting(other, reference, set), Error);
}

}  // namespace
}  // namespace tl::render
