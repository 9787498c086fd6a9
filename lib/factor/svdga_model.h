#pragma once
// Kurt et al.'s factored model, as written by svd-ga (model-svdga/1, see factor/model.h).
//
// Per colour channel c, measured point i and offset d inside the measured support:
//   R~'_c(i, d) = inverse_transform_c,d( sum_j s_c[j] f_c[j][i] v_c[j][d] )
// and 0 outside the support and at points not measured (valid = 0), whose f is 0.
//
// Sizes: factored_bytes() counts f, s and v as float32 (s is stored as float64 for exactness
// but counts 4 bytes, as the other models are counted); the paper's own figure counts
// doubles, which gives the same ratio against responses counted as doubles.

#include <array>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "factor/model.h"
#include "factor/svdga_transform.h"
#include "io/atomic.h"

namespace tl::factor {

// The contents of a model-svdga/1 file.
struct SvdGaModelData {
  responses::Info info;                // grid, kernel size, ROI, pitch, white balance
  int terms = 0;                       // K of the paper: rank-1 terms per channel
  Transform transform;                 // ID, chromosome, channel maxima
  std::vector<float> f;                // [3][terms][N], N = W*H, point index y*W + x
  std::vector<double> s;               // [3][terms]
  std::vector<float> v;                // [3][terms][K*K], offset (dy + K/2) * K + dx + K/2
  std::vector<std::uint8_t> valid;     // [H][W]
  // The search: best and mean fitness of each generation, evaluations spent.
  std::vector<std::array<double, 2>> history;
  std::int64_t evaluations = 0;
  std::string algorithm;               // "sga", "cmaes", "de", "none"
  std::uint64_t seed = 0;
  double rmse = 0;                     // of the stored model over the support (see svdga.h)

  std::size_t points() const { return std::size_t(info.width) * info.height; }
  // f, s and v as float32.
  std::size_t factored_bytes() const;
  // False with a message when sizes disagree, the transform is invalid or values are not finite.
  bool IsValid(std::string* error) const;
};

// Writes model-svdga/1 atomically (an identical file is kept with its mtime). Throws tl::Error
// when `m` is not valid or the file cannot be written.
io::CommitResult write_svdga_model(const std::filesystem::path& path, const SvdGaModelData& m);

// Reads and checks a model-svdga/1 file; tl::Error naming the file and the problem otherwise.
SvdGaModelData read_svdga_model(const std::filesystem::path& path);

// The Model that evaluates `m` (which must be valid).
std::unique_ptr<Model> make_svdga_model(SvdGaModelData m);

// Opens a model-svdga/1 file; tl::Error naming the file and what is wrong otherwise.
std::unique_ptr<Model> load_svdga_model(const std::filesystem::path& path);

}  // namespace tl::factor
