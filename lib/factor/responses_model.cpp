#include "factor/responses_model.h"

#include <algorithm>
#include <cstring>

#include "util/error.h"

namespace tl::factor {

ResponsesModel::ResponsesModel(const std::filesystem::path& path, std::size_t cache_bytes)
    : reader_(path) {
  const std::size_t row_bytes = reader_.info().row_floats() * sizeof(float);
  capacity_rows_ = std::max<std::size_t>(2, cache_bytes / row_bytes);
}

ResponsesModel::Row ResponsesModel::row(int y) const {
  // Reading under the lock: HDF5 serialises reads anyway, and a second thread asking for the
  // same row waits for it instead of reading it again.
  std::lock_guard lock(mutex_);
  for (auto it = cache_.begin(); it != cache_.end(); ++it)
    if (it->first == y) {
      cache_.splice(cache_.begin(), cache_, it);
      return it->second;
    }
  auto data = std::make_shared<std::vector<float>>(reader_.info().row_floats());
  reader_.read_rows(y, 1, *data);
  cache_.emplace_front(y, data);
  if (cache_.size() > capacity_rows_) cache_.pop_back();
  return data;
}

void ResponsesModel::response(int x, int y, std::span<float> out) const {
  const responses::Info& i = reader_.info();
  const std::size_t per_point = i.window() * 3;
  if (x < 0 || x >= i.width || y < 0 || y >= i.height || out.size() != per_point)
    throw Error("internal: response (" + std::to_string(x) + ", " + std::to_string(y) +
                ") outside the grid or of the wrong size");
  const Row r = row(y);
  std::memcpy(out.data(), r->data() + std::size_t(x) * per_point, per_point * sizeof(float));
}

}  // namespace tl::factor
