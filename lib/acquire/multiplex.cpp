#include "acquire/multiplex.h"

#include <bit>
#include <cmath>
#include <string>

#include "util/error.h"

namespace tl::acquire {

bool is_s_matrix_size(int n) {
  return n >= 1 && n < (1 << 30) && std::has_single_bit(unsigned(n) + 1u);
}

namespace {

void check_size(int n) {
  if (!is_s_matrix_size(n))
    throw UsageError("a Hadamard S-matrix code has 2^k - 1 patterns, not " + std::to_string(n),
                     "choose a group size of 1, 3, 7, 15, 31, 63, 127 or 255");
}

}  // namespace

std::vector<std::uint8_t> s_matrix(int n) {
  check_size(n);
  std::vector<std::uint8_t> s(std::size_t(n) * n);
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i)
      s[std::size_t(j) * n + i] = std::popcount(unsigned(j + 1) & unsigned(i + 1)) & 1u;
  return s;
}

std::vector<int> group_sizes(int offsets, int n) {
  check_size(n);
  if (offsets < 0)
    throw UsageError("a negative number of offsets (" + std::to_string(offsets) + ")");
  std::vector<int> sizes(std::size_t(offsets / n), n);
  for (int rest = offsets % n; rest > 0;) {
    const int k = std::bit_width(unsigned(rest) + 1u) - 1;  // largest 2^k - 1 <= rest
    const int size = (1 << k) - 1;
    sizes.push_back(size);
    rest -= size;
  }
  return sizes;
}

void demultiplex(int n, std::span<const float* const> measured, std::span<float* const> out,
                 std::size_t count) {
  check_size(n);
  if (measured.size() != std::size_t(n) || out.size() != std::size_t(n))
    throw Error("demultiplex: a group of " + std::to_string(n) + " takes " + std::to_string(n) +
                " images, got " + std::to_string(measured.size()) + " in and " +
                std::to_string(out.size()) + " out");
  const std::vector<std::uint8_t> s = s_matrix(n);
  const double scale = 2.0 / (n + 1);
  // Per pixel: sum of all measurements once, then x_i = scale (2 sum_{j: S[j][i]=1} m_j - total).
  std::vector<double> acc(static_cast<std::size_t>(n));
  for (std::size_t p = 0; p < count; ++p) {
    double total = 0;
    for (int j = 0; j < n; ++j) total += measured[std::size_t(j)][p];
    for (int i = 0; i < n; ++i) {
      double lit = 0;
      for (int j = 0; j < n; ++j)
        if (s[std::size_t(j) * n + i]) lit += measured[std::size_t(j)][p];
      acc[std::size_t(i)] = scale * (2 * lit - total);
    }
    for (int i = 0; i < n; ++i) out[std::size_t(i)][p] = float(acc[std::size_t(i)]);
  }
}

void demultiplex_variance(int n, std::span<const float* const> variance, float* out,
                          std::size_t count) {
  check_size(n);
  if (variance.size() != std::size_t(n))
    throw Error("demultiplex_variance: a group of " + std::to_string(n) + " takes " +
                std::to_string(n) + " variance images, got " + std::to_string(variance.size()));
  const double scale2 = 4.0 / (double(n + 1) * (n + 1));
  for (std::size_t p = 0; p < count; ++p) {
    double sum = 0;
    for (int j = 0; j < n; ++j) sum += variance[std::size_t(j)][p];
    out[p] = float(scale2 * sum);
  }
}

DemuxResult demultiplex_images(int n, const std::vector<exr::Image>& captures,
                               const exr::Image* noise, double z, const std::string& what) {
  check_size(n);
  if (captures.size() != std::size_t(n))
    throw Error(what + ": a group of " + std::to_string(n) + " takes " + std::to_string(n) +
                    " captures, got " + std::to_string(captures.size()),
                "capture every pattern of the group");
  const exr::Image& first = captures.front();
  const auto same = [&](const exr::Image& img) {
    return img.width == first.width && img.height == first.height && img.channels == first.channels;
  };
  for (std::size_t j = 0; j < captures.size(); ++j)
    if (!same(captures[j]))
      throw Error(what + ": capture " + std::to_string(j) + " is " +
                      std::to_string(captures[j].width) + "x" + std::to_string(captures[j].height) +
                      " with " + std::to_string(captures[j].channels) + " channels, capture 0 " +
                      std::to_string(first.width) + "x" + std::to_string(first.height) + " with " +
                      std::to_string(first.channels),
                  "demultiplex captures of one camera and one group");
  if (noise && !same(*noise))
    throw Error(what + ": the noise image's size or channels differ from the captures'",
                "pass the noise floor of the same camera (calib/black.h5's variance)");
  DemuxResult r;
  const std::size_t count = first.pixels.size();
  std::vector<const float*> in;
  std::vector<float*> out;
  r.offsets.reserve(std::size_t(n));
  for (int i = 0; i < n; ++i) {
    exr::Image img(first.width, first.height, first.channels);
    img.attributes = first.attributes;
    r.offsets.push_back(std::move(img));
  }
  for (const exr::Image& c : captures) in.push_back(c.pixels.data());
  for (exr::Image& o : r.offsets) out.push_back(o.pixels.data());
  demultiplex(n, in, out, count);
  r.values = count * std::size_t(n);
  if (noise) {
    r.variance = exr::Image(first.width, first.height, first.channels);
    std::vector<const float*> var(std::size_t(n), noise->pixels.data());
    demultiplex_variance(n, var, r.variance.pixels.data(), count);
    for (const exr::Image& o : r.offsets)
      for (std::size_t p = 0; p < count; ++p)
        r.negative += o.pixels[p] < -z * std::sqrt(double(r.variance.pixels[p]));
  }
  return r;
}

double multiplex_gain(int n) {
  check_size(n);
  return (n + 1) / (2 * std::sqrt(double(n)));
}

}  // namespace tl::acquire
