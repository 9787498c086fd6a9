#include "factor/clusters.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <functional>

#include "io/h5.h"
#include "util/error.h"
#include "util/rng.h"
#include "support/test_util.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using test_support::error_message;

class ClustersTest : public test_support::TempDirTest {
 protected:

  static Clusters sample(int w = 5, int h = 4, int k = 3, int count = 2) {
    Clusters c;
    c.count = count;
    c.width = w;
    c.height = h;
    c.kernel_size = k;
    c.kernel_mode = "max";
    c.eps = 1e-3;
    c.feature_size = 2;
    for (int i = 0; i < w * h; ++i) c.labels.push_back(i == 3 ? -1 : i % count);
    for (std::size_t i = 0; i < std::size_t(count) * k * k * 3; ++i)
      c.kernels.push_back(0.5f + float(i));
    for (int i = 0; i < w * h * 2; ++i) c.features.push_back(float(i) * 0.25f);
    return c;
  }

  // A responses.h5 of a w x h grid whose values come from `value(x, y, dx, dy, c)`.
  fs::path responses(const std::string& name, int w, int h, int k,
                     const std::function<float(int, int, int, int, int)>& value,
                     const std::vector<std::uint8_t>& valid = {}) {
    responses::Info info;
    info.width = w;
    info.height = h;
    info.kernel_size = k;
    info.roi = {0, 0, w, h};
    info.pixel_pitch_mm = 0.5;
    const fs::path p = dir_ / name;
    responses::Writer out(p, info);
    std::vector<float> rows(info.row_floats() * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int dy = -k / 2; dy <= k / 2; ++dy)
          for (int dx = -k / 2; dx <= k / 2; ++dx)
            for (int c = 0; c < 3; ++c)
              rows[(std::size_t(y) * w + x) * info.window() * 3 +
                   responses::window_index(k, dx, dy, c)] = value(x, y, dx, dy, c);
    out.write_rows(0, h, rows, valid.empty() ? std::vector<std::uint8_t>(w * h, 1) : valid);
    out.commit();
    return p;
  }

};

TEST_F(ClustersTest, WriteThenReadGivesTheSameClusters) {
  const Clusters c = sample();
  write_clusters(dir_ / "c.h5", c);
  const Clusters back = read_clusters(dir_ / "c.h5");
  EXPECT_EQ(back.count, c.count);
  EXPECT_EQ(back.width, c.width);
  EXPECT_EQ(back.height, c.height);
  EXPECT_EQ(back.kernel_size, c.kernel_size);
  EXPECT_EQ(back.kernel_mode, "max");
  EXPECT_EQ(back.eps, c.eps);
  EXPECT_EQ(back.feature_size, 2);
  EXPECT_EQ(back.labels, c.labels);
  EXPECT_EQ(back.kernels, c.kernels);
  EXPECT_EQ(back.features, c.features);
  EXPECT_EQ(back.kernel(1)[0], c.kernels[27]);
  // Restat: the same clusters again keep the file.
  EXPECT_EQ(write_clusters(dir_ / "c.h5", c), io::CommitResult::kUnchanged);
}

TEST_F(ClustersTest, InvalidClustersAreNotWritten) {
  Clusters c = sample();
  c.labels[5] = 2;
  EXPECT_THAT(error_message([&] { write_clusters(dir_ / "c.h5", c); }),
              HasSubstr("label of point (0, 1) is 2, outside -1..1"));
  c = sample();
  c.kernels.pop_back();
  EXPECT_THAT(error_message([&] { write_clusters(dir_ / "c.h5", c); }),
              HasSubstr("kernels hold 53 values, expected 54"));
  c = sample();
  c.kernel_mode = "median";
  EXPECT_THAT(error_message([&] { write_clusters(dir_ / "c.h5", c); }),
              HasSubstr("'median' is not 'mean' or 'max'"));
  c = sample();
  c.kernels[4] = -1;
  EXPECT_THAT(error_message([&] { write_clusters(dir_ / "c.h5", c); }),
              HasSubstr("negative or non-finite"));
  EXPECT_FALSE(fs::exists(dir_ / "c.h5"));
}

TEST_F(ClustersTest, ReadRefusesMissingFilesOtherKindsAndBadLayouts) {
  EXPECT_THAT(error_message([&] { read_clusters(dir_ / "none.h5"); }),
              HasSubstr("clusters file '" + (dir_ / "none.h5").string() + "' does not exist"));
  const fs::path r = responses("r.h5", 3, 3, 3, [](int, int, int, int, int) { return 1.0f; });
  EXPECT_THAT(error_message([&] { read_clusters(r); }),
              HasSubstr("is not a clusters file (no schema attribute \"clusters/1\"); pass a "
                        "clusters.h5 written by cluster"));
  // Attributes that disagree with the datasets.
  write_clusters(dir_ / "c.h5", sample());
  {
    h5::File f = h5::File::create(dir_ / "bad.h5");
    const Clusters c = sample();
    f.set("schema", "clusters/1");
    f.set("clusters", 2);
    f.set("kernel_mode", "max");
    f.set("eps", 0.0);
    f.set("kernel_size", 5);  // the kernels below are 3x3
    f.set("width", 5);
    f.set("height", 4);
    f.create_dataset("/labels", h5::DType::kInt32, {4, 5}).write_all<std::int32_t>(c.labels);
    f.create_dataset("/kernels", h5::DType::kFloat32, {2, 3, 3, 3}).write_all<float>(c.kernels);
    f.create_dataset("/features", h5::DType::kFloat32, {4, 5, 2}).write_all<float>(c.features);
  }
  const std::string m = error_message([&] { read_clusters(dir_ / "bad.h5"); });
  EXPECT_THAT(m, HasSubstr("/kernels"));
  EXPECT_THAT(m, HasSubstr("[2, 5, 5, 3]"));
}

