#pragma once
// knmf: Peers et al. 2006's model with a kernel per term (model-knmf/1).
//
// Per colour channel c, over the measured support (as nmf.h):
//   Rd(xi, xo) ~ G(xi, xo) * sum_t F[i][t] H[t][o] V[t][d],   d = xo - xi,
// with Peers' per-cluster kernel G (eps-floored) and the same weighted error
//   E = || (Rd - R~) ./ sqrt(G) ||^2.
// Peers' model is the case V = 1; the offset layout of Kurt et al. and of the truncated SVD,
// R'(xi, d) ~ sum_t U[i][t] S[t][d], is the case H = 1 (with V_t = S_t / G). A term can take
// either form, or anything between: a spatial pattern of where light enters (F), of where it
// leaves (H) and of how it spreads (V). V costs T K^2 floats per channel against nmf's 2 N T.
//
// Fitting: nmf's own fit (coordinate descent, NmfOptions) with V = 1 as the start, then block
// coordinate descent over F, H and V in turn on the weighted error of KnmfOptions: with two of
// them fixed, it separates into one non-negative T x T quadratic per point (F), exit point (H)
// or offset (V), solved by cd::nnls from its current value, so it never increases. After each
// sweep an extrapolated step along it is kept when it lowers the error (KnmfOptions::
// extrapolate). With Peers' weights (alpha = 1, not normalised) it starts at nmf's final error.
// The responses are held in memory, in three orders (by entry point, by exit point, by offset:
// each solve reads its own in sequence); there is no streamed mode yet.

#include <cstdint>
#include <string>

#include "factor/nmf.h"
#include "factor/nmf_model.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

struct KnmfOptions {
  int terms = 16;                 // T
  int iterations = 500;           // at most this many (F, H, V) sweeps after the start
  double tolerance = 1e-4;        // stop when E changes by less than this fraction (every channel)
  int start_iterations = 50;      // nmf iterations (coordinate descent) of the start
  std::uint64_t seed = 1;         // of nmf's random start
  std::size_t memory_budget = 0;  // bytes; 0: default_memory_budget()
  // The error knmf minimises: sum w (Rd - R~)^2 with w = G^-alpha, divided by ||R_i||^2 per
  // point when `normalise`. alpha = 1 without normalising is Peers' (and nmf's) error; the
  // defaults were chosen on the demo's measured marble (docs/knmf.md): alpha = 1 favours the
  // tails (the relit error), 0 the per-response error; 0.6 with every response counted alike
  // is ahead of nmf and of the truncated SVD on both there.
  double alpha = 0.6;
  bool normalise = true;
  // After each sweep, try a step further along it and keep it when it lowers E (Ang and Gillis
  // 2019; knmf.cpp). False: plain block coordinate descent.
  bool extrapolate = true;

  // False with a message for T < 1, iterations or start_iterations < 1, a bad tolerance.
  bool IsValid(std::string* error) const;
};

struct KnmfResult {
  NmfModelData model;    // with V: model-knmf/1; error_history = the start's, then knmf's
  NmfSummary start;      // nmf's figures at the start (V = 1)
  NmfSummary summary;    // the final figures (iterations: knmf's own)
  int extrapolated = 0;  // extrapolation steps kept, over the channels
};

// Factors the responses of `r`.
//   [in] r         responses (checked for NaN, Inf and negatives as nmf does)
//   [in] k         labels and kernels for r's grid and kernel size
//   [in] opt       options; T must not exceed the number of grid points
//   [in] progress  called once per iteration with "iteration i/n: error E"
// Throws tl::Error (with a hint) for invalid options, T > N, kernels of the wrong size or not
// positive, responses that do not fit the memory budget, and bad data.
KnmfResult factor_knmf(const responses::Reader& r, const NmfKernels& k, const KnmfOptions& opt,
                       const Progress& progress = {});

// Factored bytes of a knmf model with T terms and C clusters (F, H, V, kernels as float32),
// and the most terms whose model takes at most `bytes` (0 when even one term takes more).
std::size_t knmf_bytes(const responses::Info& info, int terms, int clusters);
int knmf_terms_for_bytes(const responses::Info& info, int clusters, std::size_t bytes);

// Bytes factor_knmf needs for `info` beyond nmf's start, on `threads` threads, in a process
// (under MPI its share of the responses: the figure of the process with the most).
std::size_t knmf_memory_needed(const responses::Info& info, int terms, int threads);

}  // namespace tl::factor
