#pragma once
// Grid rows in a fixed number of slices that the processes of a world share, slice s on
// process s mod P, and the two collectives the factor tools build on them.
//
// A sum over the grid is formed slice by slice, each slice's from zero, and the slices' sums
// are added in slice order: the same additions for any number of processes, so a result's
// bytes do not depend on it (MPI's own reductions may associate in any order). The slices are
// fixed by the data alone (the rows, and a tool's own unit of them), never by the number of
// processes; more processes than slices wait.

#include <cstddef>
#include <functional>
#include <span>
#include <vector>

namespace tl::mpi {

class RowSlices {
 public:
  // min(rows, most) slices of `rows` grid rows, as even as whole rows allow; most <= 4000.
  // With `unit` > 1, slices begin on multiples of `unit` rows (the block rows of a tiled
  // pass), min(ceil(rows / unit), most) of them, as even as whole units allow.
  // The messages of ordered_sum, gather_rows and share use tags below 8192.
  RowSlices(int rows, int most = 16, int unit = 1);
  // Slices with given bounds: slice s is rows [begins[s], begins[s + 1]), which may be empty
  // (a subset of the rows of other slices); at least one slice, at most 4000.
  explicit RowSlices(std::vector<int> begins);
  int count() const { return count_; }
  int begin(int s) const;  // first row of slice s; begin(count()) == rows
  int end(int s) const { return begin(s + 1); }
  int owner(int s) const;
  // This process's slices, in order (none past the count).
  std::vector<int> mine() const;
  // Rows in this process's slices (at least 1, for progress fractions).
  int rows_mine() const;

 private:
  int rows_ = 0, count_ = 0, unit_ = 1;
  std::vector<int> begins_;  // given bounds, when not empty
};

// Collective. `sum` (size n) becomes the sum over the slices, in slice order, of what
// add_slice(s, part) adds for slice s into `part` (zeroed first), run on s's owner. The result
// is on the last slice's owner, whose rank is returned; elsewhere `sum` holds partial values.
// The running sum passes from process to process as the slices do (n doubles a hop).
// `combine(sum, part)`, when given, folds a slice's part into the running sum instead of +=
// (a maximum, or sums and maxima side by side); it is called in slice order too.
using Combine = std::function<void(std::span<double> sum, std::span<const double> part)>;
int ordered_sum(const RowSlices& slices, std::vector<double>& sum, std::size_t n,
                const std::function<void(int s, std::span<double> part)>& add_slice,
                const Combine& combine = {});

// Collective. On every process `data` holds `planes` planes `plane_stride` values apart, each
// `row_size` values per grid row; each process has filled the rows of its slices. Afterwards
// the root holds every row (the others are unchanged).
void gather_rows(const RowSlices& slices, std::span<float> data, std::size_t row_size,
                 int planes = 1, std::size_t plane_stride = 0);
void gather_rows(const RowSlices& slices, std::span<double> data, std::size_t row_size,
                 int planes = 1, std::size_t plane_stride = 0);
// Collective. As gather_rows, and then every process holds every row (the root's data is
// broadcast): the factors that every process reads whole.
void share_rows(const RowSlices& slices, std::span<float> data, std::size_t row_size,
                int planes = 1, std::size_t plane_stride = 0);

// Collective. `values` holds `per_slice` values for each slice, in slice order, and each
// process has filled those of its slices; afterwards every process holds all of them.
void share(const RowSlices& slices, std::span<double> values, std::size_t per_slice);

}  // namespace tl::mpi
