#include "factor/cluster.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <numeric>
#include <opencv2/core.hpp>

#include "mpi/comm.h"
#include "mpi/slices.h"
#include "util/error.h"

namespace tl::factor {
namespace {

// Where radial_feature samples the window: for each radius the bilinear taps of every point on
// its circle. Built once per kernel size, shared by all responses.
class RadialSampler {
 public:
  explicit RadialSampler(int kernel_size) : k_(kernel_size), radii_(kernel_size / 2 + 1) {
    const int h = k_ / 2;
    start_.push_back(0);
    taps_.push_back({std::size_t(h * k_ + h) * 3, 0, 0, 1, 0, 0, 0});
    start_.push_back(taps_.size());
    for (int r = 1; r < radii_; ++r) {
      // At least every half pixel along the circle, so a narrow bright direction is not
      // missed between two samples.
      const int n = std::max(8, int(std::ceil(4 * std::numbers::pi * r)));
      for (int j = 0; j < n; ++j) {
        const double a = 2 * std::numbers::pi * j / n;
        const double px = std::clamp(h + r * std::cos(a), 0.0, double(k_ - 1));
        const double py = std::clamp(h + r * std::sin(a), 0.0, double(k_ - 1));
        const int x0 = std::min(int(px), k_ - 1), y0 = std::min(int(py), k_ - 1);
        const int x1 = std::min(x0 + 1, k_ - 1), y1 = std::min(y0 + 1, k_ - 1);
        const float fx = float(px - x0), fy = float(py - y0);
        Tap t;
        t.base = std::size_t(y0 * k_ + x0) * 3;
        t.dx = std::size_t(x1 - x0) * 3;
        t.dy = std::size_t(y1 - y0) * k_ * 3;
        t.w00 = (1 - fx) * (1 - fy);
        t.w10 = fx * (1 - fy);
        t.w01 = (1 - fx) * fy;
        t.w11 = fx * fy;
        taps_.push_back(t);
      }
      start_.push_back(taps_.size());
    }
  }

  void feature(const float* response, const FeatureOptions& opt, float* out) const {
    std::vector<double> f(std::size_t(3) * radii_);
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < radii_; ++r) {
        double best = 0;
        for (std::size_t i = start_[r]; i < start_[r + 1]; ++i) {
          const Tap& t = taps_[i];
          const float* p = response + t.base + c;
          const double v =
              t.w00 * p[0] + t.w10 * p[t.dx] + t.w01 * p[t.dy] + t.w11 * p[t.dx + t.dy];
          best = std::max(best, v);
        }
        f[c * radii_ + r] = best;
      }
    double scale[3] = {0, 0, 0};
    for (int c = 0; c < 3; ++c) {
      const double* fc = f.data() + c * radii_;
      switch (opt.normalise) {
        case Normalise::kPeak:
          scale[c] = (f[0] + f[radii_] + f[2 * radii_]) / 3;
          break;
        case Normalise::kSum:
          scale[c] = std::accumulate(f.begin(), f.end(), 0.0);
          break;
        case Normalise::kChannelPeak:
          scale[c] = fc[0];
          break;
        case Normalise::kChannelSum:
          scale[c] = std::accumulate(fc, fc + radii_, 0.0);
          break;
      }
    }
    for (int c = 0; c < 3; ++c)
      for (int r = 0; r < radii_; ++r) {
        double v = scale[c] > 0 ? f[c * radii_ + r] / scale[c] : 0.0;
        if (opt.log) v = std::log(std::max(v, opt.floor));
        out[c * radii_ + r] = static_cast<float>(v);
      }
  }

