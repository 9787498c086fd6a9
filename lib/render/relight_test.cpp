#include "render/relight.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <functional>
#include <opencv2/imgcodecs.hpp>

#include "factor/responses_model.h"
#include "factor/test_responses.h"
#include "util/error.h"
#include "util/rng.h"
#include "support/test_util.h"

namespace tl::render {
namespace {

namespace fs = std::filesystem;
using factor::testing::grid;
using ::testing::HasSubstr;

using test_support::error_message;

using factor::testing::smooth_value;

class RelightTest : public test_support::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    threads_ = omp_get_max_threads();
  }
  void TearDown() override {
    omp_set_num_threads(threads_);
    TempDirTest::TearDown();
  }
  fs::path responses(const responses::Info& info) {
    factor::testing::write_responses(dir_ / "r.h5", info, smooth_value);
    return dir_ / "r.h5";
  }
  int threads_ = 1;
};

exr::Image random_light(int w, int h, std::uint64_t seed) {
  exr::Image light(w, h, 3);
  Rng r(seed);
  for (float& v : light.pixels) v = float(r.uniform());
  return light;
}

TEST_F(RelightTest, MatchesTheSumOverEntryPointsDirectly) {
  const auto info = grid(9, 7, 5);
  const factor::ResponsesModel model(responses(info));
  exr::Image dense = random_light(9, 7, 3), sparse = dense;
  for (std::size_t p = 0; p < 63; ++p)  // 7 of 63 points lit: only their responses evaluated
    if (p % 9 != 4)
      for (int c = 0; c < 3; ++c) sparse.pixels[p * 3 + c] = 0;
  for (const exr::Image* light : {&dense, &sparse}) {
    const exr::Image lo = relight(model, *light);
    for (int yo = 0; yo < 7; ++yo)
      for (int xo = 0; xo < 9; ++xo)
        for (int c = 0; c < 3; ++c) {
          double sum = 0;
          for (int ys = 0; ys < 7; ++ys)
            for (int xs = 0; xs < 9; ++xs)
              if (std::abs(xo - xs) <= 2 && std::abs(yo - ys) <= 2)
                sum += light->at(xs, ys, c) * smooth_value(xs, ys, xo - xs, yo - ys, c);
          EXPECT_NEAR(lo.at(xo, yo, c), sum, 1e-5 * sum);
        }
  }
}

TEST_F(RelightTest, OneLitPointShowsItsResponseInsideTheGrid) {
  const auto info = grid(8, 8, 5);
  const factor::ResponsesModel model(responses(info));
  exr::Image light(8, 8, 3);
  for (int c = 0; c < 3; ++c) light.at(1, 6, c) = 2.0f;  // near a corner: the window is cut
  const exr::Image lo = relight(model, light);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 8; ++x)
      for (int c = 0; c < 3; ++c) {
        const int dx = x - 1, dy = y - 6;
        const float expected =
            std::abs(dx) <= 2 && std::abs(dy) <= 2 ? 2.0f * smooth_value(1, 6, dx, dy, c) : 0.0f;
        EXPECT_FLOAT_EQ(lo.at(x, y, c), expected) << x << "," << y;
      }
}

TEST_F(RelightTest, SameBytesForAnyThreadCountAndBlockSize) {
  const auto info = grid(13, 11, 7);
  const factor::ResponsesModel model(responses(info));
  exr::Image light = random_light(13, 11, 9);
  for (int x = 0; x < 13; ++x)  // a dark band: rows skipped without evaluating the model
    for (int y = 3; y < 6; ++y)
      for (int c = 0; c < 3; ++c) light.at(x, y, c) = 0;
  omp_set_num_threads(1);
  const exr::Image one = relight(model, light, {.block_bytes = 1});
  omp_set_num_threads(2);
  const exr::Image two = relight(model, light);
  EXPECT_EQ(one.pixels, two.pixels);
}

TEST_F(RelightTest, LightIsCutFromTheRoiOrResizedOntoTheGrid) {
  auto info = grid(4, 3, 3);
  info.roi = {2, 1, 4, 3};
  exr::Image projector(8, 5, 3);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 8; ++x)
      for (int c = 0; c < 3; ++c) projector.at(x, y, c) = float(100 * c + 10 * y + x);
  const exr::Image cut = light_on_grid(projector, info, Fit::kCrop);
  EXPECT_EQ(cut.at(0, 0, 0), 12.0f);
  EXPECT_EQ(cut.at(3, 2, 2), 235.0f);
  exr::Image uniform(16, 12, 3);
  std::fill(uniform.pixels.begin(), uniform.pixels.end(), 0.5f);
  const exr::Image scaled = light_on_grid(uniform, info, Fit::kResize);
  for (float v : scaled.pixels) EXPECT_FLOAT_EQ(v, 0.5f);
  EXPECT_THAT(error_message([&] { light_on_grid(exr::Image(5, 5, 3), info, Fit::kCrop); }),
              HasSubstr("the 5x5 image does not contain the sample's ROI 2,1,4,3"));
}

TEST_F(RelightTest, PngIsDecodedFromSrgbOrReadLinear) {
  cv::Mat m(2, 3, CV_8UC3, cv::Scalar(0, 0, 0));
  m.at<cv::Vec3b>(0, 0) = {0, 128, 255};  // B, G, R
  ASSERT_TRUE(cv::imwrite((dir_ / "p.png").string(), m));
  const exr::Image srgb = read_light(dir_ / "p.png");
  EXPECT_EQ(srgb.width, 3);
  EXPECT_FLOAT_EQ(srgb.at(0, 0, 0), 1.0f);
  EXPECT_NEAR(srgb.at(0, 0, 1), 0.2158605, 1e-6);  // sRGB 128/255
  EXPECT_FLOAT_EQ(srgb.at(0, 0, 2), 0.0f);
  const exr::Image linear = read_light(dir_ / "p.png", PngDecode::kLinear);
  EXPECT_FLOAT_EQ(linear.at(0, 0, 1), 128.0f / 255.0f);
  EXPECT_NEAR(linear_to_srgb(srgb_to_linear(0.3)), 0.3, 1e-12);

  exr::Image bad(2, 2, 1);
  bad.pixels[3] = -1;
  exr::write(dir_ / "bad.exr", bad);
  EXPECT_THAT(error_message([&] { read_light(dir_ / "bad.exr"); }),
              HasSubstr("has a negative value at pixel (1, 1)"));
  fs::copy_file(dir_ / "p.png", dir_ / "p.tif");
  EXPECT_THAT(error_message([&] { read_light(dir_ / "p.tif"); }),
              HasSubstr("is neither .png nor .exr"));
  EXPECT_THAT(error_message([&] { read_light(dir_ / "none.png"); }), HasSubstr("no such file"));
}

TEST_F(RelightTest, CompareGivesTheRelativeError) {
  exr::Image a(2, 1, 3), b(2, 1, 3);
  b.pixels = {1, 0, 0, 0, 0, 0};
  a.pixels = {1.1f, 0, 0, 0, 0, 0};
  const Comparison c = compare(a, b);
  EXPECT_NEAR(c.relative_error, 0.1, 1e-6);
  EXPECT_NEAR(c.rmse, std::sqrt(0.01 / 6), 1e-6);
  EXPECT_THAT(error_message([&] { compare(a, exr::Image(2, 2, 3)); }),
              HasSubstr("cannot compare a 2x1 image"));
  EXPECT_THAT(error_message([&] { compare(a, exr::Image(2, 1, 3)); }), HasSubstr("black"));
}

}  // namespace
}  // namespace tl::render
