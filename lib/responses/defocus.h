#pragma once
// The projector's defocus on the light's way in, and undoing it.
//
// A defocused projector lights its pixel p and, less, p's neighbours: the light entering the
// sample at q is w(q - p) (camera/psf.h: defocus_taps, separable, summing to 1). The sample
// is linear in its light, so the radiance leaving through o under the pattern that lights p is
//   E(p, o) = sum_e w(e) Rd(p + e, o)
// and extract-responses, which undoes the camera's blur on the way out, measures E, not Rd.
// On a white cover Rd is a diagonal and the defocus looks like the camera's own blur (which is
// how psf-fit estimates it from the dots); on a translucent sample it is not: the light that
// enters beside p is carried by another point's response, so it can be undone only across
// points. In the responses' layout R'(p, d) = Rd(p, p + d):
//   E'(p, d) = sum_e w(e) R'(p + e, d - e)
// which, per axis, couples only the points of a line o = p + d fixed (in x: one grid row, fixed
// dy and channel; in y: one grid column, fixed dx). Along such a line the points p that see o
// within their window (at most K) form a banded Toeplitz system u -> A u; each line is solved
// as u = (A^T A + lambda I)^-1 A^T e, with the matrices precomputed per line length. The two
// axes commute, so undoing both is two passes of these small solves. At the ends of a line
// the taps reach values that are not on it; they are estimated and moved to the right-hand
// side, first from the measured values and then, once more, from the corrected ones:
//  - beyond the window (exits farther than K/2 from their point): the tail, extrapolated
//    geometrically with the end point's own fall-off at the window's edge;
//  - beyond the grid, or at a point not measured: light that entered where no response was
//    measured. With BeyondGrid::kSample it is carried by that point's response, taken equal
//    to its nearest measured neighbour's at the same offset (responses vary slowly from point
//    to point, while along a line they change from the peak to the tail); with kNothing the
//    light past the grid's edge is lost (the virtual rig's sample ends at its ROI).
// The taps' spectrum (min over frequencies of their Fourier transform, squared for two axes)
// says how well posed it is: 0.32 at a defocus of 0.3 projector pixels, 0.06 at 0.6. On an
// analytic material (defocus_test.cpp) lambda = 1e-4 leaves 0.2% at 0.3 and 0.3% at 0.6
// (1e-3: 0.3% and 0.9%); at a defocus near a pixel the spectrum nearly vanishes and lambda
// keeps the noise from being amplified (the finest detail is then lost).
//
// Written by hand: the system is a few lines of banded algebra per exit position, applied
// millions of times; Eigen does the per-length matrices.
//
// Memory: B output rows need the rows around them that their lines reach (2 (K / 2) plus the
// taps' half-width), one buffer of them (each line is corrected in a thread's scratch); B is
// what `memory_budget` allows (all rows when it allows). The result does not depend on B.

#include <cstddef>
#include <span>
#include <vector>

#include "responses/responses.h"
#include "util/progress.h"

namespace tl::responses {

// What the light a defocused projector spreads past the grid's edge lands on.
enum class BeyondGrid {
  kSample,   // the sample goes on past the ROI: that light is carried by responses estimated
             // from the nearest measured point's
  kNothing,  // the sample ends at the ROI's edge (or a black surround): that light is lost
};

struct DefocusOptions {
  double defocus_px = 0;     // the projector's defocus, sigma in projector pixels (psf-fit)
  BeyondGrid beyond_grid = BeyondGrid::kSample;
  double tikhonov = 1e-4;    // lambda (the taps sum to 1)
  std::size_t memory_budget = std::size_t(512) << 20;  // bytes of rows in flight
  // False with a message for a defocus outside [0, 5], a negative or non-finite lambda.
  bool IsValid(std::string* error) const;
};

struct DefocusStats {
  double spectrum_min = 1;  // min over frequencies of the 2-D taps' transform (1: sharp)
  int blocks = 0;           // row blocks of the y pass
  // Rows read and corrected per output row: 1 when one block holds every row; a block also
  // reads and corrects the rows its lines reach on either side (2 (K / 2) plus the taps'
  // half-width), so a budget that leaves blocks of a few rows multiplies the work (paper
  // scale, 128 rows of 2.3 MB at K = 39: 512 MB gives 1-row blocks, 81 rows each, and 8 min
  // against 19 s in one block).
  double rows_per_output_row = 1;
  long clipped = 0;         // values below zero (noise) set to zero
};

// The taps' spectrum: min over frequencies of sum_k t_k cos(k w), squared (two axes).
double defocus_spectrum_min(double defocus_px);

// Undoes the defocus on every response of `in`, into `out` (same Info; rows written in order).
// defocus 0 copies. Throws what the reader throws and tl::Cancelled from `progress`.
DefocusStats undo_input_defocus(const Reader& in, Writer& out, const DefocusOptions& opt,
                                const Progress& progress = {});

// The memory_budget with which undo_input_defocus corrects every row of `info` in one block.
std::size_t defocus_one_block_bytes(const Info& info);

}  // namespace tl::responses
