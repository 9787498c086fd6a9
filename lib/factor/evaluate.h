#pragma once
// How well a model reproduces a reference: the figures of Peers et al. 2006, Table 1 (min /
// avg / max relative error per response, compression ratio) plus RMSE and PSNR, and the
// per-response relative-error map of their Figure 7.
//
// Every model is judged on the measured support only (factor::in_support: the exit point lies
// inside the grid) and on the reference's valid points, all three channels together, so
// models of different methods compare fairly. The reference and the model are read a block of
// grid rows at a time; memory is one block of each plus the W x H error map.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "factor/model.h"
#include "io/manifest.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

struct EvaluateOptions {
  std::size_t block_bytes = std::size_t(32) << 20;  // reference rows read at once (and model rows)
};

struct Evaluation {
  std::string method;  // the model's
  int width = 0, height = 0, kernel_size = 0;

  // Points: `evaluated` have a valid, non-zero reference over the support; `unmeasured` are
  // not valid in the reference; `dark` are valid but zero over the support (no relative
  // error; they still count in the RMSE).
  std::int64_t evaluated = 0, unmeasured = 0, dark = 0;

  // Relative error of response i: ||R_i - R~_i|| / ||R_i|| over its support, all channels.
  double relative_min = 0, relative_avg = 0, relative_max = 0;
  // Its square, ||R_i - R~_i||^2 / ||R_i||^2: the squared error over the response's energy
  // (sum of squares), the other reading of Peers et al.'s Table 1 (docs/formats.md).
  double squared_min = 0, squared_avg = 0, squared_max = 0;
  double rmse = 0;  // over every support entry and channel of the valid points
  double peak = 0;  // largest reference value there
  // 20 log10(peak / rmse), the peak being the largest reference value over the support (Kurt
  // et al. report the RMSE itself); empty when the model is exact (rmse = 0).
  std::optional<double> psnr;
  // Negative values of the model over the support of the valid points (a renderer cannot use
  // negative light): how many (of `entries`), the most negative, and their share of the
  // model's absolute sum, sum |R~ < 0| / sum |R~|.
  std::int64_t negative_count = 0, entries = 0;
  double negative_min = 0, negative_share = 0;

  std::size_t original_bytes = 0;  // the measured kernels: W * H * K * K * 3 float32
  std::size_t factored_bytes = 0;  // Model::factored_bytes()
  double ratio = 0;                // factored / original (Peers: 1/35 .. 1/74)

  // [H][W] relative error of each response; 0 where there is none (unmeasured or dark).
  std::vector<float> error_map;
};

// Compares `model` with `reference` response by response.
//   [in] model_name  names the model in messages (its file)
// Throws tl::Error when the grids or kernel sizes differ, when the reference has no valid,
// non-zero response, for bad data in the reference (NaN, Inf, negative values), for a damaged
// file; tl::Cancelled when `progress` asks to stop. Deterministic: per-point sums are reduced
// in point order whatever the number of threads.
Evaluation evaluate(const Model& model, const std::string& model_name,
                    const responses::Reader& reference, const EvaluateOptions& opt = {},
                    const Progress& progress = {});

// ---- Reporting: one row per evaluation ----

// "1/69" for a model 69 times smaller than the data, "2.50" for one larger than it.
std::string ratio_string(double ratio);
// "2.76 MB", "898 kB", "1.60 GB" (decimal units, as the paper's table).
std::string bytes_string(std::size_t bytes);

// The row as JSON: name, model, reference, method, grid, kernel_size, counts, the errors,
// bytes and ratio (psnr null for an exact model).
io::Json evaluation_json(const Evaluation& e, const std::string& name, const std::string& model,
                         const std::string& reference);

// The header (two lines) and one row of the Markdown table, Table 1's columns first; the
// relighting error's mean when there is one (render/projections.h), "-" otherwise.
std::string markdown_header();
std::string markdown_row(const Evaluation& e, const std::string& name,
                         std::optional<double> relight_mean = std::nullopt);

// A table with `row` for `name`: a new table when `existing` is empty, else `existing` with the
// row of the same name replaced (a re-run) or the row appended. Throws tl::Error, naming
// `source`, when `existing` does not start with markdown_header().
std::string upsert_markdown_row(const std::string& existing, const std::string& source,
                                const std::string& name, const std::string& row);

}  // namespace tl::factor
