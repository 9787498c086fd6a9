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
#include "io/manifest.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

// How the factors move each iteration.
//   kMultiplicative: the updates above (Peers et al. 2006).
//   kCoordinate:     block coordinate descent. With H fixed, E separates over the rows of F:
//                    row i minimises f^T A_i f - 2 f^T b_i over f >= 0, with
//                      A_i = sum_o G_io h_o h_o^T,   b_i = sum_o Rd_io h_o   (o: i's window),
//                    and with F fixed, column o of H likewise with A_o = sum_i G_io f_i f_i^T,
//                    b_o = sum_i Rd_io f_i. The b's are the numerators of the multiplicative
//                    updates (the same pass over the responses); the T x T Gram matrices need
//                    only the factors and the kernels, so the streamed mode is unchanged.
//                    Each small problem takes a fixed number of exact coordinate sweeps from
//                    the current value, so E never increases either. An iteration costs about
//                    5x a multiplicative one at T = 8 and moves far further (docs/nmf.md).
enum class NmfScheme { kMultiplicative, kCoordinate };

// Coordinate descent starts after this many multiplicative iterations. From the random start
// its exact steps commit early to a basin: on data of the model's form it settled in two of
// three channels at 1e-3 of the initial error where the multiplicative updates reach 1e-6;
// after ten of them it reaches 1e-11 (nmf_test.cpp). On the catalogue the warm-up costs a few
// iterations' worth of time (docs/nmf.md).
inline constexpr int kCoordinateWarmUp = 10;

// "mu", "cd"; the parser returns false for anything else.
const char* scheme_name(NmfScheme s);
bool parse_scheme(const std::string& name, NmfScheme* out);

struct NmfOptions {
  int terms = 16;  // T
  // At most this many (H, F) update pairs. docs/nmf.md: coordinate descent reaches the error
  // of 1000 multiplicative iterations in 9 to 34 and keeps falling to 100; the multiplicative
  // updates alone are far from converged at 100 (400 come within 4 to 25% of 1000's error).
  int iterations = 100;
  double tolerance = 1e-4;        // stop when E changes by less than this fraction (every channel)
  std::uint64_t seed = 1;         // of the random initial F and H
  std::size_t memory_budget = 0;  // bytes; 0: default_memory_budget()
  int tile = 8;  // b: entry points per tile edge (speed and memory only; results by rounding)
  NmfScheme scheme = NmfScheme::kCoordinate;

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

// The kernels per cluster and channel, [C][rgb][K*K] (k.kernels is [C][K*K][rgb]), so that
// one channel's kernel is contiguous; kk = K*K.
std::vector<float> planar_kernels(const NmfKernels& k, std::size_t kk);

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

// The per-response figures of `s` (relative errors, responses, RMSE) from each point's
// squared error and squared norm over its support, all channels (points not `used` and
// responses of norm 0 are left out).
void summarise_responses(const responses::Info& info, const std::vector<std::uint8_t>& used,
                         const std::vector<double>& err2, const std::vector<double>& ref2,
                         NmfSummary& s);

// Fills the parts of an nmf or knmf manifest that describe the model and its fit: terms,
// clusters, kernel mode and floor, grid, ROI, pitch; stats (errors, iterations, sizes) and
// timing (the tool's `seconds`, per iteration, peak memory of the process).
void describe_nmf_fit(io::Manifest& m, const NmfModelData& model, const NmfKernels& k,
                      const NmfSummary& s, double seconds);

// Bytes factor_nmf needs for `info` in a process, with the responses in memory (under MPI its
// rows of them: the figure of the process with the most, so that all decide alike) or
// streamed, running on `threads` threads.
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
