#pragma once
// clusters.h5: which basis material each sample point belongs to, and each cluster's
// homogeneous kernel g_c(d) (Peers et al. 2006, section 5.4).
//
// `cluster` writes it (k-means on the radial fall-off features), `nmf` reads it to build
// G(xi, xo) = g_{label(xi)}(xo - xi). The kernels are stored as fitted, eps floor included, so
// a reader uses them as they are.
//
// Layout (HDF5, kind "clusters/1"; docs/formats.md):
//   /labels    int32   [H][W]        cluster of each point, 0..C-1; -1 for a point without a
//                                    measured response (valid = 0 in responses.h5)
//   /kernels   float32 [C][K][K][3]  g_c(d), layout of one response ([dy + K/2][dx + K/2][rgb])
//   /features  float32 [H][W][F]     the feature vector each point was clustered by
// Root attributes: schema "clusters/1", clusters C, kernel_mode "mean" | "max", eps,
// kernel_size K, width W, height H.

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "io/atomic.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

struct Clusters {
  int count = 0;  // C, at least 1
  int width = 0, height = 0, kernel_size = 0;
  std::string kernel_mode = "mean";  // how g_c was formed from the cluster's responses
  double eps = 0;                    // floor of g_c relative to its per-channel maximum
  std::vector<std::int32_t> labels;  // [H][W], -1 or 0..C-1
  std::vector<float> kernels;        // [C][K][K][3]
  std::vector<float> features;       // [H][W][F]
  int feature_size = 0;              // F, at least 1

  std::size_t points() const { return std::size_t(width) * height; }
  std::size_t kernel_floats() const { return std::size_t(kernel_size) * kernel_size * 3; }
  // g_c: K*K*3 floats in the layout of one response.
  std::span<const float> kernel(int c) const {
    return {kernels.data() + std::size_t(c) * kernel_floats(), kernel_floats()};
  }
  // False with a message when sizes disagree, a label is out of range, a kernel value is
  // negative or not finite, or kernel_mode is unknown.
  bool IsValid(std::string* error) const;
};

// Writes clusters.h5 atomically (temporary + rename; an identical file is kept with its
// mtime). Throws tl::Error when `c` is not valid or the file cannot be written.
io::CommitResult write_clusters(const std::filesystem::path& path, const Clusters& c);

// Reads and checks clusters.h5: schema, attributes, dataset dtypes and shapes, label range,
// kernel values. Throws tl::Error naming the file and the problem otherwise.
Clusters read_clusters(const std::filesystem::path& path);

// The homogeneous kernel of every cluster from the responses of its members.
//   [in]  r       the responses; read in row blocks, so memory stays bounded
//   [in]  labels  [H][W] of r's grid: 0..count-1, or -1 to leave a point out. Points that
//                 are not valid in r are left out too.
//   [in]  mode    "mean": g_c(d) = mean over members of R'(xi, d); "max": the maximum
//   [in]  eps     >= 0: per cluster and channel, g_c(d) >= eps * max_d g_c(d)
//   [out] g_c for c = 0..count-1: [count][K][K][3]
// Only the measured support enters (xi + d inside the grid), so kernels match what the
// factorisation fits. A cluster and channel whose responses are all zero (or a cluster
// without members) gets a flat kernel of 1: G stays positive and the factors fit the zeros.
// Deterministic: the same result for any number of threads and of processes (tl::mpi: the
// sums are formed in fixed slices of rows, mpi/slices.h). Collective: every process of the
// world calls it, reads its slices and gets the kernels. Throws tl::Error for labels of the
// wrong size or out of range, count < 1, an unknown mode or eps < 0 (and what read_rows
// throws for bad data).
std::vector<float> cluster_kernels(const responses::Reader& r,
                                   const std::vector<std::int32_t>& labels, int count,
                                   const std::string& mode, double eps,
                                   const Progress& progress = {});

// The eps floor alone, in place on [count][K][K][3] kernels (what cluster_kernels applies
// last): per cluster and channel g = max(g, eps * max g); all-zero channels become 1.
void floor_kernels(std::span<float> kernels, int count, int kernel_size, double eps);

}  // namespace tl::factor
