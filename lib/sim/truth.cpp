#include "sim/truth.h"

#include <cmath>

#include "responses/responses.h"
#include "util/error.h"

namespace tl::sim {
namespace {

// Gauss-Legendre nodes and weights on [0, 1], 8 points.
constexpr double kNode[8] = {0.0198550717512319, 0.1016667612931866, 0.2372337950418355,
                             0.4082826787521751, 0.5917173212478249, 0.7627662049581645,
                             0.8983332387068134, 0.9801449282487681};
constexpr double kWeight[8] = {0.0506142681451881, 0.1111905172266872, 0.1568533229389436,
                               0.1813418916891810, 0.1813418916891810, 0.1568533229389436,
                               0.1111905172266872, 0.0506142681451881};

// Mean of R(|d + u - v| pitch) over u, v uniform in the unit pixel square: the difference
// s = u - v has the triangular density (1 - |s|) per axis, integrated piecewise on [-1, 0]
// and [0, 1] so the kink at 0 does not spoil the quadrature.
double footprint_mean(const Dipole& dp, int dx, int dy, double pitch) {
  double sum = 0;
  for (int hx = 0; hx < 2; ++hx)
    for (int ix = 0; ix < 8; ++ix) {
      const double sx = hx ? kNode[ix] : -kNode[ix];
      const double wx = kWeight[ix] * (1 - std::abs(sx));
      for (int hy = 0; hy < 2; ++hy)
        for (int iy = 0; iy < 8; ++iy) {
          const double sy = hy ? kNode[iy] : -kNode[iy];
          const double wy = kWeight[iy] * (1 - std::abs(sy));
          const double rx = (dx + sx) * pitch, ry = (dy + sy) * pitch;
          sum += wx * wy * dp.profile(std::sqrt(rx * rx + ry * ry));
        }
    }
  return sum;
}

}  // namespace

std::vector<std::vector<float>> footprint_profiles(const Material& m) {
  const int k = m.kernel_size, h = k / 2;
  const double area = m.pixel_pitch_mm * m.pixel_pitch_mm;
  std::vector<std::vector<float>> table;
  for (const BasisMaterial& b : m.basis) {
    std::vector<float> t(std::size_t(k) * k * 3);
    for (int c = 0; c < 3; ++c) {
      const Dipole dp(b.rgb[c]);
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx)
          t[(std::size_t(dy + h) * k + (dx + h)) * 3 + c] =
              static_cast<float>(area * footprint_mean(dp, dx, dy, m.pixel_pitch_mm));
    }
    table.push_back(std::move(t));
  }
  return table;
}

Truth::Truth(const Material& m)
    : m_(m), fields_(rasterize(m)), profiles_(footprint_profiles(m)) {
  const int k = m.kernel_size, h = k / 2;
  path_.resize(std::size_t(k) * k);
  length_mm_.resize(std::size_t(k) * k);
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx <= h; ++dx) {
      const std::size_t w = std::size_t(dy + h) * k + (dx + h);
      const double len = std::sqrt(double(dx * dx + dy * dy));
      length_mm_[w] = static_cast<float>(len * m.pixel_pitch_mm);
      // Samples at most half a pixel apart, both ends included (trapezoid rule).
      const int steps = std::max(1, static_cast<int>(std::ceil(len / 0.5)));
      for (int s = 0; s <= steps; ++s) {
        const double t = double(s) / steps;
        const double px = t * dx, py = t * dy;
        const double fx = std::floor(px), fy = std::floor(py);
        const double wt = (s == 0 || s == steps ? 0.5 : 1.0) / steps;
        path_[w].push_back({int(fx), int(fy), float(px - fx), float(py - fy), float(wt)});
      }
    }
  const std::size_t fields = m.basis.size() + 1, n = fields_.attenuation.size();
  interleaved_.resize(n * fields);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t b = 0; b < m.basis.size(); ++b) interleaved_[i * fields + b] = fields_.weight[b][i];
    interleaved_[i * fields + m.basis.size()] = fields_.attenuation[i];
  }
}