 private:
  struct Tap {
    std::size_t base, dx, dy;  // offsets of the four corners (floats) in the response
    float w00, w10, w01, w11;
  };
  int k_, radii_;
  std::vector<Tap> taps_;
  std::vector<std::size_t> start_;  // taps of radius r: [start_[r], start_[r + 1])
};

// Rows per block so that a block of responses stays near 32 MiB.
int block_rows(const responses::Info& info) {
  const std::size_t row_bytes = info.row_floats() * sizeof(float);
  return int(std::clamp<std::size_t>((std::size_t(32) << 20) / row_bytes, 1, info.height));
}

// Renumbers clusters by decreasing size (ties: by first point).
void renumber_by_size(KMeansResult& r, int clusters, int feature_size) {
  std::vector<std::int64_t> sizes(clusters, 0), first(clusters, -1);
  for (std::size_t i = 0; i < r.labels.size(); ++i) {
    const int l = r.labels[i];
    if (l < 0) continue;
    if (sizes[l]++ == 0) first[l] = std::int64_t(i);
  }
  std::vector<int> order(clusters);
  for (int c = 0; c < clusters; ++c) order[c] = c;
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    if (sizes[a] != sizes[b]) return sizes[a] > sizes[b];
    // Empty clusters (first == -1) last.
    if ((first[a] < 0) != (first[b] < 0)) return first[b] < 0;
    return first[a] < first[b];
  });
  std::vector<std::int32_t> new_id(clusters);
  for (int c = 0; c < clusters; ++c) new_id[order[c]] = c;
  for (auto& l : r.labels)
    if (l >= 0) l = new_id[l];
  r.sizes.assign(clusters, 0);
  for (int c = 0; c < clusters; ++c) r.sizes[c] = sizes[order[c]];
  std::vector<float> centres(r.centres.size());
  for (int c = 0; c < clusters; ++c)
    std::copy_n(r.centres.begin() + std::size_t(order[c]) * feature_size, feature_size,
                centres.begin() + std::size_t(c) * feature_size);
  r.centres = std::move(centres);
}

}  // namespace

namespace {
constexpr std::pair<Normalise, const char*> kNormaliseNames[] = {
    {Normalise::kSum, "sum"},
    {Normalise::kPeak, "peak"},
    {Normalise::kChannelSum, "channel-sum"},
    {Normalise::kChannelPeak, "channel-peak"}};
}  // namespace

std::string to_string(Normalise n) {
  for (const auto& [value, name] : kNormaliseNames)
    if (value == n) return name;
  return "?";
}

bool normalise_from_string(const std::string& name, Normalise* out) {
  for (const auto& [value, text] : kNormaliseNames)
    if (name == text) {
      *out = value;
      return true;
    }
  return false;
}

int radial_feature_size(int kernel_size) {
  return 3 * (kernel_size / 2 + 1);
}

void radial_feature(std::span<const float> response, int kernel_size, const FeatureOptions& opt,
                    std::span<float> out) {
  if (kernel_size < 1 || kernel_size % 2 == 0 ||
      response.size() != std::size_t(kernel_size) * kernel_size * 3 ||
      out.size() != std::size_t(radial_feature_size(kernel_size)))
    throw Error("internal: radial_feature called with mismatched sizes");
  RadialSampler(kernel_size).feature(response.data(), opt, out.data());
}

std::vector<float> radial_features(const responses::Reader& rd, const FeatureOptions& opt,
                                   const Progress& progress) {
  const responses::Info& info = rd.info();
  const RadialSampler sampler(info.kernel_size);
  const std::size_t f = radial_feature_size(info.kernel_size);
  const std::size_t per_point = info.window() * 3;
  std::vector<float> features(std::size_t(info.width) * info.height * f);
  const int block = block_rows(info);
  // Each process its slices of rows (mpi/slices.h); the root gathers them.
  const mpi::RowSlices slices(info.height);
  const int rows_mine = slices.rows_mine();
  int rows_done = 0;
  std::vector<float> buf;
  for (const int s : slices.mine())
    for (int y = slices.begin(s); y < slices.end(s); y += block) {
      const int n = std::min(block, slices.end(s) - y);
      buf.resize(info.row_floats() * n);
      rd.read_rows(y, n, buf);
      const long points = long(n) * info.width;
      float* dst = features.data() + std::size_t(y) * info.width * f;
#pragma omp parallel for schedule(static)
      for (long p = 0; p < points; ++p)
        sampler.feature(buf.data() + p * per_point, opt, dst + p * f);
      rows_done += n;
      report(progress, double(rows_done) / rows_mine, "features");
    }
  mpi::gather_rows(slices, features, std::size_t(info.width) * f);
  return features;
}

bool KMeansOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (clusters < 1)
    return fail("the number of clusters must be at least 1, got " + std::to_string(clusters));
  if (attempts < 1)
    return fail("k-means needs at least 1 attempt, got " + std::to_string(attempts));
  if (max_iterations < 1)
    return fail("k-means needs at least 1 iteration, got " + std::to_string(max_iterations));
  if (!(epsilon >= 0) || !std::isfinite(epsilon))
    return fail("the k-means tolerance must be a finite number >= 0");
  return true;
}

