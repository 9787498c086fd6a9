#include "util/rng.h"

#include <gtest/gtest.h>

#include <numeric>

namespace tl {
namespace {

TEST(Rng, SameSeedSameSequenceOtherStreamOtherSequence) {
  Rng a(42), b(42), c(42, 1);
  int differ = 0;
  for (int i = 0; i < 100; ++i) {
    const auto x = a.next();
    EXPECT_EQ(x, b.next());
    differ += x != c.next();
  }
  EXPECT_EQ(differ, 100);
}

TEST(Rng, KnownFirstValuesPinTheSequence) {
  // Pinned so that a change to the generator, which would change every seeded output file,
  // cannot go unnoticed.
  Rng r(1);
  EXPECT_EQ(r.next(), 3986457179768683244ull);
  EXPECT_EQ(r.next(), 4918436297853093903ull);
  EXPECT_EQ(Rng(1, 1).next(), 9391057390711568508ull);
}

TEST(Rng, UniformAndNormalMoments) {
  Rng r(7);
  const int n = 200000;
  double su = 0, sn = 0, sn2 = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    su += u;
    const double g = r.normal();
    sn += g;
    sn2 += g * g;
  }
  EXPECT_NEAR(su / n, 0.5, 0.005);
  EXPECT_NEAR(sn / n, 0.0, 0.01);
  EXPECT_NEAR(sn2 / n, 1.0, 0.01);
}

TEST(Rng, BelowIsInRangeAndCoversIt) {
  Rng r(3);
  std::vector<int> hits(7, 0);
  for (int i = 0; i < 7000; ++i) ++hits[r.below(7)];
  for (int h : hits) EXPECT_NEAR(h, 1000, 150);
}

TEST(Rng, ShuffleIsAPermutation) {
  Rng r(5);
  std::vector<int> v(50);
  std::iota(v.begin(), v.end(), 0);
  auto w = v;
  r.shuffle(w);
  EXPECT_NE(v, w);
  std::sort(w.begin(), w.end());
  EXPECT_EQ(v, w);
}

}  // namespace
}  // namespace tl