void Truth::response(int x, int y, float* out) const {
  const int k = m_.kernel_size, h = k / 2;
  const std::size_t nb = m_.basis.size(), nf = nb + 1;
  const std::size_t stride = fields_.stride;
  const float a_i = fields_.albedo[fields_.at(x, y)];
  std::vector<double> acc(nf);
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx <= h; ++dx) {
      const std::size_t w = std::size_t(dy + h) * k + (dx + h);
      std::fill(acc.begin(), acc.end(), 0.0);
      for (const Sample& s : path_[w]) {
        // Bilinear between the four field points around the sample (the fields are sampled at
        // pixel centres); the margin keeps every index inside.
        const float* p = interleaved_.data() + fields_.at(x + s.ox, y + s.oy) * nf;
        const float* q = p + stride * nf;
        const float w00 = (1 - s.fx) * (1 - s.fy), w10 = s.fx * (1 - s.fy);
        const float w01 = (1 - s.fx) * s.fy, w11 = s.fx * s.fy;
        for (std::size_t f = 0; f < nf; ++f)
          acc[f] += s.weight * (w00 * p[f] + w10 * p[nf + f] + w01 * q[f] + w11 * q[nf + f]);
      }
      const double transmittance = std::exp(-acc[nb] * length_mm_[w]);
      const double albedo = std::sqrt(double(a_i) * fields_.albedo[fields_.at(x + dx, y + dy)]);
      for (int c = 0; c < 3; ++c) {
        double mix = 0;
        for (std::size_t b = 0; b < nb; ++b) mix += acc[b] * profiles_[b][w * 3 + c];
        out[w * 3 + c] = static_cast<float>(albedo * transmittance * mix);
      }
    }
}

void Truth::rows(int y0, int n, std::span<float> out) const {
  const std::size_t per_point = std::size_t(m_.kernel_size) * m_.kernel_size * 3;
  if (out.size() != per_point * m_.width * n)
    throw Error("internal: truth row block of the wrong size");
#pragma omp parallel for schedule(dynamic, 4)
  for (int i = 0; i < n * m_.width; ++i)
    response(i % m_.width, y0 + i / m_.width, out.data() + std::size_t(i) * per_point);
}

std::array<float, 3> Truth::rd(int xi, int yi, int xo, int yo) const {
  const int k = m_.kernel_size, h = k / 2;
  if (std::abs(xo - xi) > h || std::abs(yo - yi) > h)
    throw Error("internal: Rd asked outside the kernel window");
  std::vector<float> r(std::size_t(k) * k * 3);
  response(xi, yi, r.data());
  const std::size_t w = (std::size_t(yo - yi + h) * k + (xo - xi + h)) * 3;
  return {r[w], r[w + 1], r[w + 2]};
}

void write_truth(const Material& m, const std::filesystem::path& out, const TruthOptions& opt,
                 const Progress& progress) {
  responses::Info info;
  info.width = m.width;
  info.height = m.height;
  info.kernel_size = m.kernel_size;
  info.roi = {opt.origin_x, opt.origin_y, m.width, m.height};
  info.pixel_pitch_mm = m.pixel_pitch_mm;
  report(progress, 0.0, "rasterising");
  const Truth truth(m);
  responses::Writer writer(out, info);
  const int block = std::max(1, opt.rows_per_block);
  std::vector<float> buf;
  const std::vector<std::uint8_t> valid(std::size_t(m.width) * block, 1);
  for (int y = 0; y < m.height; y += block) {
    const int n = std::min(block, m.height - y);
    buf.resize(info.row_floats() * n);
    truth.rows(y, n, buf);
    writer.write_rows(y, n, buf, std::span(valid.data(), std::size_t(m.width) * n));
    report(progress, double(y + n) / m.height, "responses");
  }
  writer.commit();
}

}  // namespace tl::sim
