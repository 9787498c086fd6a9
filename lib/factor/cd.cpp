#include "factor/cd.h"

#include <immintrin.h>

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace tl::factor::cd {
namespace {

void gram_generic(const float* const* rows, const float* w, int m, int T, float* A) {
  std::fill_n(A, std::size_t(T) * T, 0.0f);
  for (int j = 0; j < m; ++j) {
    const float* __restrict f = rows[j];
    for (int a = 0; a < T; ++a) {
      const float fa = w[j] * f[a];
      float* __restrict row = A + std::size_t(a) * T;
#pragma omp simd
      for (int k = 0; k < T; ++k) row[k] += fa * f[k];
    }
  }
}

// Blocks of 8 x 8 on and above the diagonal, each summed over j in registers; the blocks below
// the diagonal are copied from them.
__attribute__((target("avx2,fma"))) void gram_avx2(const float* const* rows, const float* w, int m,
                                                   int T, float* A) {
  alignas(32) static constexpr std::int32_t kLanes[16] = {-1, -1, -1, -1, -1, -1, -1, -1,
                                                          0,  0,  0,  0,  0,  0,  0,  0};
  for (int k0 = 0; k0 < T; k0 += 8) {
    const int kn = std::min(8, T - k0);
    const __m256i mask = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLanes + 8 - kn));
    for (int a0 = 0; a0 <= k0; a0 += 8) {
      const int an = std::min(8, T - a0);
      __m256 acc[8];
      for (auto& v : acc) v = _mm256_setzero_ps();
      if (an == 8) {  // unconditional, so that the compiler keeps acc in registers
        for (int j = 0; j < m; ++j) {
          const float* f = rows[j];
          const __m256 wv = _mm256_mul_ps(_mm256_set1_ps(w[j]), _mm256_maskload_ps(f + k0, mask));
#pragma GCC unroll 8
          for (int a = 0; a < 8; ++a)
            acc[a] = _mm256_fmadd_ps(_mm256_broadcast_ss(f + a0 + a), wv, acc[a]);
        }
      } else {
        for (int j = 0; j < m; ++j) {
          const float* f = rows[j];
          const __m256 wv = _mm256_mul_ps(_mm256_set1_ps(w[j]), _mm256_maskload_ps(f + k0, mask));
          for (int a = 0; a < an; ++a)
            acc[a] = _mm256_fmadd_ps(_mm256_broadcast_ss(f + a0 + a), wv, acc[a]);
        }
      }
      for (int a = 0; a < an; ++a)
        _mm256_maskstore_ps(A + std::size_t(a0 + a) * T + k0, mask, acc[a]);
    }
  }
  for (int a = 0; a < T; ++a)
    for (int k = 0; k < a; ++k)
      if (k / 8 < a / 8) A[std::size_t(a) * T + k] = A[std::size_t(k) * T + a];
}

bool has_avx2() {
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

}  // namespace

GramFn gram_kernel(bool portable) {
  return !portable && has_avx2() ? gram_avx2 : gram_generic;
}

std::vector<std::pair<std::string, GramFn>> gram_kernels() {
  std::vector<std::pair<std::string, GramFn>> all = {{"portable", gram_generic}};
  if (has_avx2()) all.emplace_back("avx2", gram_avx2);
  return all;
}

void nnls(const float* A, const float* b, float* x, int T) {
  for (int sweep = 0; sweep < kSweeps; ++sweep)
    for (int a = 0; a < T; ++a) {
      const float d = A[a * T + a];
      if (!(d > 0)) continue;
      float g = b[a];
      for (int k = 0; k < T; ++k) g -= A[a * T + k] * x[k];
      x[a] = std::max(kFloor, x[a] + g / d);
    }
}

}  // namespace tl::factor::cd
