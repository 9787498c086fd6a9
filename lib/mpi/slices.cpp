#include "mpi/slices.h"

#include <algorithm>
#include <cstdint>

#include "mpi/comm.h"
#include "util/error.h"

namespace tl::mpi {
namespace {

// Message tags: a running sum to slice s's owner, a gathered or shared slice s; below 8192
// both, which callers may use above (MPI allows tags up to 32767 at least). share and
// gather_rows may use the same tags: MPI matches one sender's messages of a tag in the order
// they were sent, and every collective here receives all it waits for before it returns.
int sum_tag(int s) {
  return 1 + s;
}
int gather_tag(int s) {
  return 4096 + s;
}

}  // namespace

RowSlices::RowSlices(int rows, int most, int unit) : rows_(rows), unit_(unit) {
  if (rows < 1 || most < 1 || most > 4000 || unit < 1)
    throw Error("internal: row slices of " + std::to_string(rows) + " rows, at most " +
                std::to_string(most) + ", in units of " + std::to_string(unit));
  count_ = std::min((rows + unit - 1) / unit, most);
}

RowSlices::RowSlices(std::vector<int> begins) : begins_(std::move(begins)) {
  const bool ordered = std::ranges::is_sorted(begins_);
  if (begins_.size() < 2 || begins_.size() > 4001 || begins_.front() != 0 || !ordered)
    throw Error("internal: row slices of " + std::to_string(begins_.size()) + " bounds");
  rows_ = begins_.back();
  count_ = int(begins_.size()) - 1;
}

int RowSlices::begin(int s) const {
  if (!begins_.empty()) return begins_[s];
  const int units = (rows_ + unit_ - 1) / unit_;
  return std::min(rows_, unit_ * int(std::int64_t(s) * units / count_));
}

int RowSlices::owner(int s) const {
  return s % size();
}

std::vector<int> RowSlices::mine() const {
  std::vector<int> out;
  for (int s = rank(); s < count_; s += size()) out.push_back(s);
  return out;
}

int RowSlices::rows_mine() const {
  int n = 0;
  for (const int s : mine()) n += end(s) - begin(s);
  return std::max(n, 1);
}

int ordered_sum(const RowSlices& slices, std::vector<double>& sum, std::size_t n,
                const std::function<void(int, std::span<double>)>& add_slice,
                const Combine& combine) {
  const int me = rank();
  const std::vector<int> own = slices.mine();
  sum.assign(own.empty() ? 0 : n, 0.0);
  std::vector<double> part(own.empty() ? 0 : n);
  Pending sent;
  for (const int s : own) {
    std::ranges::fill(part, 0.0);
    add_slice(s, part);
    sent.wait();  // the sum's last send has left before the sum changes
    if (s == 0) {
      sum.swap(part);
    } else {
      if (slices.owner(s - 1) != me) recv(sum, slices.owner(s - 1), sum_tag(s));
      if (combine)
        combine(sum, part);
      else
        for (std::size_t k = 0; k < n; ++k) sum[k] += part[k];
    }
    if (s + 1 < slices.count() && slices.owner(s + 1) != me)
      sent = isend(sum, slices.owner(s + 1), sum_tag(s + 1));
  }
  sent.wait();
  return slices.owner(slices.count() - 1);
}

namespace {

template <class T>
void gather_rows_of(const RowSlices& slices, std::span<T> data, std::size_t row_size, int planes,
                    std::size_t plane_stride) {
  if (planes < 1 ||
      (planes > 1 && plane_stride < std::size_t(slices.end(slices.count() - 1)) * row_size) ||
      data.size() <
          (planes - 1) * plane_stride + std::size_t(slices.end(slices.count() - 1)) * row_size)
    throw Error("internal: gather_rows over " + std::to_string(data.size()) +
                " values for planes of " + std::to_string(row_size) + " values a row");
  if (size() == 1) return;
  std::vector<T> piece;
  auto pack = [&](int s, bool out) {
    const std::size_t first = std::size_t(slices.begin(s)) * row_size,
                      len = std::size_t(slices.end(s) - slices.begin(s)) * row_size;
    piece.resize(len * planes);
    for (int p = 0; p < planes; ++p) {
      T* at = data.data() + p * plane_stride + first;
      if (out)
        std::copy_n(at, len, piece.data() + p * len);
      else
        std::copy_n(piece.data() + p * len, len, at);
    }
  };
  if (!root()) {
    for (const int s : slices.mine()) {
      pack(s, true);
      send(std::span<const T>(piece), 0, gather_tag(s));
    }
    return;
  }
  for (int s = 0; s < slices.count(); ++s) {
    if (slices.owner(s) == 0) continue;
    const std::size_t len = std::size_t(slices.end(s) - slices.begin(s)) * row_size;
    piece.resize(len * planes);
    recv(std::span<T>(piece), slices.owner(s), gather_tag(s));
    pack(s, false);
  }
}

}  // namespace

void gather_rows(const RowSlices& slices, std::span<float> data, std::size_t row_size, int planes,
                 std::size_t plane_stride) {
  gather_rows_of(slices, data, row_size, planes, plane_stride);
}

void gather_rows(const RowSlices& slices, std::span<double> data, std::size_t row_size, int planes,
                 std::size_t plane_stride) {
  gather_rows_of(slices, data, row_size, planes, plane_stride);
}

void share_rows(const RowSlices& slices, std::span<float> data, std::size_t row_size, int planes,
                std::size_t plane_stride) {
  gather_rows(slices, data, row_size, planes, plane_stride);
  broadcast(data, 0);
}

void share(const RowSlices& slices, std::span<double> values, std::size_t per_slice) {
  if (values.size() != std::size_t(slices.count()) * per_slice)
    throw Error("internal: share of " + std::to_string(values.size()) + " values for " +
                std::to_string(slices.count()) + " slices of " + std::to_string(per_slice));
  if (size() == 1) return;
  auto of = [&](int s) { return values.subspan(std::size_t(s) * per_slice, per_slice); };
  if (root()) {
    for (int s = 0; s < slices.count(); ++s)
      if (slices.owner(s) != 0) recv(of(s), slices.owner(s), gather_tag(s));
  } else {
    for (const int s : slices.mine()) send(std::span<const double>(of(s)), 0, gather_tag(s));
  }
  broadcast(values, 0);
}

}  // namespace tl::mpi
