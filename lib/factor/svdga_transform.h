#pragma once
// Kurt et al.'s transformations of R'(xi, d) before the rank-K fit, with their exact inverses.
//
// Reading of the paper's Table 1 (its OCR is garbled; docs/svd-ga.md says why this reading):
//   ID0  R'' = R'                                        no genes
//   ID1  R'' = ln(1 + R'/a_s[c])                         genes a_s[R], a_s[G], a_s[B]
//   ID2  R'' = ln(a_d + R'/a_s)                          genes a_d, a_s (shared by channels)
//   ID3  R'' = R'/m[c]                   if |d| <= range[c]   genes a_s[R,G,B], range[R,G,B]
//        R'' = ln(1 + R'/(a_s[c] m[c]))  otherwise
// with m[c] the largest value of channel c over the whole data set (fixed before the search,
// stored with the model) and |d| = sqrt(dx^2 + dy^2) in grid points.
//
// The inverses are exact where the forward map is defined; applied to a reconstruction they
// may give negative values (a rank-K fit is not non-negative), which are kept as they are: the
// fitness scores what the model would give.

#include <array>
#include <cstdint>
#include <cmath>
#include <span>
#include <string>
#include <vector>

namespace tl::factor {

struct Transform {
  int id = 0;                         // 0..3
  std::vector<double> genes;          // the chromosome, layout above
  std::array<double, 3> channel_max{1, 1, 1};  // m[c] (ID3 only)

  // Genes a transform ID takes: 0, 3, 2, 6. Throws tl::Error for an unknown ID.
  static int gene_count(int id);
  // "a_s[R]", "a_d", "range[B]", ... for each gene of `id`.
  static std::vector<std::string> gene_names(int id);

  // False with a message for an unknown ID, the wrong number of genes, scale genes that are
  // not finite and positive, a negative or non-finite range, or a channel max <= 0.
  bool IsValid(std::string* error) const;

  // The forward and inverse maps of channel c at offset (dx, dy), one value.
  double forward(double r, int c, int dx, int dy) const;
  double inverse(double t, int c, int dx, int dy) const;

  // Per-channel, per-offset coefficients that make both maps one formula,
  //   forward  t = lb[d] + log1p(gain[d] r)   (a log map)   or   t = gain[d] r   (linear)
  //   inverse  r = expm1(t - lb[d]) / gain[d]               or   r = t / gain[d]
  // for the K*K offsets of a kernel (row-major, dy then dx). ID2's ln(a_d + r/a_s) is
  // written ln(a_d) + log1p(r / (a_s a_d)), so small values survive float32 on both ways.
  struct Coefficients {
    std::vector<std::uint8_t> log;  // 1 for a log map, 0 for a linear one
    std::vector<float> lb;          // ln of the offset (0 but for ID2)
    std::vector<float> gain;
  };
  Coefficients coefficients(int c, int kernel_size) const;
};

// Applies the map of `coef` to a row of K*K values in place.
void forward_row(const Transform::Coefficients& coef, std::span<float> row);
void inverse_row(const Transform::Coefficients& coef, std::span<float> row);

}  // namespace tl::factor
