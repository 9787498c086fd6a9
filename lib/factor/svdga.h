#pragma once
// Kurt et al.: transform R'(xi, d) with a GA-tuned transformation, keep K rank-1 terms per
// colour channel (factor/svdga_transform.h, factor/svdga_model.h).
//
// Per channel c the data is the M x K*K matrix R'_c of the measured points (valid = 1; the
// others are left out and model to 0) in the layout of responses.h5. The fit is the paper's
// Algorithm 1: K times, the best rank-1 fit of the residual the terms before left. Exact
// rank-1 steps on the residual give the K leading singular triplets of the transformed matrix
// (Eckart-Young), so they are computed together by block subspace iteration on the matrix
// (sgemm, float32) with a Rayleigh-Ritz step in double: no full SVD and no K*K x K*K Gram
// matrix. Within a search each evaluation starts from the previous one's subspace.
//
// Fitness: the RMSE after the inverse transform over every entry of the measured support
// (exit point inside the grid, factor::in_support) of the measured points and all three
// channels, as sss-eval scores. The fit itself takes the whole K x K windows as stored
// (outside the support a responses.h5 holds what was measured there, zero in practice).
//
// The search over the chromosome (pagmo2: sga, cmaes or de) may score a seeded subsample of
// the rows; the final model is always fitted and scored on all rows. Scale genes (a_s, a_d)
// are searched on a log10 axis, ranges linearly.

#include <array>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "factor/svdga_model.h"
#include "factor/svdga_transform.h"
#include "mpi/slices.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

// The per-channel data matrices.
//
// Under MPI (mpi/slices.h) the matrix rows are cut into fixed slices, slice s on process
// s mod P, and each process holds its slices' rows alone: every sum over the rows is formed
// per slice and the slices' sums added in slice order, so the results do not depend on P.
// Alone, a process holds every row, in order.
struct SvdGaData {
  responses::Info info;
  std::vector<std::uint8_t> valid;      // [H][W]
  std::vector<std::int32_t> rows;       // grid point (y * W + x) of each matrix row, ascending
  std::vector<int> bounds;              // slice s: matrix rows [bounds[s], bounds[s + 1])
  std::vector<std::int32_t> held;       // the matrix rows this process holds, in slice order
  std::array<std::vector<float>, 3> R;  // [c][held row][K*K]
  std::array<double, 3> channel_max{};  // largest value of each channel (of the full data)

  std::size_t m() const { return rows.size(); }
  std::size_t n() const { return info.window(); }
  mpi::RowSlices slices() const { return mpi::RowSlices(bounds); }
};

// From responses [H][W][K][K][3] and valid [H][W], all of them; this process keeps its rows.
// Throws tl::Error for NaN, Inf or negative values, sizes that disagree, or no measured point.
SvdGaData make_svdga_data(const responses::Info& info, std::span<const float> responses,
                          std::span<const std::uint8_t> valid);
// Reads this process's rows of the responses of `r` (alone, all of them), into memory: 4 K*K 3
// bytes a measured point held, and a read buffer of 64 MB.
SvdGaData read_svdga_data(const responses::Reader& r, const Progress& progress = {});
// A seeded subset of `rows` rows (all when rows >= M), in grid order; channel maxima kept.
// Each row stays with the process and the slice that held it.
SvdGaData subsample_rows(const SvdGaData& d, std::size_t rows, std::uint64_t seed);

// The leading `terms` singular triplets of one M x n float matrix (row-major).
struct RankOptions {
  int max_iterations = 100;  // block iterations at most
  double tolerance = 1e-5;   // stop when no leading value changes by more than this fraction
  int oversample = 4;        // extra block columns (convergence speed only)
};
struct RankFit {
  std::vector<float> f;   // [terms][M], unit norm
  std::vector<double> s;  // [terms], descending
  std::vector<float> v;   // [terms][n], unit norm; the largest |v_j| entry is positive
  int iterations = 0;
};
// `basis` (n x b column-major, b = block size) is the start and receives the final subspace;
// an empty one starts from a fixed pseudo-random block. With `slices`, A holds this
// process's rows of them (SvdGaData::held) and the fit is collective; without, A is whole and
// is taken in mpi::RowSlices(M). f is whole either way. Throws tl::Error when terms < 1 or
// terms > min(M, n).
RankFit fit_rank(std::span<const float> A, std::size_t M, std::size_t n, int terms,
                 const RankOptions& opt, std::vector<double>* basis = nullptr,
                 const mpi::RowSlices* slices = nullptr);

