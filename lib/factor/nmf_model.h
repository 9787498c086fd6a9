#pragma once
// Peers et al. 2006's factored model, as written by nmf (model-nmf/1, see factor/model.h), and
// its extension with a kernel per term, as written by knmf (model-knmf/1, factor/knmf.h).
//
// Per colour channel c, exit point o = i + d inside the grid (the measured support):
//   model-nmf/1:   R~_c(i, o) = (sum_t F_c[i][t] H_c[t][o]) * g_{label(i)}(d)_c
//   model-knmf/1:  R~_c(i, o) = (sum_t F_c[i][t] H_c[t][o] V_c[t][d]) * g_{label(i)}(d)_c
// and 0 outside the support. A point with label -1 (no measured response) models to 0.
//
// Sizes: factored_bytes() counts F, H and the kernels as float32, as the paper's Table 1 does;
// the labels (int32 [H][W], 1/(3 * 2T) of F + H) are not counted: they are the clustering's
// output, shared by every model fitted on the same clusters.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "factor/model.h"
#include "io/atomic.h"

namespace tl::factor {

// The contents of a model-nmf/1 file.
struct NmfModelData {
  responses::Info info;  // grid, kernel size, ROI, pitch, white balance of the responses
  int terms = 0;         // T
  int clusters = 0;      // C
  std::vector<float> F;  // [3][N][T], N = W*H, point index y*W + x
  std::vector<float> H;  // [3][T][N]
  std::vector<std::int32_t> labels;  // [H][W]: cluster of each point, -1 not measured
  std::vector<float> kernels;        // [C][K][K][3], eps floor included (positive)
  // model-knmf/1 only: each term's kernel, [3][T][K*K] (index (dy + K/2) K + dx + K/2);
  // empty for model-nmf/1 (as if all ones).
  std::vector<float> V;
  std::vector<std::array<double, 3>> error_history;  // weighted error after each iteration
  // How it was fitted (root attributes).
  double eps = 0;
  std::string kernel_mode = "mean";
  std::uint64_t seed = 0;
  double tolerance = 0;

  std::size_t points() const { return std::size_t(info.width) * info.height; }
  bool term_kernels() const { return !V.empty(); }
  const char* schema() const { return term_kernels() ? "model-knmf/1" : "model-nmf/1"; }
  int iterations() const { return static_cast<int>(error_history.size()); }
  // F, H, V and kernels as float32 (see above).
  std::size_t factored_bytes() const;
  // False with a message when sizes disagree, labels are out of range or values are not
  // finite and non-negative (kernels: positive).
  bool IsValid(std::string* error) const;
};

// Writes model-nmf/1 (or model-knmf/1 when m has V) atomically (an identical file is kept with its
// mtime). Throws tl::Error when `m` is not valid or the file cannot be written.
io::CommitResult write_nmf_model(const std::filesystem::path& path, const NmfModelData& m);

// Reads and checks a model-nmf/1 or model-knmf/1 file; tl::Error naming the file and the problem
// otherwise.
NmfModelData read_nmf_model(const std::filesystem::path& path);

// The Model that evaluates `m` (which must be valid).
std::unique_ptr<Model> make_nmf_model(NmfModelData m);

// Opens a model-nmf/1 or model-knmf/1 file; tl::Error naming the file and what is wrong otherwise.
std::unique_ptr<Model> load_nmf_model(const std::filesystem::path& path);

}  // namespace tl::factor
