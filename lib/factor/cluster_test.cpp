#include "factor/cluster.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <opencv2/core.hpp>

#include "io/atomic.h"
#include "sim/material.h"
#include "sim/truth.h"
#include "util/error.h"
#include "util/rng.h"
#include "support/test_util.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using test_support::error_message;

// Adjusted Rand index (Hubert & Arabie 1985) from the contingency table of two labellings.
double adjusted_rand_index(const std::vector<int>& a, const std::vector<int>& b) {
  const int na = *std::max_element(a.begin(), a.end()) + 1;
  const int nb = *std::max_element(b.begin(), b.end()) + 1;
  std::vector<double> table(std::size_t(na) * nb, 0), rows(na, 0), cols(nb, 0);
  for (std::size_t i = 0; i < a.size(); ++i) {
    ++table[std::size_t(a[i]) * nb + b[i]];
    ++rows[a[i]];
    ++cols[b[i]];
  }
  auto pairs = [](double n) { return n * (n - 1) / 2; };
  double index = 0, sum_rows = 0, sum_cols = 0;
  for (double n : table) index += pairs(n);
  for (double n : rows) sum_rows += pairs(n);
  for (double n : cols) sum_cols += pairs(n);
  const double expected = sum_rows * sum_cols / pairs(double(a.size()));
  const double max_index = (sum_rows + sum_cols) / 2;
  return max_index == expected ? 1.0 : (index - expected) / (max_index - expected);
}

TEST(AdjustedRandIndex, IsOneForARenumberingAndNearZeroForNoise) {
  EXPECT_DOUBLE_EQ(adjusted_rand_index({0, 0, 1, 1, 2}, {2, 2, 0, 0, 1}), 1.0);
  // Hubert & Arabie's example has no closed value here; a hand-computed small case does:
  // a = {0,0,0,1,1,1}, b = {0,0,1,1,2,2}: index 2, rows 6, cols 3, expected 6*3/15 = 1.2,
  // max 4.5 -> (2 - 1.2) / (4.5 - 1.2) = 0.2424...
  EXPECT_NEAR(adjusted_rand_index({0, 0, 0, 1, 1, 1}, {0, 0, 1, 1, 2, 2}), 0.8 / 3.3, 1e-12);
  Rng r(3);
  std::vector<int> a(4000), b(4000);
  for (auto& v : a) v = int(r.below(2));
  for (auto& v : b) v = int(r.below(2));
  EXPECT_NEAR(adjusted_rand_index(a, b), 0.0, 0.02);
}

// A response [K][K][3] whose value at offset d in channel c is value(|d|, c).
std::vector<float> radial_response(int k, const std::function<double(double, int)>& value) {
  std::vector<float> r(std::size_t(k) * k * 3);
  const int h = k / 2;
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx <= h; ++dx)
      for (int c = 0; c < 3; ++c)
        r[(std::size_t(dy + h) * k + dx + h) * 3 + c] = float(value(std::hypot(dx, dy), c));
  return r;
}

std::vector<float> feature_of(const std::vector<float>& response, int k, FeatureOptions opt) {
  std::vector<float> f(radial_feature_size(k));
  radial_feature(response, k, opt, f);
  return f;
}

TEST(RadialFeature, FollowsTheFallOffOfARadialResponse) {
  const int k = 11, radii = 6;
  ASSERT_EQ(radial_feature_size(k), 3 * radii);
  const double rate[3] = {0.5, 0.8, 1.2};
  const auto r = radial_response(k, [&](double d, int c) { return std::exp(-rate[c] * d); });
  FeatureOptions opt;
  opt.normalise = Normalise::kChannelPeak;
  const auto f = feature_of(r, k, opt);
  // The circle meets the axes at whole pixels, where the value is exact; between pixels
  // bilinear interpolation of a convex fall-off overestimates it (here by up to 16% for the
  // steepest, e^-1.2 per pixel, about the green marble's at the small preset), and the
  // maximum over angles picks that up: a bias shared by every response of a given shape.
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < radii; ++i) {
      const double exact = std::exp(-rate[c] * i);
      EXPECT_GE(f[c * radii + i], exact * (1 - 1e-6)) << c << " " << i;
      EXPECT_LE(f[c * radii + i], exact * 1.2) << c << " " << i;
    }
  opt.log = true;
  const auto logf = feature_of(r, k, opt);
  for (int c = 0; c < 3; ++c)
    for (int i = 0; i < radii; ++i)
      EXPECT_NEAR(logf[c * radii + i], std::log(f[c * radii + i]), 1e-5);
}

