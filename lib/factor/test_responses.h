#pragma once
// Test fixtures shared by the factor tests: small responses.h5 files from a formula.

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <vector>

#include "responses/responses.h"

namespace tl::factor::testing {

// The Info of a w x h grid with kernel size k at 0.5 mm pitch.
inline responses::Info grid(int w, int h, int k) {
  responses::Info info;
  info.width = w;
  info.height = h;
  info.kernel_size = k;
  info.roi = {0, 0, w, h};
  info.pixel_pitch_mm = 0.5;
  return info;
}

using ValueFn = std::function<float(int x, int y, int dx, int dy, int c)>;

// A smooth response that brightens across the grid, a Gaussian fall-off, and per-channel scale.
inline float smooth_value(int x, int y, int dx, int dy, int c) {
  return float((1 + 0.1 * x + 0.05 * y) * std::exp(-0.4 * (dx * dx + dy * dy)) * (1 + 0.2 * c));
}

// All responses of `info` from `value`, [H][W][K][K][3].
inline std::vector<float> responses_of(const responses::Info& info, const ValueFn& value) {
  std::vector<float> r(info.row_floats() * info.height);
  const int h = info.kernel_size / 2;
  std::size_t i = 0;
  for (int y = 0; y < info.height; ++y)
    for (int x = 0; x < info.width; ++x)
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx)
          for (int c = 0; c < 3; ++c) r[i++] = value(x, y, dx, dy, c);
  return r;
}

// Writes a responses.h5 whose values come from `value`; `valid` (W*H) defaults to all ones.
inline void write_responses(const std::filesystem::path& path, const responses::Info& info,
                            const ValueFn& value, std::vector<std::uint8_t> valid = {}) {
  if (valid.empty()) valid.assign(std::size_t(info.width) * info.height, 1);
  responses::Writer w(path, info);
  w.write_rows(0, info.height, responses_of(info, value), valid);
  w.commit();
}

}  // namespace tl::factor::testing
