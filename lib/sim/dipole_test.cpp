#include "sim/dipole.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

namespace tl::sim {
namespace {

// Integral of 2 pi r R(r) dr over [0, inf) by the substitution r = t/(1-t) and Simpson's rule.
double integrate_plane(const Dipole& d) {
  const int n = 200000;
  double sum = 0;
  for (int i = 0; i <= n; ++i) {
    const double t = double(i) / n * 0.999999;
    const double r = t / (1 - t), jac = 1 / ((1 - t) * (1 - t));
    const double f = 2 * std::numbers::pi * r * d.profile(r) * jac;
    sum += f * (i == 0 || i == n ? 1 : (i % 2 ? 4 : 2));
  }
  return sum * (0.999999 / n) / 3;
}

TEST(Dipole, ProfileIntegratesToTheClosedFormTotalReflectance) {
  // Albedos from strongly absorbing to nearly lossless (Jensen's marble and skim milk among them).
  for (const Optical o : {Optical{0.0021, 2.19, 1.5}, Optical{0.0014, 0.70, 1.3},
                          Optical{0.05, 1.0, 1.3}, Optical{0.3, 2.6, 1.4}, Optical{1.5, 1.0, 1.5}}) {
    const Dipole d(o);
    const double numeric = integrate_plane(d), closed = d.total_reflectance();
    EXPECT_NEAR(numeric / closed, 1.0, 0.01) << "sigma_a " << o.sigma_a << " sigma_s' "
                                              << o.sigma_s_prime;
    EXPECT_GT(closed, 0);
    EXPECT_LT(closed, 1);
  }
}

TEST(Dipole, MoreAbsorptionMeansLessAndShorterTransport) {
  const Dipole low({0.01, 2.0, 1.3}), high({0.5, 2.0, 1.3});
  EXPECT_GT(low.total_reflectance(), high.total_reflectance());
  EXPECT_GT(low.profile(3.0) / low.profile(0.5), high.profile(3.0) / high.profile(0.5));
  for (double r = 0.1; r < 10; r += 0.1) EXPECT_LT(low.profile(r + 0.1), low.profile(r));
}

}  // namespace
}  // namespace tl::sim