TEST(RadialFeature, EveryNormalisationRemovesAGreyAlbedo) {
  const int k = 9;
  const auto r = radial_response(k, [](double d, int c) { return (c + 1) * std::exp(-d); });
  auto brighter = r;
  for (auto& v : brighter) v *= 7.5f;
  for (auto n :
       {Normalise::kSum, Normalise::kPeak, Normalise::kChannelSum, Normalise::kChannelPeak}) {
    FeatureOptions opt;
    opt.normalise = n;
    const auto a = feature_of(r, k, opt), b = feature_of(brighter, k, opt);
    for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-6) << int(n);
  }
  // The colour-keeping scales keep the channels' ratio; the per-channel ones drop it.
  FeatureOptions sum;
  const auto s = feature_of(r, k, sum);
  double total = 0;
  for (float v : s) total += v;
  EXPECT_NEAR(total, 1.0, 1e-6);
  EXPECT_NEAR(s[2 * 5] / s[0], 3.0, 1e-5);
  FeatureOptions channel;
  channel.normalise = Normalise::kChannelSum;
  const auto c = feature_of(r, k, channel);
  EXPECT_NEAR(c[2 * 5] / c[0], 1.0, 1e-5);
}

TEST(RadialFeature, TheMaximumOverAnglesIgnoresABlockedSide) {
  // A vein that blocks all light on the left half: the fall-off to the right is intact.
  const int k = 13, h = k / 2;
  const auto open = radial_response(k, [](double d, int) { return std::exp(-0.7 * d); });
  auto blocked = open;
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx < 0; ++dx)
      for (int c = 0; c < 3; ++c) blocked[(std::size_t(dy + h) * k + dx + h) * 3 + c] = 0;
  FeatureOptions opt;
  opt.normalise = Normalise::kPeak;
  const auto a = feature_of(open, k, opt), b = feature_of(blocked, k, opt);
  // Only the interpolation overshoot near the blocked half's edge differs.
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 0.01 * a[i]);
}

TEST(RadialFeature, AllZeroResponsesGiveTheFloorNotInfinity) {
  const int k = 5;
  const std::vector<float> zero(std::size_t(k) * k * 3, 0.0f);
  FeatureOptions opt;
  opt.log = true;
  for (float v : feature_of(zero, k, opt)) EXPECT_FLOAT_EQ(v, float(std::log(1e-6)));
  EXPECT_THAT(error_message([&] {
                std::vector<float> out(3);
                radial_feature(zero, k, opt, out);
              }),
              HasSubstr("mismatched sizes"));
}

// n points around each of the given 2-d centres, shuffled.
std::vector<float> blobs(const std::vector<std::array<float, 2>>& centres,
                         const std::vector<int>& counts, std::vector<int>* truth) {
  Rng r(11);
  std::vector<float> f;
  for (std::size_t c = 0; c < centres.size(); ++c)
    for (int i = 0; i < counts[c]; ++i) {
      f.push_back(centres[c][0] + 0.1f * float(r.normal()));
      f.push_back(centres[c][1] + 0.1f * float(r.normal()));
      truth->push_back(int(c));
    }
  return f;
}

TEST(KMeans, FindsSeparatedGroupsAndNumbersThemBySize) {
  std::vector<int> truth;
  const auto f = blobs({{0, 0}, {5, 0}, {0, 5}}, {30, 80, 50}, &truth);
  KMeansOptions opt;
  opt.clusters = 3;
  const KMeansResult r = kmeans(f, 2, {}, opt);
  EXPECT_EQ(r.sizes, (std::vector<std::int64_t>{80, 50, 30}));
  std::vector<int> labels(r.labels.begin(), r.labels.end());
  EXPECT_DOUBLE_EQ(adjusted_rand_index(labels, truth), 1.0);
  // Cluster 0 is the biggest group, centred on (5, 0).
  EXPECT_NEAR(r.centres[0], 5.0, 0.1);
  EXPECT_NEAR(r.centres[1], 0.0, 0.1);
  EXPECT_GT(r.compactness, 0.0);
  EXPECT_LT(r.compactness, 160 * 2 * 0.1 * 0.1 * 2);
}