// Scores chromosomes on one data set, each evaluation warm-started from the last.
class SvdGaEvaluator {
 public:
  SvdGaEvaluator(const SvdGaData& data, int terms, RankOptions opt = {});
  // RMSE of the rank-`terms` model under `t` (see above). Throws tl::Error for an invalid `t`.
  double rmse(const Transform& t);
  // The model itself (f over the whole grid, 0 at unmeasured points) and its RMSE.
  SvdGaModelData model(const Transform& t);
  std::int64_t evaluations() const { return evaluations_; }
  // Block iterations of every channel's fits so far (the cost beside the transforms).
  std::int64_t iterations() const { return iterations_; }

 private:
  double fit_channel(const Transform& t, int c, RankFit* keep);
  const SvdGaData& d_;
  int terms_;
  RankOptions opt_;
  std::array<std::vector<double>, 3> basis_;
  std::vector<float> work_;  // this process's rows, transformed, then their model
  std::int64_t evaluations_ = 0, iterations_ = 0;
};

// RMSE of the same chromosome with an exact, full SVD (Eigen BDCSVD, double) of each
// transformed channel: the reference the fast fit is checked against. One process only.
double svdga_rmse_exact(const SvdGaData& data, const Transform& t, int terms);

struct SvdGaBounds {
  double scale_lo = 1e-4, scale_hi = 10;  // a_s and a_d
  double range_lo = 0, range_hi = -1;     // range (grid points); hi < 0: K/2 * sqrt(2)
};

struct SvdGaOptions {
  int terms = 5;                  // K of the paper
  int transform = 3;              // ID 0..3; ID0 has no genes and no search
  std::string algorithm = "sga";  // sga, cmaes, de
  int population = 30;
  int generations = 30;           // at most
  int stall = 8;                  // stop after this many generations without improvement
  double stall_tolerance = 1e-4;  // "improvement": the best RMSE falls by more than this fraction
  std::size_t fitness_rows = 0;   // rows the search scores (seeded subsample); 0: all
  int refine_evaluations = 60;    // compass search on the best (0: none)
  SvdGaBounds bounds;
  std::uint64_t seed = 1;
  RankOptions rank;

  // False with a message for terms < 1, an unknown transform or algorithm, population < 5,
  // generations < 1, stall < 1, negative refinement, bounds inverted, not finite or a scale
  // bound not positive.
  bool IsValid(std::string* error) const;
};

struct SvdGaSummary {
  double rmse = 0;         // final model, all rows
  double search_rmse = 0;  // the best chromosome's fitness in the search (on its rows)
  double ga_rmse = 0;      // before the refinement
  // The same terms without a transformation (ID0), all rows: what the search bought is
  // gain_over_id0 = (id0_rmse - rmse) / id0_rmse (0 for ID0 itself).
  double id0_rmse = 0, gain_over_id0 = 0;
  int generations = 0;
  std::string stopped_by;  // "stall", "generations", "no search"
  std::int64_t evaluations = 0;
  std::size_t rows = 0, search_rows = 0;
  double seconds = 0, search_seconds = 0;

  // "ID3, 12 generations (stall), 390 evaluations, RMSE 0.0123".
  std::string BriefReport() const;
};

struct SvdGaResult {
  SvdGaModelData model;
  SvdGaSummary summary;
};

// Searches the chromosome of `opt.transform` and fits the final model.
//   [in] data      the data matrices (read_svdga_data)
//   [in] progress  once per generation: "generation g/G: best RMSE e"
// Throws tl::Error (with a hint) for invalid options or terms > min(M, K*K).
SvdGaResult factor_svdga(const SvdGaData& data, const SvdGaOptions& opt,
                         const Progress& progress = {});

}  // namespace tl::factor
