#include "acquire/multiplex.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numeric>
#include <random>

#include "util/error.h"

namespace tl::acquire {
namespace {

using Images = std::vector<std::vector<float>>;

// demultiplex() of a group held as vectors: the recovered images.
Images demultiplex_all(int n, const Images& measured) {
  Images out(measured.size(), std::vector<float>(measured.front().size()));
  std::vector<const float*> in_ptr;
  std::vector<float*> out_ptr;
  for (std::size_t j = 0; j < measured.size(); ++j)
    in_ptr.push_back(measured[j].data()), out_ptr.push_back(out[j].data());
  demultiplex(n, in_ptr, out_ptr, measured.front().size());
  return out;
}

TEST(SMatrix, SizesAreTwoToTheKMinusOne) {
  for (int n : {1, 3, 7, 15, 31, 63, 127, 255}) EXPECT_TRUE(is_s_matrix_size(n)) << n;
  for (int n : {0, 2, 4, 5, 6, 8, 9, 16, 62, 64, -1}) EXPECT_FALSE(is_s_matrix_size(n)) << n;
  EXPECT_THROW(s_matrix(8), UsageError);
}

TEST(SMatrix, RowsHoldHalfTheOffsetsAndOverlapByAQuarter) {
  for (int n : {1, 3, 7, 15, 63}) {
    const auto s = s_matrix(n);
    for (int j = 0; j < n; ++j) {
      int ones = 0;
      for (int i = 0; i < n; ++i) {
        ones += s[std::size_t(j) * n + i];
        EXPECT_EQ(s[std::size_t(j) * n + i], s[std::size_t(i) * n + j]);  // symmetric
      }
      EXPECT_EQ(ones, (n + 1) / 2) << "n " << n << " row " << j;
      for (int k = j + 1; k < n; ++k) {
        int both = 0;
        for (int i = 0; i < n; ++i) both += s[std::size_t(j) * n + i] & s[std::size_t(k) * n + i];
        EXPECT_EQ(both, (n + 1) / 4) << "n " << n << " rows " << j << ", " << k;
      }
    }
  }
}

TEST(SMatrix, GroupsCoverTheOffsetsWithCodeSizes) {
  EXPECT_EQ(group_sizes(1521, 63),
            (std::vector<int>{63, 63, 63, 63, 63, 63, 63, 63, 63, 63, 63, 63, 63, 63,
                              63, 63, 63, 63, 63, 63, 63, 63, 63, 63, 7,  1,  1}));
  EXPECT_EQ(group_sizes(10, 7), (std::vector<int>{7, 3}));
  EXPECT_EQ(group_sizes(5, 1), (std::vector<int>{1, 1, 1, 1, 1}));
  EXPECT_TRUE(group_sizes(0, 7).empty());
  for (int offsets : {1, 2, 100, 225, 1521})
    for (int n : {1, 3, 7, 15, 31}) {
      const auto g = group_sizes(offsets, n);
      EXPECT_EQ(std::accumulate(g.begin(), g.end(), 0), offsets);
      for (int size : g) EXPECT_TRUE(is_s_matrix_size(size) && size <= n);
    }
  EXPECT_THROW(group_sizes(10, 6), UsageError);
}

// Multiplexed measurements of known single-offset images, without noise, come back exactly.
TEST(Demultiplex, RecoversTheSingleOffsetImagesExactly) {
  for (int n : {1, 3, 7, 15}) {
    const std::size_t pixels = 50;
    const std::size_t images = static_cast<std::size_t>(n);
    std::mt19937 rng(n);
    std::uniform_real_distribution<float> u(0, 1);
    std::vector<std::vector<float>> x(images, std::vector<float>(pixels));
    for (auto& img : x)
      for (float& v : img) v = u(rng) * std::pow(10.0f, -4 * u(rng));  // four decades, as tails
    const auto s = s_matrix(n);
    std::vector<std::vector<float>> m(images, std::vector<float>(pixels, 0));
    for (int j = 0; j < n; ++j)
      for (int i = 0; i < n; ++i)
        if (s[std::size_t(j) * n + i])
          for (std::size_t p = 0; p < pixels; ++p) m[std::size_t(j)][p] += x[std::size_t(i)][p];
    const Images out = demultiplex_all(n, m);
    for (int i = 0; i < n; ++i)
      for (std::size_t p = 0; p < pixels; ++p)
        EXPECT_NEAR(out[std::size_t(i)][p], x[std::size_t(i)][p], 2e-7 * n)
            << "n " << n << " image " << i;
  }
}

// Under equal, independent noise each recovered image's standard deviation is the single
// capture's divided by (n + 1) / (2 sqrt(n)); demultiplex_variance predicts it.
TEST(Demultiplex, NoiseFallsByTheMultiplexGain) {
  const int n = 15;
  const std::size_t pixels = 200000;
  const std::size_t images = n;
  const float sigma = 0.01f;
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0, sigma);
  std::vector<std::vector<float>> m(images, std::vector<float>(pixels));
  for (auto& img : m)
    for (float& v : img) v = noise(rng);  // x = 0: the measurements are pure noise
  const Images out = demultiplex_all(n, m);
  double sum2 = 0;
  for (const auto& img : out)
    for (float v : img) sum2 += double(v) * v;
  const double measured = std::sqrt(sum2 / double(n * pixels));
  EXPECT_NEAR(sigma / measured, multiplex_gain(n), 0.01 * multiplex_gain(n));
  EXPECT_NEAR(multiplex_gain(n), 16 / (2 * std::sqrt(15.0)), 1e-12);