KMeansResult kmeans(std::span<const float> features, int feature_size,
                    std::span<const std::uint8_t> use, const KMeansOptions& opt) {
  if (std::string why; !opt.IsValid(&why))
    throw Error(why, "ask for at least one cluster, attempt and iteration");
  if (feature_size < 1 || features.size() % feature_size != 0)
    throw Error("internal: k-means features of the wrong size");
  const std::size_t n = features.size() / feature_size;
  if (!use.empty() && use.size() != n) throw Error("internal: k-means mask of the wrong size");
  std::vector<int> used;
  for (std::size_t i = 0; i < n; ++i)
    if (use.empty() || use[i]) used.push_back(int(i));
  if (used.size() < std::size_t(opt.clusters))
    throw Error("cannot make " + std::to_string(opt.clusters) + " clusters of " +
                    std::to_string(used.size()) + " measured points",
                "ask for at most " + std::to_string(used.size()) + " clusters");

  cv::Mat data(int(used.size()), feature_size, CV_32F);
  for (std::size_t i = 0; i < used.size(); ++i)
    std::copy_n(features.begin() + std::size_t(used[i]) * feature_size, feature_size,
                data.ptr<float>(int(i)));
  // k-means++ draws its seeds from the calling thread's cv::theRNG(); seeding it makes the
  // labels a function of opt.seed (the distance passes OpenCV runs in parallel are per point,
  // and its sums are serial, so the thread count does not change them). The caller's RNG
  // state is restored afterwards.
  cv::RNG& rng = cv::theRNG();
  const cv::RNG saved = rng;
  rng = cv::RNG(opt.seed);
  cv::Mat labels, centres;
  double compactness = 0;
  try {
    compactness = cv::kmeans(data, opt.clusters, labels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS,
                                              opt.max_iterations, opt.epsilon),
                             opt.attempts, cv::KMEANS_PP_CENTERS, centres);
  } catch (const cv::Exception& e) {
    rng = saved;
    throw Error(std::string("k-means failed: ") + e.what(), "please report it");
  }
  rng = saved;

  KMeansResult r;
  r.compactness = compactness;
  r.labels.assign(n, -1);
  for (std::size_t i = 0; i < used.size(); ++i) r.labels[used[i]] = labels.at<int>(int(i));
  r.centres.assign(centres.ptr<float>(0), centres.ptr<float>(0) + centres.total());
  renumber_by_size(r, opt.clusters, feature_size);
  return r;
}

bool ClusterOptions::IsValid(std::string* error) const {
  if (!kmeans.IsValid(error)) return false;
  if (kernel_mode != "mean" && kernel_mode != "max") {
    *error = "kernel mode " + quote(kernel_mode) + " is not 'mean' or 'max'";
    return false;
  }
  if (!(eps >= 0) || !std::isfinite(eps)) {
    *error = "the kernel floor eps must be a finite number >= 0";
    return false;
  }
  if (feature.log && !(feature.floor > 0)) {
    *error = "the feature floor must be positive when features are log-scaled";
    return false;
  }
  return true;
}

ClusterRun cluster_responses(const responses::Reader& rd, const ClusterOptions& opt,
                             const Progress& progress) {
  if (std::string why; !opt.IsValid(&why)) throw Error(why, "check the clustering options");
  const responses::Info& info = rd.info();
  const int f = radial_feature_size(info.kernel_size);
  ClusterRun run;
  Clusters& c = run.clusters;
  c.count = opt.kmeans.clusters;
  c.width = info.width;
  c.height = info.height;
  c.kernel_size = info.kernel_size;
  c.kernel_mode = opt.kernel_mode;
  c.eps = opt.eps;
  c.feature_size = f;
  c.features = radial_features(rd, opt.feature, scaled(progress, 0.0, 0.45));
  const std::vector<std::uint8_t> valid = rd.valid();
  report(progress, 0.45, "k-means");
  // k-means on the root (OpenCV's, over every point's feature), its labels to every process.
  KMeansResult km;
  if (mpi::root()) {
    try {
      km = kmeans(c.features, f, valid, opt.kmeans);
    } catch (const Error& e) {
      throw Error(quote(rd.path().string()) + ": " + e.what(), e.hint());
    }
  } else {
    km.labels.resize(c.points());
    c.features = {};
  }
  mpi::broadcast(km.labels);
  c.labels = std::move(km.labels);
  run.sizes = std::move(km.sizes);
  run.compactness = km.compactness;
  for (const std::uint8_t v : valid) run.unmeasured += v == 0;
  report(progress, 0.55, "kernels");
  c.kernels =
      cluster_kernels(rd, c.labels, c.count, c.kernel_mode, c.eps, scaled(progress, 0.55, 1.0));
  return run;
}

}  // namespace tl::factor
