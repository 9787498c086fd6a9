#pragma once
// responses.h5: the measured (or ground-truth) spatial subsurface scattering Rd.
//
// Layout (HDF5, kind "responses/1"; see docs/formats.md):
//   /responses  float32 [H][W][K][K][3]  R'(xi, d) = Rd(xi, xi + d): the K x K window of exit
//                                        points centred on the lit point xi, RGB, row-major
//                                        (window row = dy + K/2, column = dx + K/2)
//   /valid      uint8   [H][W]           1 where the response was measured
//   /energy     float32 [H][W][3]        sum of each response over its window
// Root attributes: schema "responses/1", kernel_size K, width W, height H, roi [x, y, w, h]
// (projector pixels of the sample grid), pixel_pitch_mm, white_balance [3].
//
// Units: a response value is the fraction of the light entering at the projector pixel xi
// that leaves through the projector pixel xo (dimensionless; Rd integrated over both pixels'
// footprints), so a response's sum is the diffuse albedo seen within the window.
//
// Files are written and read in row blocks (rows of the sample grid), so memory stays bounded
// whatever the size.

#include <array>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "io/atomic.h"
#include "io/h5.h"
#include "util/types.h"

namespace tl::responses {

namespace fs = std::filesystem;

struct Info {
  int width = 0;        // W: sample grid points in x
  int height = 0;       // H
  int kernel_size = 0;  // K, odd
  Rect roi;             // projector pixels of the sample grid (roi.w == W, roi.h == H)
  double pixel_pitch_mm = 0;
  std::array<double, 3> white_balance{1, 1, 1};

  std::size_t window() const { return std::size_t(kernel_size) * kernel_size; }
  // Floats in one grid row of /responses: W * K * K * 3.
  std::size_t row_floats() const { return std::size_t(width) * window() * 3; }
  // Bytes of all responses (the "original size" of compression ratios).
  std::size_t bytes() const { return row_floats() * height * sizeof(float); }
  // False with a message when sizes are impossible (K even or < 1, empty grid, ...).
  bool IsValid(std::string* error) const;
};

// Index of exit offset (dx, dy), |dx|, |dy| <= K/2, channel c within one response.
inline std::size_t window_index(int kernel_size, int dx, int dy, int c) {
  const int h = kernel_size / 2;
  return (std::size_t(dy + h) * kernel_size + (dx + h)) * 3 + c;
}

// Writes responses.h5 row block by row block to an atomic temporary; commit() moves it into
// place. Rows may come in any order but every row must be written once before commit().
// The grid attributes every file that stands for responses carries (responses/1 and every
// model-*/1): width, height, kernel_size, roi, pixel_pitch_mm, white_balance.
void write_info(h5::File& file, const Info& info);
// Reads them back; tl::Error "`name`: <what>" with `hint` for a malformed or invalid one. A
// missing white_balance is an error unless `white_balance_optional` (then {1, 1, 1}).
Info read_info(const h5::File& file, const std::string& name, const std::string& hint,
               bool white_balance_optional = false);

class Writer {
 public:
  Writer(const fs::path& path, const Info& info);
  const Info& info() const { return info_; }
  // Rows [y0, y0 + n): responses n * row_floats(), valid n * W. /energy is derived.
  void write_rows(int y0, int n, std::span<const float> responses,
                  std::span<const std::uint8_t> valid);
  io::CommitResult commit();

 private:
  Info info_;
  io::AtomicFile out_;
  std::unique_ptr<h5::File> file_;
  std::unique_ptr<h5::Dataset> responses_, valid_, energy_;
  std::vector<bool> written_;
};

class Reader {
 public:
  // Opens and checks the layout (datasets, dtypes, shapes, attributes): tl::Error naming the
  // file and what is wrong otherwise.
  explicit Reader(const fs::path& path);
  const Info& info() const { return info_; }
  const fs::path& path() const { return path_; }
  // Rows [y0, y0 + n) of /responses into `out` (n * row_floats()). Throws tl::Error when the
  // data holds NaN, Inf or negative values, naming the file and the first bad point.
  void read_rows(int y0, int n, std::span<float> out) const;
  std::vector<std::uint8_t> valid() const;
  std::vector<float> energy() const;

 private:
  fs::path path_;
  Info info_;
  h5::File file_;
};

}  // namespace tl::responses