  std::vector<std::vector<float>> var(images, std::vector<float>(4, sigma * sigma));
  std::vector<const float*> var_ptr;
  for (const auto& v : var) var_ptr.push_back(v.data());
  std::vector<float> predicted(4);
  demultiplex_variance(n, var_ptr, predicted.data(), predicted.size());
  EXPECT_NEAR(std::sqrt(predicted[0]), sigma / multiplex_gain(n), 1e-9);
}

TEST(Demultiplex, AGroupTakesNImages) {
  std::vector<float> a(4), b(4);
  std::vector<const float*> in{a.data(), b.data()};
  std::vector<float*> out{a.data(), b.data()};
  EXPECT_THROW(demultiplex(3, in, out, 4), Error);
  EXPECT_THROW(demultiplex(2, in, out, 4), UsageError);
}

// A group of images: captures of known offsets come back, and captures that disagree (one
// clipped as a saturated pixel would be) show as negative light beyond the noise.
TEST(DemultiplexImages, RecoversImagesAndFlagsCapturesThatDisagree) {
  const int n = 7;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<exr::Image> x;
  for (int i = 0; i < n; ++i) {
    exr::Image img(6, 5, 1);
    for (float& v : img.pixels) v = u(rng);
    x.push_back(img);
  }
  const auto s = s_matrix(n);
  std::vector<exr::Image> m;
  for (int j = 0; j < n; ++j) {
    exr::Image img(6, 5, 1);
    img.attributes["cfa"] = "RGGB";
    for (int i = 0; i < n; ++i)
      if (s[std::size_t(j) * n + i])
        for (std::size_t p = 0; p < img.pixels.size(); ++p)
          img.pixels[p] += x[std::size_t(i)].pixels[p];
    m.push_back(img);
  }
  exr::Image noise(6, 5, 1);
  for (float& v : noise.pixels) v = 1e-6f;  // sigma 1e-3 per capture
  DemuxResult r = demultiplex_images(n, m, &noise, 5, "group 0");
  ASSERT_EQ(r.offsets.size(), std::size_t(n));
  for (int i = 0; i < n; ++i)
    for (std::size_t p = 0; p < x[0].pixels.size(); ++p)
      EXPECT_NEAR(r.offsets[std::size_t(i)].pixels[p], x[std::size_t(i)].pixels[p], 1e-5);
  EXPECT_EQ(r.offsets[3].attributes.at("cfa"), "RGGB");
  EXPECT_EQ(r.negative, 0u);
  EXPECT_EQ(r.values, std::size_t(n) * 30);
  EXPECT_NEAR(r.variance.pixels[0], 4.0 * n / 64 * 1e-6, 1e-12);
  // Pixel 4 of capture 2 saturated: held at a third of its value. Some offsets go negative.
  m[2].pixels[4] /= 3;
  r = demultiplex_images(n, m, &noise, 5, "group 0");
  EXPECT_GT(r.negative, 0u);
}

TEST(DemultiplexImages, CapturesOfAnotherSizeOrCountAreRefused) {
  std::vector<exr::Image> m(3, exr::Image(4, 4, 1));
  EXPECT_THROW(demultiplex_images(7, m, nullptr, 5, "group 1"), Error);
  m[1] = exr::Image(4, 5, 1);
  EXPECT_THROW(demultiplex_images(3, m, nullptr, 5, "group 1"), Error);
  m[1] = exr::Image(4, 4, 1);
  const exr::Image noise(4, 4, 3);
  EXPECT_THROW(demultiplex_images(3, m, &noise, 5, "group 1"), Error);
  EXPECT_NO_THROW(demultiplex_images(3, m, nullptr, 5, "group 1"));
}

}  // namespace
}  // namespace tl::acquire
