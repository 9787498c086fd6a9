#pragma once
// Clustering the responses into basis materials (Peers et al. 2006, section 5.4).
//
// One homogeneous kernel g(d) cannot be divided out of a sample made of several materials
// (a checkerboard of two marbles), so the responses are first grouped by how light falls off
// in them, and every group gets its own kernel. The feature of a response is its radial
// fall-off
//   f_x(r) = max over angle a of Rd(x, polar(x; a, r)),   r = 0 .. K/2, per colour channel,
// the maximum over angles making it blind to a vein or crack on one side of the point, then
// normalised so that albedo (a scale of the whole response) does not matter: only the shape of
// the fall-off, which is what the scattering coefficients decide, separates the clusters.
// k-means (OpenCV, k-means++ seeding, several attempts) groups the features into the number of
// clusters the user asks for: one per basis material.

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "factor/clusters.h"
#include "responses/responses.h"
#include "util/progress.h"

namespace tl::factor {

// ---- Radial fall-off features ----

// How a fall-off profile is made independent of the response's albedo. Measured on the
// ground truth of checker4 (adjusted Rand index of 2 clusters against the material map, at
// 32x32 / K=15 (the small preset), 64x64 / K=19, 64x64 / K=21 at 0.2 mm and 128x128 / K=39
// (the paper preset)): kSum and kPeak, linear, 1.0 at all four; per-channel linear 0.01 -
// 0.19 (kChannelSum reaches 1.0 at 128x128 only); log-scaled 0.06 - 0.56 at two or more of
// the four sizes whatever the scale. Why: the maximum over angles looks across a boundary into
// the more translucent neighbour, whose light dominates the tail of the profile (in red, about
// 150x more than the green marble's own at 4 mm), so the tail describes the neighbourhood, not
// the point. Linear profiles put the weight where the energy is, near the centre; the log
// gives the contaminated tail as much weight as the centre. And within a few mm two
// materials' fall-off shapes differ little (the dipole's 1/r^3 dominates near the centre),
// while the relative strength of the colour channels differs a lot, so one scale for all
// three channels (removing a grey albedo, keeping the colour) separates materials that
// per-channel scales cannot. kSum rather than kPeak: far better on onyx-lines (32x32: 1.0
// against 0.31) and checker8 (64x64 / K=21: 1.0 against 0.19), and it does not rest on the
// one centre pixel that sub-pixel calibration error moves off the peak. The per-channel ones
// remain for samples whose albedo varies in colour within one material.
enum class Normalise {
  kSum,          // every channel by the sum over channels and radii of f (the default)
  kPeak,         // every channel by the mean over channels of f(0)
  kChannelSum,   // each channel by its own sum over radii: the shape of the fall-off only
  kChannelPeak,  // each channel by its own f(0)
};

// "sum", "peak", "channel-sum", "channel-peak" (the names options and manifests use).
std::string to_string(Normalise n);
// The Normalise of a name; false when there is none.
bool normalise_from_string(const std::string& name, Normalise* out);

struct FeatureOptions {
  Normalise normalise = Normalise::kSum;
  // ln of the normalised profile (off by default, see Normalise): in log space every radius
  // weighs by how fast light decays there rather than by how much of it there is.
  bool log = false;
  // With the log, normalised values below this are raised to it first (an all-zero tail, or
  // an unmeasured response, would otherwise give -inf).
  double floor = 1e-6;
};

// Features per response: 3 * (K/2 + 1), laid out [channel][radius].
int radial_feature_size(int kernel_size);

// The feature of one response ([K][K][3], the layout of responses.h5) into `out`
// (radial_feature_size(K) floats). Samples the window bilinearly on circles of radius r
// around its centre, at least every half pixel along the circle.
void radial_feature(std::span<const float> response, int kernel_size, const FeatureOptions& opt,
                    std::span<float> out);

// Features of every response of the file, [H][W][F], read in row blocks (memory: the features
// and one block). Throws tl::Error for bad data (NaN, Inf, negative values) or a damaged file.
// Collective (tl::mpi): each process computes its slices of rows (mpi/slices.h) and the root
// gathers them; elsewhere only the process's own rows are filled.
std::vector<float> radial_features(const responses::Reader& rd, const FeatureOptions& opt,
                                   const Progress& progress = {});

// ---- k-means ----

struct KMeansOptions {
  int clusters = 2;          // C, one per basis material
  int attempts = 5;          // runs from different k-means++ seeds; the most compact wins
  int max_iterations = 100;  // per attempt
  double epsilon = 1e-6;     // stop an attempt when no centre moves more than this
  std::uint64_t seed = 1;    // seeds OpenCV's RNG: the same seed gives the same labels

  // False with a message when a value is out of range (C < 1, attempts < 1, ...).
  bool IsValid(std::string* error) const;
};

struct KMeansResult {
  // [N]: the cluster of each point, or -1 for a point left out. Clusters are numbered by
  // decreasing size (ties: by their first point), so the numbering does not depend on which
  // attempt found them.
  std::vector<std::int32_t> labels;
  std::vector<float> centres;       // [C][F], in the numbering of `labels`
  std::vector<std::int64_t> sizes;  // [C] points per cluster
  double compactness = 0;           // sum of squared distances of points to their centres
};

// Clusters the rows of `features` ([N][F]) whose `use` flag is set (all when `use` is empty);
// the others get label -1. Deterministic for a given seed whatever the number of threads.
// Throws tl::Error when there are fewer used points than clusters or `opt` is not valid.
KMeansResult kmeans(std::span<const float> features, int feature_size,
                    std::span<const std::uint8_t> use, const KMeansOptions& opt);

// ---- The whole step: responses -> clusters.h5 contents ----

struct ClusterOptions {
  FeatureOptions feature;
  KMeansOptions kmeans;
  std::string kernel_mode = "mean";  // "mean" or "max" of the members' responses
  // Floor of g_c relative to its per-channel maximum. 1e-4 keeps the weights W = 1/sqrt(G)
  // of the factorisation within a factor of 100 of their value at the peak; 1e-3 (a factor of
  // about 32) cost nmf 1.1 to 2.5 times its error on every catalogue material
  // (bench/nmf-convergence.sh, docs/nmf.md).
  double eps = 1e-4;

  bool IsValid(std::string* error) const;
};

struct ClusterRun {
  Clusters clusters;                // what clusters.h5 holds
  std::vector<std::int64_t> sizes;  // [C] points per cluster
  double compactness = 0;           // k-means' sum of squared feature distances
  std::int64_t unmeasured = 0;      // points without a valid response (label -1)
};

// Features of every response, k-means over the valid ones, then each cluster's kernel g_c
// (factor/clusters.h, cluster_kernels). Reads the responses twice, in row blocks.
// Throws tl::Error for invalid options, fewer valid points than clusters, bad data (NaN, Inf,
// negative values) or a damaged file; tl::Cancelled when `progress` asks to stop.
// Collective (tl::mpi): the processes share the features and the kernels by slices of rows,
// k-means runs on the root and its labels go to every process; the root's result is the
// run, the others' lack the features, sizes and compactness. The same bytes for any number
// of processes.
ClusterRun cluster_responses(const responses::Reader& rd, const ClusterOptions& opt,
                             const Progress& progress = {});

}  // namespace tl::factor
