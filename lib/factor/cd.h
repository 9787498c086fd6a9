#pragma once
// The small dense pieces of block coordinate descent for non-negative factorisations, shared by
// nmf (--scheme cd) and knmf: a weighted Gram matrix of short vectors and a non-negative
// quadratic solve by exact coordinate sweeps.

#include <string>
#include <utility>
#include <vector>

namespace tl::factor::cd {

// Sweeps of nnls() per solve and the least value it leaves in an entry. With exact zeros, a
// term that is 0 in one factor over a region and in another over the places it meets has a zero
// gradient on both sides and could never come back; above a floor its coordinate step is the
// exact minimiser, g / d with both ~ the floor. The floor is negligible at the factors' scale
// (their products model Rd / G ~ 1).
inline constexpr int kSweeps = 8;
inline constexpr float kFloor = 1e-12f;

// A = sum_j w_j f_j f_j^T (T x T, full, row-major) over the m vectors f_j = rows[j][0..T),
// added in order (so the result does not depend on threads). By hand rather than by gathering
// sqrt(w) f into a matrix for ssyrk: at these sizes (T = 8 to 64, m <= K^2) the gather and
// one BLAS call per point cost more than the arithmetic (measured on the demo, T = 8: 18.6 ms
// per nmf iteration with ssyrk, 11 ms with this).
using GramFn = void (*)(const float* const* rows, const float* w, int m, int T, float* A);
// The AVX2 kernel where the CPU has it (an 8 x 8 block of A in registers at a time), unless
// `portable`; both agree to rounding. (An AVX-512 kernel with 16 x 16 blocks was no faster on
// the project's machine, whose cores have one 512-bit FMA unit: bench_knmf measured it at 0.5x
// to 1.1x of this one, worst at small T, where most of a 16-lane register is padding.)
GramFn gram_kernel(bool portable);
// Every kernel this CPU can run, by name ("portable", "avx2"): for tests and benches.
std::vector<std::pair<std::string, GramFn>> gram_kernels();

// min x^T A x - 2 b^T x over x >= kFloor, from x (A: T x T, PSD), by kSweeps cyclic sweeps of
// exact coordinate minimisation: each step lowers the objective or leaves it, so a
// factorisation built on it never raises its error. A coordinate with A_aa = 0 (nothing
// constrains it) is left as it is. The Gram matrix costs m T^2, a sweep only T^2.
void nnls(const float* A, const float* b, float* x, int T);

}  // namespace tl::factor::cd
