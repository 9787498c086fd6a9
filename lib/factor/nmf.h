#pragma once
// Peers et al. 2006 (section 5): factor Rd with weighted non-negative matrix factorisation
// after dividing out a per-cluster homogeneous kernel.
//
// Per colour channel c, over the measured support S (pairs (xi, xo) with xi measured and
// xo = xi + d inside the grid, |dx|, |dy| <= K/2):
//   Rd ~ (F H) .* G,   F: N x T,  H: T x N (indexed by the exit point),
//   G(xi, xo) = g_{label(xi)}(xo - xi)   (eps-floored, so G > 0 on S)
// minimising the weighted error E = || W .* (Rd - (F H) .* G) ||_F^2 with W = 1/sqrt(G), by
// the multiplicative updates
//   H <- H .* (F^T Rd) ./ (F^T ((F H) .* G)),   F <- F .* (Rd H^T) ./ (((F H) .* G) H^T)
// (products over S only). E never increases: see the proof in nmf.cpp.
//
// The support products are computed in tiles of b x b entry points against their
// (b + K - 1)^2 exit region with single-threaded cblas_sgemm per tile and OpenMP over tiles;
// nothing N x N is formed. Responses are held in memory when they fit the memory budget, and
// streamed from the file a block of grid rows at a time otherwise; both give the same bytes,
// for any thread count.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "factor/clusters.h"
#include "factor/nmf_model.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

struct NmfOptions {
  int terms = 16;                 // T
  // At most this many (H, F) update pairs: the multiplicative updates are far from converged
  // at 100 (docs/nmf.md: 400 reach within 4 to 25% of 1000's error, 100 within 2 to 5 times).
  int iterations = 400;
  double tolerance = 1e-4;        // stop when E changes by less than this fraction (every channel)
  std::uint64_t seed = 1;         // of the random initial F and H
  std::size_t memory_budget = 0;  // bytes; 0: default_memory_budget()
  int tile = 8;  // b: entry points per tile edge (speed and memory only; results by rounding)

  // False with a message for T < 1, iterations < 1, tolerance < 0 or not finite, tile < 1.
  bool IsValid(std::string* error) const;
};

// What is divided out: each point's cluster and every cluster's kernel.
struct NmfKernels {
  int count = 0;                     // C
  std::vector<std::int32_t> labels;  // [H][W]: 0..C-1, -1 leaves the point out
  std::vector<float> kernels;        // [C][K][K][3], positive
  std::string mode = "mean";         // how they were formed, for the model's attributes
  double eps = 0;                    // the floor they carry
};

// One cluster (Peers' C = 1): every measured point, the mean (or max) kernel over all of them,
// floored at eps * max. Reads the responses once.
NmfKernels single_cluster(const responses::Reader& r, const std::string& mode, double eps,
                          const Progress& progress = {});

// The kernels of a clusters.h5 for responses `info`, floored at `eps` too (a floor below the
// file's own changes nothing). Throws tl::Error naming `source` when the clusters are for
// another grid or kernel size.
NmfKernels kernels_from_clusters(const Clusters& c, const responses::Info& info, double eps,
                                 const std::string& source);

struct NmfSummary {
  int iterations = 0;                     // update pairs applied
  bool converged = false;                 // stopped by the tolerance, not the iteration limit
  bool streamed = false;                  // responses streamed from the file each half-step
  std::array<double, 3> initial_error{};  // weighted error E of the random start, per channel
  std::array<double, 3> final_error{};
  // Per measured response i: ||R_i - R~_i|| / ||R_i|| over the support, all channels (points
  // with ||R_i|| = 0 are left out).
  double relative_error_min = 0, relative_error_avg = 0, relative_error_max = 0;
  double rmse = 0;                 // over every support entry of measured points, all channels
  std::size_t responses = 0;       // measured responses the relative errors cover
  std::size_t memory_planned = 0;  // bytes the chosen mode needs by the estimate below
  double seconds = 0;              // the iterations, load and final error pass included
  double seconds_per_iteration = 0;
  double cpu_seconds_per_iteration = 0;  // all threads' CPU time: meaningful on a busy machine

  // "37 iterations (converged), relative error 0.003/0.011/0.052, RMSE 1.2e-05".
  std::string BriefReport() const;
};

struct NmfResult {
  NmfModelData model;
  NmfSummary summary;
};

// Factors the responses of `r`.
//   [in] r         responses (read in row blocks; checked for NaN, Inf and negatives)
//   [in] k         labels and kernels for r's grid and kernel size
//   [in] opt       options; T must not exceed the number of grid points
//   [in] progress  called once per iteration with "iteration i/n: error E (s/iteration)"
// Throws tl::Error (with a hint) for invalid options, T > N, kernels of the wrong size or not
// positive, a memory budget too small even for streaming, and bad data.
NmfResult factor_nmf(const responses::Reader& r, const NmfKernels& k, const NmfOptions& opt,
                     const Progress& progress = {});

// Bytes factor_nmf needs for `info`, with the responses in memory or streamed, running on
// `threads` threads.
std::size_t nmf_memory_needed(const responses::Info& info, const NmfOptions& opt, int clusters,
                              bool streamed, int threads);

// 75% of physical memory.
std::size_t default_memory_budget();

// Floating-point operations of one support product (Peers' count): 2 N K^2 T. An iteration
// performs 6 per channel (two (F H) .* G, F^T R, F^T Q, R H^T, Q H^T).
double support_product_flops(const responses::Info& info, int terms);

namespace detail {
// For tests: the portable band loops instead of the AVX2 ones the CPU would get (the results
// agree to rounding). Not thread-safe; set it before factor_nmf.
void use_portable_kernels(bool on);
}  // namespace detail

}  // namespace tl::factor
