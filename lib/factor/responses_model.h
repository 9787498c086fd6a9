#pragma once
// A responses.h5 seen as a model: the measured (or ground-truth) responses are their own exact
// model, so the evaluation tool and relight take measured data wherever they take a factored
// model (an evaluation of the reference against itself is the zero-error, ratio-1 baseline).
//
// The file stays on disk: response(x, y) reads the whole grid row that holds (x, y) (the file
// is chunked by rows) and keeps the most recently used rows in a bounded cache, so sweeping
// the grid in row order, as Model::rows does, reads every row once.

#include <cstddef>
#include <filesystem>
#include <list>
#include <memory>
#include <mutex>
#include <vector>

#include "factor/model.h"
#include "responses/responses.h"

namespace tl::factor {

class ResponsesModel : public Model {
 public:
  // Opens `path` (tl::Error naming the file when it is not a valid responses.h5).
  // `cache_bytes` bounds the row cache; at least two rows are kept whatever it says.
  explicit ResponsesModel(const std::filesystem::path& path,
                          std::size_t cache_bytes = std::size_t(64) << 20);

  std::string method() const override { return "responses"; }
  const responses::Info& info() const override { return reader_.info(); }
  // Thread-safe. Throws tl::Error (from responses::Reader) for NaN, Inf or negative data and
  // for a file cut short.
  void response(int x, int y, std::span<float> out) const override;
  // The responses themselves are the parameters: W * H * K * K * 3 float32.
  std::size_t factored_bytes() const override { return reader_.info().bytes(); }

 private:
  using Row = std::shared_ptr<const std::vector<float>>;
  Row row(int y) const;

  responses::Reader reader_;
  std::size_t capacity_rows_;
  mutable std::mutex mutex_;
  mutable std::list<std::pair<int, Row>> cache_;  // most recently used first
};

}  // namespace tl::factor
