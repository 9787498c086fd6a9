#include "util/rng.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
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

TEST(Rng, PoissonMomentsMatchTheMeanOnBothSidesOfTheAlgorithmSwitch) {
  // Mean and variance of a Poisson deviate both equal its mean. 1e5 draws give a standard
  // error of the sample mean of sqrt(m / 1e5) and of the variance about m * sqrt(2 / 1e5).
  for (double m : {0.3, 2.0, 9.5, 10.0, 37.0, 900.0, 1e5}) {
    Rng r(11, static_cast<std::uint64_t>(m * 10));
    const int n = 100000;
    double s = 0, s2 = 0;
    for (int i = 0; i < n; ++i) {
      const double k = static_cast<double>(r.poisson(m));
      s += k;
      s2 += k * k;
    }
    const double mean = s / n, var = s2 / n - mean * mean;
    EXPECT_NEAR(mean, m, 5 * std::sqrt(m / n)) << "mean " << m;
    EXPECT_NEAR(var, m, 5 * m * std::sqrt(2.0 / n) + 5 * std::sqrt(m / n)) << "mean " << m;
  }
  Rng r(1);
  EXPECT_EQ(r.poisson(0), 0u);
  EXPECT_EQ(r.poisson(-1), 0u);
}

TEST(Rng, PoissonFollowsTheProbabilitiesOfTheRejectionBranch) {
  // The transformed-rejection branch (mean >= 10) against the exact probabilities
  // P(k) = e^-m m^k / k!: a chi-square test over the bins holding 99.9% of the mass.
  const double m = 14.5;
  const int n = 200000;
  std::vector<int> hits(60, 0);
  Rng r(5);
  for (int i = 0; i < n; ++i) ++hits[std::min<std::uint64_t>(r.poisson(m), 59)];
  double chi2 = 0;
  int bins = 0;
  double p = std::exp(-m);
  for (int k = 0; k < 59; ++k) {
    if (k > 0) p *= m / k;
    if (n * p < 20) continue;
    chi2 += (hits[k] - n * p) * (hits[k] - n * p) / (n * p);
    ++bins;
  }
  // About 25 bins: the 99.9% quantile of chi-square with 25 degrees of freedom is 52.6.
  EXPECT_GT(bins, 20);
  EXPECT_LT(chi2, 55.0) << bins << " bins";
}

}  // namespace
}  // namespace tl
