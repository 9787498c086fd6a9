#pragma once
// Multiplexed illumination with Hadamard S-matrix codes (Schechner, Nayar and Belhumeur, "A
// theory of multiplexed illumination", ICCV 2003; Harwit and Sloane, "Hadamard Transform
// Optics", 1979).
//
// A group of n single-offset grid patterns x_1..x_n (n = 2^k - 1) is captured as n patterns
// m_j = sum_i S[j][i] x_i, each lighting the (n + 1) / 2 offsets its row of the S-matrix names.
// The single-offset images come back per camera pixel from the closed-form inverse
//   S^-1 = 2 / (n + 1) (2 S^T - J)        (J: all ones)
// so x_i = 2 / (n + 1) sum_j (2 S[j][i] - 1) m_j. For measurements of equal, independent noise
// sigma^2 each recovered image has variance 4 n sigma^2 / (n + 1)^2: the noise of one single
// capture divided by the multiplex gain (n + 1) / (2 sqrt(n)). That gain holds where read noise
// dominates; photon noise grows with the (n + 1) / 2 lit offsets and eats it (the issue's
// honest question, docs/multiplex.md).
//
// The S-matrix is Sylvester's: S[j][i] = 1 when popcount((j + 1) & (i + 1)) is odd, i.e. the
// Sylvester Hadamard matrix of order n + 1 without its first row and column, with +1 -> 0 and
// -1 -> 1. It is symmetric; each row and column holds (n + 1) / 2 ones, and any two rows share
// (n + 1) / 4 of them.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "io/exr.h"

namespace tl::acquire {

// Whether n is a size of a Sylvester S-matrix: 2^k - 1, k >= 1 (1, 3, 7, 15, 31, 63, ...).
bool is_s_matrix_size(int n);

// The n x n S-matrix, row-major: S[j * n + i] is 1 when pattern j lights offset i. Throws
// tl::UsageError when !is_s_matrix_size(n).
std::vector<std::uint8_t> s_matrix(int n);

// How `offsets` single-offset patterns are split into independent groups of S-matrix codes no
// larger than `n`: as many groups of n as fit, the rest by the largest sizes 2^k - 1 that fit
// (down to 1, a group of one offset shown alone). Sizes in order; they add up to `offsets`.
// Throws tl::UsageError when !is_s_matrix_size(n) or offsets < 0.
std::vector<int> group_sizes(int offsets, int n);

// The single-offset values of one group: out[i][p] = 2 / (n + 1) sum_j (2 S[j][i] - 1)
// measured[j][p] for p < count. `measured` and `out` hold n spans of at least `count` floats
// each (out must not alias measured). Accumulates in double.
void demultiplex(int n, std::span<const float* const> measured, std::span<float* const> out,
                 std::size_t count);

// The variance of each recovered value from the measurements' variances, as demultiplex()
// combines them: var(x_i)[p] = (2 / (n + 1))^2 sum_j var(m_j)[p] (the same for every i, since
// every coefficient is +-2 / (n + 1)). Writes `count` floats to `out`.
void demultiplex_variance(int n, std::span<const float* const> variance, float* out,
                          std::size_t count);

// One group's captures demultiplexed image by image (the same size and channels; linear and
// black-subtracted, as hdr-merge writes them without its black rule's zeroing).
struct DemuxResult {
  std::vector<exr::Image> offsets;  // n images in code column order, the first capture's attributes
  exr::Image variance;              // each recovered value's variance (with a noise image)
  std::size_t values = 0;           // pixel values recovered (pixels x channels x n)
  std::size_t negative = 0;         // recovered values below -z sigma: light cannot be negative,
                                    // so the captures disagree there (saturation, drift, motion)
};

// `noise` (optional, nullptr: none): the variance of one capture's value per pixel and channel
// (e.g. calib/black.h5's, the noise floor), the same for every capture; with it, values below
// -z sqrt(variance) are counted in `negative`. Throws tl::Error naming `what` when the group
// has not n captures or they (or the noise image) differ in size or channels.
DemuxResult demultiplex_images(int n, const std::vector<exr::Image>& captures,
                               const exr::Image* noise, double z, const std::string& what);

// The multiplex gain in noise of a group of n under equal, independent measurement noise:
// sigma(single capture) / sigma(recovered) = (n + 1) / (2 sqrt(n)).
double multiplex_gain(int n);

}  // namespace tl::acquire
