#pragma once
// Ground-truth Rd of a material description (docs/materials.md has the formula):
//   Rd(xi, xo) = sqrt(a(xi) a(xo)) * T(xi, xo) * sum_m wbar_m(xi, xo) P_m(xo - xi)
// with P_m the dipole of basis material m integrated over the footprints of both pixels,
// wbar_m the mean weight of material m along the segment xi -> xo, T = exp(-integral of the
// blocking attenuation along the segment), a the albedo modulation. Every factor is
// symmetric in (xi, xo), so the result is reciprocal.

#include <filesystem>
#include <span>
#include <vector>

#include "sim/material.h"
#include "util/progress.h"
#include "util/types.h"

namespace tl::sim {

// P_m(d) for every basis material, offset |dx|, |dy| <= K/2 and channel:
// table[m][window_index(K, dx, dy, c)].
std::vector<std::vector<float>> footprint_profiles(const Material& m);

class Truth {
 public:
  explicit Truth(const Material& m);
  const Material& material() const { return m_; }
  // Responses of grid rows [y0, y0 + n): n * W * K * K * 3 floats, layout of responses.h5.
  void rows(int y0, int n, std::span<float> out) const;
  // Rd(xi, xo) of one pair, |xo - xi| <= K/2 per axis (a check for tests).
  std::array<float, 3> rd(int xi, int yi, int xo, int yo) const;

 private:
  struct Sample {
    int ox, oy;     // integer part of the sample's offset from xi
    float fx, fy;   // fractional part (bilinear weights)
    float weight;   // trapezoid weight, summing to 1 along the segment
  };
  void response(int x, int y, float* out) const;

  Material m_;
  Fields fields_;
  std::vector<std::vector<float>> profiles_;
  std::vector<std::vector<Sample>> path_;  // per window offset: samples along xi -> xi + d
  std::vector<float> length_mm_;           // per window offset: |d| in mm
  std::vector<float> interleaved_;         // per field point: weights of each material, sigma_b
};

struct TruthOptions {
  int origin_x = 0, origin_y = 0;  // projector pixel of grid point (0, 0), for the ROI
  int rows_per_block = 4;
};

// Writes the ground truth responses.h5 of `m` row block by row block (memory: one block).
void write_truth(const Material& m, const std::filesystem::path& out, const TruthOptions& opt,
                 const Progress& progress = {});

}  // namespace tl::sim
