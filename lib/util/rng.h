#pragma once
// Seeded random numbers that are the same on every platform and compiler.
//
// std::uniform_int_distribution, std::normal_distribution and std::shuffle are
// implementation-defined, so files made with them would differ between standard libraries.
// This is xoshiro256** (Blackman & Vigna) seeded through splitmix64, with distributions
// written out here. Small enough that a library dependency would not pay for itself.

#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

namespace tl {

class Rng {
 public:
  // `stream` gives independent sequences from one seed (e.g. one per pattern or per row),
  // so work can be split across threads without changing the numbers.
  explicit Rng(std::uint64_t seed, std::uint64_t stream = 0) {
    std::uint64_t x = seed ^ (0x9E3779B97F4A7C15ull * (stream + 1));
    for (auto& s : s_) s = splitmix64(x);
  }

  std::uint64_t next() {
    const std::uint64_t result = rotl(s_[1] * 5, 7) * 9;
    const std::uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = rotl(s_[3], 45);
    return result;
  }

  // Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

  // Uniform integer in [0, n), unbiased (rejection), n > 0.
  std::uint64_t below(std::uint64_t n) {
    const std::uint64_t limit = (0 - n) % n;  // 2^64 mod n
    for (;;) {
      const std::uint64_t r = next();
      if (r >= limit) return r % n;
    }
  }

  // Standard normal deviate (Marsaglia polar method).
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u, v, s;
    do {
      u = 2 * uniform() - 1;
      v = 2 * uniform() - 1;
      s = u * u + v * v;
    } while (s >= 1 || s == 0);
    const double m = std::sqrt(-2 * std::log(s) / s);
    spare_ = v * m;
    has_spare_ = true;
    return u * m;
  }

  // Poisson deviate with the given mean (>= 0). Below a mean of 10, Knuth's product of
  // uniforms; from 10 on, Hoermann's transformed rejection (PTRS, 1993), exact and of
  // bounded cost however large the mean (a camera pixel collects up to ~1e5 electrons).
  std::uint64_t poisson(double mean) {
    if (!(mean > 0)) return 0;
    if (mean < 10) {
      const double limit = std::exp(-mean);
      std::uint64_t k = 0;
      for (double prod = uniform(); prod > limit; prod *= uniform()) ++k;
      return k;
    }
    const double slam = std::sqrt(mean), loglam = std::log(mean);
    const double b = 0.931 + 2.53 * slam;
    const double a = -0.059 + 0.02483 * b;
    const double inv_alpha = 1.1239 + 1.1328 / (b - 3.4);
    const double vr = 0.9277 - 3.6224 / (b - 2);
    for (;;) {
      const double u = uniform() - 0.5;
      const double v = uniform();
      const double us = 0.5 - std::fabs(u);
      const double k = std::floor((2 * a / us + b) * u + mean + 0.43);
      if (us >= 0.07 && v <= vr) return static_cast<std::uint64_t>(k);
      if (k < 0 || (us < 0.013 && v > us)) continue;
      if (std::log(v) + std::log(inv_alpha) - std::log(a / (us * us) + b) <=
          -mean + k * loglam - log_factorial(k))
        return static_cast<std::uint64_t>(k);
    }
  }

  // Fisher-Yates shuffle.
  template <class T>
  void shuffle(std::vector<T>& v) {
    for (std::size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[below(i)]);
  }

 private:
  // ln(k!) for whole k >= 0: exact sums below 10, Stirling's series from there (error
  // below 1e-15 relative), written out so that it does not depend on libm's lgamma.
  static double log_factorial(double k) {
    if (k < 10) {
      double s = 0;
      for (double i = 2; i <= k; ++i) s += std::log(i);
      return s;
    }
    const double x = k + 1, r = 1 / (x * x);
    const double series =
        (1.0 / 12 - r * (1.0 / 360 - r * (1.0 / 1260 - r * (1.0 / 1680 - r / 1188)))) / x;
    return (x - 0.5) * std::log(x) - x + 0.91893853320467274178 + series;
  }
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  static std::uint64_t splitmix64(std::uint64_t& x) {
    std::uint64_t z = (x += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  std::uint64_t s_[4];
  double spare_ = 0;
  bool has_spare_ = false;
};

}  // namespace tl
