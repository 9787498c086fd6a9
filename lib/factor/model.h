#pragma once
// A factored model of Rd over the sample grid, evaluated response by response.
//
// The one place that says how each model turns its parameters back into Rd: the evaluation
// tool, export-textures and relight all go through it. Every model covers the grid and
// kernel of the responses it was fitted to (info()); response(x, y) gives the modelled K x K
// window of the lit point (x, y) in the layout of responses.h5 ([dy + K/2][dx + K/2][rgb]).
//
// Support: Peers' model has one H column per exit point of the grid, so it is defined where
// xo = xi + d lies inside the grid ("the measured support") and gives 0 elsewhere. Errors are
// computed over that support for every model (in_support()), so models compare fairly.
//
// Files (kind in the root attribute "schema"; docs/formats.md):
//   model-nmf/1    Peers et al. 2006: R~(xi, xo)_c = (sum_t F_c[i][t] H_c[t][o]) g_{l(i)}(d)_c
//                  /F float32 [3][N][T], /H float32 [3][T][N] (N = W*H, point index y*W + x),
//                  /labels int32 [H][W], /kernels float32 [C][K][K][3] (g, eps-floored as
//                  fitted), /error_history float64 [iterations][3]
//   model-knmf/1   Peers' model with a kernel per term (factor/knmf.h): as model-nmf/1 with
//                  V_c[t][d] inside the sum, /V float32 [3][T][K][K]
//   model-svdga/1  Kurt et al.: R~'(xi, d)_c = inverse_transform(sum_j s_j f_j[i] v_j[d])
//                  per channel (defined in factor/svdga.h)
//   model-tsvd/1   plain truncated SVD, R~'(xi, d)_c = sum_j U_c[i][j] S_c[j] V_c[j][d], the
//                  equal-storage baseline (factor/tsvd.h)
//   responses/1    a responses.h5 is itself a model (exact), so relight and the evaluation
//                  tool take measured responses wherever they take a model.

#include <cstddef>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>

#include "responses/responses.h"

namespace tl::factor {

class Model {
 public:
  virtual ~Model() = default;
  // "nmf", "knmf", "svd-ga", "tsvd", "responses".
  virtual std::string method() const = 0;
  // Grid, kernel size, ROI, pixel pitch of the responses the model stands for.
  virtual const responses::Info& info() const = 0;
  // The modelled response of grid point (x, y): K*K*3 floats, layout of responses.h5.
  virtual void response(int x, int y, std::span<float> out) const = 0;
  // Bytes of the model's parameters as stored (float32), for compression ratios.
  virtual std::size_t factored_bytes() const = 0;

  // Responses of grid rows [y0, y0 + n) (n * W * K*K*3 floats), in parallel.
  void rows(int y0, int n, std::span<float> out) const;
};

// True when the exit point (x + dx, y + dy) lies inside the grid.
inline bool in_support(const responses::Info& info, int x, int y, int dx, int dy) {
  return x + dx >= 0 && x + dx < info.width && y + dy >= 0 && y + dy < info.height;
}

// Opens any model file by its "schema" attribute: model-nmf/1, model-knmf/1, model-svdga/1,
// model-tsvd/1 or responses/1. Throws tl::Error naming the file for anything else.
std::unique_ptr<Model> load_model(const std::filesystem::path& path);

// The factored bytes of the model in `match` (for fitting another at the same storage), after
// checking that it models the grid and kernel size of `info` (the responses `responses`).
// Throws tl::Error naming both files otherwise.
std::size_t matched_bytes(const std::filesystem::path& match, const responses::Info& info,
                          const std::filesystem::path& responses);

// A model size chosen to fit another model's storage (the tools' --match).
struct MatchedSize {
  std::size_t bytes = 0;  // the other model's factored bytes
  int size = 0;           // the most terms (or rank) whose model takes no more
};
// matched_bytes(), then size_for(bytes). Throws tl::Error when not even size 1 fits:
// `smallest` names that model ("a rank-1 model") and `option` the flag that sets the size by hand.
MatchedSize match_size(const std::filesystem::path& match, const responses::Info& info,
                       const std::filesystem::path& responses,
                       const std::function<int(std::size_t)>& size_for,
                       std::size_t smallest_bytes, const std::string& smallest,
                       const std::string& option);

}  // namespace tl::factor