TEST(KMeans, IsDeterministicForASeedWhateverTheThreadCountAndKeepsTheCallersRng) {
  std::vector<int> truth;
  // Overlapping groups, so that the seeding matters.
  const auto f = blobs({{0, 0}, {0.3f, 0}, {0, 0.3f}, {0.3f, 0.3f}}, {200, 200, 200, 200}, &truth);
  KMeansOptions opt;
  opt.clusters = 4;
  opt.attempts = 2;
  cv::theRNG() = cv::RNG(12345);
  const std::uint64_t before = cv::theRNG().state;
  const int threads = cv::getNumThreads();
  cv::setNumThreads(1);
  const KMeansResult one = kmeans(f, 2, {}, opt);
  cv::setNumThreads(2);
  const KMeansResult two = kmeans(f, 2, {}, opt);
  cv::setNumThreads(threads);
  EXPECT_EQ(one.labels, two.labels);
  EXPECT_EQ(one.centres, two.centres);
  EXPECT_EQ(one.compactness, two.compactness);
  EXPECT_EQ(cv::theRNG().state, before);
  opt.seed = 99;
  const KMeansResult other = kmeans(f, 2, {}, opt);
  EXPECT_NE(other.labels, one.labels);  // a different seed starts elsewhere
}

TEST(KMeans, LeavesOutUnusedPointsAndRefusesImpossibleRequests) {
  std::vector<int> truth;
  const auto f = blobs({{0, 0}, {5, 5}}, {3, 3}, &truth);
  const std::vector<std::uint8_t> use = {1, 0, 1, 1, 1, 0};
  KMeansOptions opt;
  const KMeansResult r = kmeans(f, 2, use, opt);
  EXPECT_EQ(r.labels[1], -1);
  EXPECT_EQ(r.labels[5], -1);
  EXPECT_EQ(r.sizes[0] + r.sizes[1], 4);
  opt.clusters = 5;
  EXPECT_THAT(error_message([&] { kmeans(f, 2, use, opt); }),
              HasSubstr("cannot make 5 clusters of 4 measured points; ask for at most 4"));
  opt.clusters = 0;
  EXPECT_THAT(error_message([&] { kmeans(f, 2, use, opt); }),
              HasSubstr("number of clusters must be at least 1, got 0"));
  opt.clusters = 2;
  opt.attempts = 0;
  EXPECT_THAT(error_message([&] { kmeans(f, 2, use, opt); }), HasSubstr("at least 1 attempt"));
}

class ClusterResponses : public test_support::TempDirTest {
 protected:

  static sim::Material catalogue(const std::string& name, const std::string& preset = "small") {
    // CTest sets TL_SOURCE_DIR; run by hand, the test finds the tree from its own path.
    const char* src = std::getenv("TL_SOURCE_DIR");
    const fs::path root = src ? fs::path(src) : fs::path(__FILE__).parent_path() / "../..";
    return sim::load_material(root / "examples/materials" / (name + ".json"), preset);
  }

  // The majority basis material of every grid point, from the rasterised weights.
  static std::vector<int> material_map(const sim::Material& m) {
    const sim::Fields f = sim::rasterize(m);
    std::vector<int> labels(std::size_t(m.width) * m.height);
    for (int y = 0; y < m.height; ++y)
      for (int x = 0; x < m.width; ++x) {
        int best = 0;
        for (std::size_t b = 1; b < f.weight.size(); ++b)
          if (f.weight[b][f.at(x, y)] > f.weight[best][f.at(x, y)]) best = int(b);
        labels[std::size_t(y) * m.width + x] = best;
      }
    return labels;
  }

};

