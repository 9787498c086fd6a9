#include "camera/optics.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <string>

namespace tl::camera {
namespace {

TEST(Optics, OverlapAreaOfSquaresAndTurnedSquares) {
  const std::array<cv::Point2d, 4> unit{{{0, 0}, {1, 0}, {1, 1}, {0, 1}}};
  EXPECT_DOUBLE_EQ(overlap_area(unit, 0, 0, 1, 1), 1.0);
  EXPECT_DOUBLE_EQ(overlap_area(unit, 0.5, -3, 4, 4), 0.5);
  EXPECT_DOUBLE_EQ(overlap_area(unit, 2, 2, 3, 3), 0.0);
  // Clockwise order gives the same area.
  const std::array<cv::Point2d, 4> cw{{{0, 0}, {0, 1}, {1, 1}, {1, 0}}};
  EXPECT_DOUBLE_EQ(overlap_area(cw, 0.25, 0.25, 0.75, 0.75), 0.25);
  // A diamond of area 2 centred on the origin: the square [0, 1]^2 holds a quarter of it.
  const std::array<cv::Point2d, 4> diamond{{{1, 0}, {0, 1}, {-1, 0}, {0, -1}}};
  EXPECT_NEAR(overlap_area(diamond, 0, 0, 1, 1), 0.5, 1e-15);
  EXPECT_NEAR(overlap_area(diamond, -5, -5, 5, 5), 2.0, 1e-15);
}

TEST(Optics, PixelResponseIntegratesToOneAndIsTheBoxWithoutBlur) {
  for (double sigma : {0.0, 0.3, 0.5, 1.0}) {
    EXPECT_NEAR(pixel_response_integral(-20, 20, sigma), 1.0, 1e-12) << sigma;
    EXPECT_NEAR(pixel_response_integral(-20, 0, sigma), 0.5, 1e-12) << sigma;
    EXPECT_NEAR(pixel_response_integral(0.1, 0.4, sigma),
                pixel_response_integral(-0.4, -0.1, sigma), 1e-12);
  }
  EXPECT_DOUBLE_EQ(pixel_response_integral(-0.2, 0.3, 0), 0.5);
  EXPECT_DOUBLE_EQ(pixel_response_integral(0.6, 2, 0), 0.0);
  // Blur moves response out of the pixel: with sigma 0.5, ~ 68% stays within it; nothing
  // reaches beyond the cut at 1/2 + 2 sigma.
  const double inside = pixel_response_integral(-0.5, 0.5, 0.5);
  EXPECT_GT(inside, 0.6);
  EXPECT_LT(inside, 0.75);
  EXPECT_EQ(pixel_response_integral(1.5, 9, 0.5), 0.0);
  EXPECT_GT(pixel_response_integral(1.4, 9, 0.5), 0.0);
  // The responses of all pixels sum to 1 at every point (a partition of unity): energy is
  // conserved. The response density at t, summed over pixel centres t - k, by differences.
  for (double t : {0.0, 0.17, 0.5, 0.81}) {
    double total = 0;
    for (int k = -4; k <= 4; ++k)
      total += pixel_response_integral(t - k - 1e-4, t - k + 1e-4, 0.5) / 2e-4;
    EXPECT_NEAR(total, 1.0, 1e-6) << t;
  }
}

TEST(Optics, CellFootprintsOfTheIdentityArePixelsAndSharesSumToOne) {
  const Size s{8, 6};
  CellGrid grid;
  grid.size = s;
  const Footprints f = compute_footprints(pinhole(cv::Matx33d::eye(), s, s), grid);
  ASSERT_EQ(f.start.size(), std::size_t(s.w * s.h + 1));
  for (int c = 0; c < s.w * s.h; ++c) {
    ASSERT_EQ(f.start[c + 1] - f.start[c], 1u) << c;
    EXPECT_EQ(f.xy[f.start[c]], static_cast<std::uint32_t>((c % s.w) | (c / s.w) << 16));
    EXPECT_NEAR(f.weight[f.start[c]], 1.0f, 1e-6);
  }
  // Turned and scaled: every cell fully inside the projector image shares out all of itself.
  const double a = 0.3;
  const cv::Matx33d h(1.3 * std::cos(a), -1.3 * std::sin(a), 20, 1.3 * std::sin(a),
                      1.3 * std::cos(a), 2, 1e-4, -2e-4, 1);
  grid.size = {40, 40};
  const Footprints g = compute_footprints(pinhole(h, {30, 30}, {40, 40}), grid);
  int full = 0;
  for (int c = 0; c < 1600; ++c) {
    double sum = 0;
    for (auto e = g.start[c]; e < g.start[c + 1]; ++e) sum += g.weight[e];
    EXPECT_LE(sum, 1 + 1e-5);
    full += sum > 1 - 1e-5;
  }
  EXPECT_GT(full, 400);
}

TEST(Optics, FlatLightGivesAFlatImageAndALitPixelKeepsItsEnergy) {
  const double a = 0.2, s = 1.5;
  const cv::Matx33d h(s * std::cos(a), -s * std::sin(a), 30, s * std::sin(a), s * std::cos(a), 10,
                      0, 0, 1);
  const Size proj{60, 50}, cam{120, 100};
  for (double sigma : {0.0, 0.5}) {
    const CameraOptics optics(pinhole(h, proj, cam), Psf{sigma, 0, 0, 0});
    EXPECT_EQ(optics.cells_per_pixel(), sigma > 0 ? 3 : 1);
    const cv::Mat flat(proj.h, proj.w, CV_32FC3, cv::Scalar(0.5, 1.0, 2.0));
    const cv::Mat img = optics.image(flat);
    // A pixel well inside the projector's image sees the flat light exactly.
    const cv::Vec3f v = img.at<cv::Vec3f>(50, 60);
    EXPECT_NEAR(optics.weight_sum(60, 50), 1.0, 1e-5);
    EXPECT_LT(optics.weight_sum(0, 0), 0.5);  // the camera's corner sees past the projector
    EXPECT_NEAR(v[0], 0.5, 1e-5);
    EXPECT_NEAR(v[1], 1.0, 1e-5);
    EXPECT_NEAR(v[2], 2.0, 1e-5);
    // One lit projector pixel covers s^2 camera pixels: the image's sum is s^2 * L.
    cv::Mat dot(proj.h, proj.w, CV_32FC3, cv::Scalar::all(0));
    dot.at<cv::Vec3f>(25, 30) = cv::Vec3f(1, 1, 1);
    const cv::Scalar sum = cv::sum(optics.image(dot));
    EXPECT_NEAR(sum[1], s * s, 1e-5) << sigma;
  }
}

}  // namespace
}  // namespace tl::camera

