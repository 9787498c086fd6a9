#pragma once
// Plain truncated SVD of the responses: the baseline against which dividing out g is judged.
//
// Per colour channel c, the responses as the N x K^2 matrix A_c[i][d] = R'(xi, d)_c (point
// i = y W + x, offset d = (dy + K/2) K + dx + K/2) are replaced by their best rank-r
// approximation in the least-squares sense (Eckart-Young):
//   R~'(xi, d)_c = sum_j U_c[i][j] S_c[j] V_c[j][d]
// with no kernel divided out and no non-negativity: the "plain" SVD that Peers et al. 2006
// (section 5.4) and Kurt et al. compare against.
//
// Support: entries whose exit point falls outside the grid (not measured) and the rows of
// points that are not valid are set to 0 before the decomposition, so they pull the basis
// towards zero there; the model gives 0 outside the support, as every model does, and the
// errors are computed over the support only (factor/model.h).
//
// Method: A^T A (K^2 x K^2, double) is accumulated a block of grid rows at a time
// (single-threaded dsyrk per channel, channels in parallel: the sums run in the same order
// whatever the number of threads), its top r eigenpairs (Eigen's self-adjoint solver) give
// V and S = sqrt(lambda), and a second pass over the responses gives U = A V / S. Memory: the
// Gram matrices twice (3 K^4 doubles each, 56 MB at K = 39), one row block and the model. The
// squared singular values of A are those eigenvalues, so the rank r approximation is the exact
// one up to the double-precision rounding of A^T A.
//
// Processes (tl::mpi, under mpirun or srun): the grid rows are cut into min(H, 16) slices,
// A^T A summed over each slice from zero and the slices' sums added in slice order, the same
// additions for any number of processes P, so the model's bytes do not depend on P. Process
// p reads and works on slices p, p + P, ...; the running sum goes from process to process
// with the slices (3 K^4 doubles per slice). Channel c's eigenproblem is solved on process
// c mod P, which broadcasts its V, S and V / S; each process's rows of U come back to the
// root, which holds the model. The speed is set by ceil(16 / P) slices per process and three
// eigenproblems, one per process at most (docs/scaling.md).
//
// File model-tsvd/1 (docs/formats.md): /U float32 [3][N][r], /S float32 [3][r],
// /V float32 [3][r][K][K]; root attributes schema, rank, captured [3] (fraction of each
// channel's squared norm over the support that the rank-r approximation keeps), width,
// height, kernel_size, roi, pixel_pitch_mm, white_balance.

#include <array>
#include <cstddef>
#include <filesystem>
#include <memory>
#include <vector>

#include "factor/model.h"
#include "io/atomic.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

struct TsvdModelData {
  responses::Info info;
  int rank = 0;                             // r
  std::vector<float> U;                     // [3][N][r], orthonormal columns (0 where S is 0)
  std::vector<float> S;                     // [3][r], decreasing, >= 0
  std::vector<float> V;                     // [3][r][K*K], orthonormal rows
  std::array<double, 3> captured{0, 0, 0};  // sum of kept S^2 / ||A_c||^2 (1 when A_c = 0)

  std::size_t points() const { return std::size_t(info.width) * info.height; }
  // U, S and V as float32: 3 (r (N + K^2) + r) * 4 bytes.
  std::size_t factored_bytes() const { return (U.size() + S.size() + V.size()) * sizeof(float); }
  // False with a message when sizes disagree or values are not finite.
  bool IsValid(std::string* error) const;
};

// Bytes of a rank-r model of `info`'s responses: 3 (r (N + K^2) + r) float32.
std::size_t tsvd_bytes(const responses::Info& info, int rank);
// The largest rank whose model takes at most `bytes` (tsvd_bytes), at most min(N, K^2); 0
// when not even rank 1 fits.
int tsvd_rank_for_bytes(const responses::Info& info, std::size_t bytes);

struct TsvdOptions {
  int rank = 16;                                    // r, 1 .. min(N, K^2)
  std::size_t block_bytes = std::size_t(32) << 20;  // responses read at once
};

// Fits the rank-r model of `r` (see above). Throws tl::Error for a rank outside
// 1 .. min(N, K^2), for bad data in the responses (NaN, Inf, negative, named by the reader), a
// damaged file; tl::Cancelled when `progress` asks to stop. Deterministic: the same bytes for
// any number of threads and of processes. Collective: every process of the world calls it;
// the root's result is the model, the others' only its info and rank.
TsvdModelData factor_tsvd(const responses::Reader& r, const TsvdOptions& opt = {},
                          const Progress& progress = {});

// Writes model-tsvd/1 atomically (an identical file is kept with its mtime). Throws tl::Error
// when `m` is not valid or the file cannot be written.
io::CommitResult write_tsvd_model(const std::filesystem::path& path, const TsvdModelData& m);

// Reads and checks a model-tsvd/1 file; tl::Error naming the file and the problem otherwise.
TsvdModelData read_tsvd_model(const std::filesystem::path& path);

// The Model that evaluates `m` (which must be valid): method() "tsvd".
std::unique_ptr<Model> make_tsvd_model(TsvdModelData m);

// Opens a model-tsvd/1 file (load_model dispatches here).
std::unique_ptr<Model> load_tsvd_model(const std::filesystem::path& path);

}  // namespace tl::factor
