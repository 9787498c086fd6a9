#include "factor/cd.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstddef>
#include <vector>

#include "util/rng.h"

namespace tl::factor::cd {
namespace {

// Every Gram kernel the CPU runs against a double-precision sum, at widths on either side of
// the kernels' block sizes (8 and 16) and with rows that are not contiguous.
TEST(CdGram, EveryKernelMatchesTheDoubleSum) {
  Rng rng(7);
  for (const int T : {1, 3, 7, 8, 9, 15, 16, 17, 20, 31, 32, 33, 40}) {
    const int m = 61;
    const std::size_t stride = std::size_t(T) + 5;
    std::vector<float> store(m * stride), w(m);
    std::vector<const float*> rows(m);
    for (int j = 0; j < m; ++j) {
      for (std::size_t a = 0; a < stride; ++a) store[j * stride + a] = float(rng.uniform());
      w[j] = float(0.1 + rng.uniform());
      rows[j] = store.data() + j * stride + 2;
    }
    std::vector<double> ref(std::size_t(T) * T, 0.0);
    for (int j = 0; j < m; ++j)
      for (int a = 0; a < T; ++a)
        for (int k = 0; k < T; ++k) ref[a * T + k] += double(w[j]) * rows[j][a] * rows[j][k];
    for (const auto& [name, gram] : gram_kernels()) {
      std::vector<float> A(std::size_t(T) * T, -1.0f);
      gram(rows.data(), w.data(), m, T, A.data());
      for (int a = 0; a < T; ++a)
        for (int k = 0; k < T; ++k)
          ASSERT_NEAR(A[a * T + k], ref[a * T + k], 1e-5 * ref[a * T + k])
              << name << ", T = " << T << ", entry " << a << "," << k;
    }
  }
}

TEST(CdGram, TheChosenKernelIsOneOfThem) {
  const auto all = gram_kernels();
  ASSERT_FALSE(all.empty());
  EXPECT_EQ(all.front().first, "portable");
  EXPECT_EQ(gram_kernel(true), all.front().second);
  EXPECT_EQ(gram_kernel(false), all.back().second);  // the widest
}

TEST(CdGram, NoRowsGiveZero) {
  for (const auto& [name, gram] : gram_kernels()) {
    std::vector<float> A(9, 5.0f);
    gram(nullptr, nullptr, 0, 3, A.data());
    for (float v : A) EXPECT_EQ(v, 0.0f) << name;
  }
}

// nnls reaches the non-negative minimiser of a small quadratic whose unconstrained minimum has
// a negative entry, and never raises the objective.
TEST(CdNnls, FindsTheConstrainedMinimum) {
  // A = [[2, 1], [1, 2]], b = [2, -1]: unconstrained x = [5/3, -4/3]; with x >= 0: [1, 0].
  const float A[4] = {2, 1, 1, 2}, b[2] = {2, -1};
  float x[2] = {0.5f, 0.5f};
  const auto f = [&](const float* v) {
    return A[0] * v[0] * v[0] + 2 * A[1] * v[0] * v[1] + A[3] * v[1] * v[1] - 2 * (b[0] * v[0] + b[1] * v[1]);
  };
  const float before = f(x);
  nnls(A, b, x, 2);
  EXPECT_LE(f(x), before);
  EXPECT_NEAR(x[0], 1.0f, 1e-5);
  EXPECT_NEAR(x[1], 0.0f, 1e-5);
  EXPECT_GE(x[1], kFloor);
}

}  // namespace
}  // namespace tl::factor::cd