namespace tl::camera {
namespace {

// The cache returns the model it was given, bit for bit; a file of another model or a damaged
// one is rebuilt, never trusted.
TEST(Optics, CachedModelIsTheBuiltOneAndADamagedCacheIsRebuilt) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("tl-optics-cache-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  const cv::Matx33d h(1.7, 0.1, 3, -0.08, 1.6, 2, 1e-4, 0, 1);
  Mapping map = pinhole(h, {40, 30}, {80, 64});
  map.distortion.k1 = -0.05;
  const Psf psf{0.5, 0.2, 0.08, 1.4};
  const CameraOptics built(map, psf, 0.3);
  const CameraOptics first = CameraOptics::cached(map, psf, 0.3, dir);
  EXPECT_TRUE(first == built);
  ASSERT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1);
  const fs::path file = fs::directory_iterator(dir)->path();
  const auto size = fs::file_size(file);
  const auto written = fs::last_write_time(file);
  EXPECT_TRUE(CameraOptics::cached(map, psf, 0.3, dir) == built);
  EXPECT_EQ(fs::last_write_time(file), written);  // read, not rebuilt
  // Another PSF is another file.
  const Psf other{0.6, 0.2, 0.08, 1.4};
  EXPECT_TRUE(CameraOptics::cached(map, other, 0.3, dir) == CameraOptics(map, other, 0.3));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);
  // Truncated: rebuilt and rewritten whole.
  fs::resize_file(file, size / 2);
  EXPECT_TRUE(CameraOptics::cached(map, psf, 0.3, dir) == built);
  EXPECT_EQ(fs::file_size(file), size);
  // A folder that cannot be created only costs the build.
  EXPECT_TRUE(CameraOptics::cached(map, psf, 0.3, file / "not-a-folder") == built);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tl::camera