TEST_F(ClusterResponses, SeparatesTheTwoMarblesOfChecker4) {
  // The small preset (32 x 32, K = 15): every point lies within K/2 of a cell boundary, the
  // hardest size of the catalogue's presets; the paper preset (128 x 128, K = 39) gives 1.0
  // as well but its truth takes 10 s to compute.
  const sim::Material m = catalogue("checker4");
  const fs::path truth = dir_ / "checker4.h5";
  sim::write_truth(m, truth, {});
  const responses::Reader rd(truth);
  ClusterOptions opt;
  const ClusterRun run = cluster_responses(rd, opt);
  const std::vector<int> labels(run.clusters.labels.begin(), run.clusters.labels.end());
  const double ari = adjusted_rand_index(labels, material_map(m));
  EXPECT_GE(ari, 0.95);
  RecordProperty("ari", std::to_string(ari));
  EXPECT_EQ(run.sizes, (std::vector<std::int64_t>{512, 512}));
  EXPECT_EQ(run.unmeasured, 0);
  std::string why;
  EXPECT_TRUE(run.clusters.IsValid(&why)) << why;

  // Each cluster's mean kernel is its material's: the green marble absorbs red and blue, so
  // its kernel holds far less red, relative to green, than the white marble's.
  auto red_over_green = [&](int c) {
    double sum[3] = {0, 0, 0};
    const auto g = run.clusters.kernel(c);
    for (std::size_t i = 0; i < g.size(); ++i) sum[i % 3] += g[i];
    return sum[0] / sum[1];
  };
  const int green = labels[8] /* point (8, 0): an odd cell */;
  EXPECT_LT(red_over_green(green), 0.8 * red_over_green(1 - green));
}

TEST_F(ClusterResponses, IsDeterministicAndLeavesUnmeasuredPointsOut) {
  responses::Info info;
  info.width = 6;
  info.height = 5;
  info.kernel_size = 5;
  info.roi = {0, 0, 6, 5};
  info.pixel_pitch_mm = 0.5;
  const fs::path path = dir_ / "r.h5";
  {
    responses::Writer w(path, info);
    std::vector<float> rows(info.row_floats() * info.height);
    std::vector<std::uint8_t> valid(30, 1);
    valid[7] = 0;
    for (int p = 0; p < 30; ++p) {
      const double rate = p % 6 < 3 ? 0.4 : 1.5;  // two materials side by side
      const auto r = radial_response(
          5, [&](double d, int c) { return p == 7 ? 0.0 : (1 + 0.1 * c) * std::exp(-rate * d); });
      std::copy(r.begin(), r.end(), rows.begin() + std::size_t(p) * r.size());
    }
    w.write_rows(0, 5, rows, valid);
    w.commit();
  }
  const responses::Reader rd(path);
  ClusterOptions opt;
  opt.kernel_mode = "max";
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const ClusterRun a = cluster_responses(rd, opt);
  omp_set_num_threads(2);
  const ClusterRun b = cluster_responses(rd, opt);
  omp_set_num_threads(threads);
  EXPECT_EQ(a.clusters.labels, b.clusters.labels);
  EXPECT_EQ(a.clusters.features, b.clusters.features);
  EXPECT_EQ(a.clusters.kernels, b.clusters.kernels);
  EXPECT_EQ(a.clusters.labels[7], -1);
  EXPECT_EQ(a.unmeasured, 1);
  EXPECT_EQ(a.sizes[0] + a.sizes[1], 29);
  for (int p = 0; p < 30; ++p)
    if (p != 7) {
      EXPECT_EQ(a.clusters.labels[p], a.clusters.labels[p % 6 < 3 ? 0 : 5]) << p;
    }
  EXPECT_NE(a.clusters.labels[0], a.clusters.labels[5]);

  opt.kmeans.clusters = 30;
  EXPECT_THAT(error_message([&] { cluster_responses(rd, opt); }),
              HasSubstr("r.h5': cannot make 30 clusters of 29 measured points"));
  opt.kmeans.clusters = 2;
  opt.kernel_mode = "median";
  EXPECT_THAT(error_message([&] { cluster_responses(rd, opt); }),
              HasSubstr("kernel mode 'median' is not 'mean' or 'max'"));
}

TEST_F(ClusterResponses, BadDataNamesTheFileAndThePoint) {
  responses::Info info;
  info.width = info.height = 3;
  info.kernel_size = 3;
  info.roi = {0, 0, 3, 3};
  info.pixel_pitch_mm = 1;
  const fs::path path = dir_ / "nan.h5";
  {
    responses::Writer w(path, info);
    std::vector<float> rows(info.row_floats() * 3, 0.5f);
    rows[info.row_floats() + 27 * 2 + 4] = std::nanf("");
    w.write_rows(0, 3, rows, std::vector<std::uint8_t>(9, 1));
    w.commit();
  }
  const responses::Reader rd(path);
  EXPECT_THAT(error_message([&] { cluster_responses(rd, {}); }),
              HasSubstr("nan.h5': response at (2, 1) holds NaN"));
}

}  // namespace
}  // namespace tl::factor