TEST_F(ClustersTest, MeanAndMaxKernelsOverTheSupportOfEachCluster) {
  // Cluster 0 is the left half (x < 2), cluster 1 the right; point (4, 0) is not measured.
  const int w = 4, h = 3, k = 3;
  auto value = [](int x, int y, int dx, int dy, int c) {
    return float(1 + x + 10 * y + 100 * (dx + 1) + 1000 * (dy + 1) + 10000 * c);
  };
  std::vector<std::uint8_t> valid(w * h, 1);
  valid[3] = 0;
  const responses::Reader r(responses("r.h5", w, h, k, value, valid));
  std::vector<std::int32_t> labels(w * h);
  for (int i = 0; i < w * h; ++i) labels[i] = i % w < 2 ? 0 : 1;
  labels[5] = -1;  // (1, 1) left out

  auto expected = [&](int cl, int dx, int dy, int c, bool max) {
    double s = 0, m = 0;
    int n = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const int i = y * w + x;
        if (labels[i] != cl || !valid[i]) continue;
        if (x + dx < 0 || x + dx >= w || y + dy < 0 || y + dy >= h) continue;
        s += value(x, y, dx, dy, c);
        m = std::max<double>(m, value(x, y, dx, dy, c));
        ++n;
      }
    return max ? m : s / n;
  };
  for (const std::string mode : {"mean", "max"}) {
    const auto g = cluster_kernels(r, labels, 2, mode, 0.0);
    ASSERT_EQ(g.size(), 2u * 27);
    for (int cl = 0; cl < 2; ++cl)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx)
          for (int c = 0; c < 3; ++c)
            EXPECT_FLOAT_EQ(g[cl * 27 + responses::window_index(k, dx, dy, c)],
                            expected(cl, dx, dy, c, mode == "max"))
                << mode << " cluster " << cl << " d=(" << dx << "," << dy << ") c=" << c;
  }
}

TEST_F(ClustersTest, EpsFloorsEachClusterAndChannelAndEmptyClustersAreFlat) {
  // A peak of 1 at d = 0 (channel c scaled by c + 1), 1e-6 elsewhere.
  const responses::Reader r(responses("r.h5", 3, 3, 3, [](int, int, int dx, int dy, int c) {
    return (dx == 0 && dy == 0 ? 1.0f : 1e-6f) * float(c + 1);
  }));
  const std::vector<std::int32_t> labels(9, 0);
  const auto g = cluster_kernels(r, labels, 2, "mean", 1e-2);
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(g[responses::window_index(3, 0, 0, c)], float(c + 1));
    EXPECT_FLOAT_EQ(g[responses::window_index(3, 1, -1, c)], 1e-2f * float(c + 1));
  }
  for (std::size_t i = 27; i < 54; ++i) EXPECT_EQ(g[i], 1.0f) << "cluster 1 has no members";
}

TEST_F(ClustersTest, KernelsDoNotDependOnTheThreadCount) {
  Rng rng(3);
  const responses::Reader r(
      responses("r.h5", 9, 7, 5, [&](int, int, int, int, int) { return float(rng.uniform()); }));
  std::vector<std::int32_t> labels(63);
  for (auto& l : labels) l = int(rng.below(3));
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  const auto one = cluster_kernels(r, labels, 3, "mean", 1e-3);
  omp_set_num_threads(2);
  const auto two = cluster_kernels(r, labels, 3, "mean", 1e-3);
  omp_set_num_threads(before);
  EXPECT_EQ(one, two);
}

TEST_F(ClustersTest, BadArgumentsAreErrors) {
  const responses::Reader r(
      responses("r.h5", 3, 3, 3, [](int, int, int, int, int) { return 1.0f; }));
  EXPECT_THAT(
      error_message([&] { cluster_kernels(r, std::vector<std::int32_t>(8, 0), 1, "mean", 0); }),
      HasSubstr("8 labels for the 9 points"));
  EXPECT_THAT(
      error_message([&] { cluster_kernels(r, std::vector<std::int32_t>(9, 1), 1, "mean", 0); }),
      HasSubstr("label 1 outside -1..0"));
  EXPECT_THAT(
      error_message([&] { cluster_kernels(r, std::vector<std::int32_t>(9, 0), 1, "mode", 0); }),
      HasSubstr("'mode' is not 'mean' or 'max'"));
  EXPECT_THAT(
      error_message([&] { cluster_kernels(r, std::vector<std::int32_t>(9, 0), 0, "mean", 0); }),
      HasSubstr("at least one cluster"));
}

}  // namespace
}  // namespace tl::factor
