#include "factor/clusters.h"

#include <algorithm>
#include <cmath>

#include "io/h5.h"
#include "io/h5_memory.h"
#include "mpi/comm.h"
#include "mpi/slices.h"
#include "util/error.h"

namespace tl::factor {
namespace {

constexpr const char* kSchema = "clusters/1";
constexpr std::size_t kBlockBytes = 8u << 20;  // responses read per block: nmf may stream

std::string grid_string(int w, int h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

}  // namespace

bool Clusters::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (count < 1) return fail("it needs at least one cluster, got " + std::to_string(count));
  if (width < 1 || height < 1) return fail("the grid " + grid_string(width, height) + " is empty");
  if (kernel_size < 1 || kernel_size % 2 == 0)
    return fail("kernel size must be odd and at least 1, got " + std::to_string(kernel_size));
  if (kernel_mode != "mean" && kernel_mode != "max")
    return fail("kernel mode " + quote(kernel_mode) + " is not 'mean' or 'max'");
  if (!(eps >= 0) || !std::isfinite(eps)) return fail("eps must be a finite number >= 0");
  if (feature_size < 1) return fail("feature vectors need at least one value");
  if (labels.size() != points())
    return fail("labels hold " + std::to_string(labels.size()) + " values for " +
                std::to_string(points()) + " points");
  if (kernels.size() != std::size_t(count) * kernel_floats())
    return fail("kernels hold " + std::to_string(kernels.size()) + " values, expected " +
                std::to_string(std::size_t(count) * kernel_floats()));
  if (features.size() != points() * feature_size)
    return fail("features hold " + std::to_string(features.size()) + " values, expected " +
                std::to_string(points() * feature_size));
  for (std::size_t i = 0; i < labels.size(); ++i)
    if (labels[i] < -1 || labels[i] >= count)
      return fail("label of point (" + std::to_string(i % width) + ", " +
                  std::to_string(i / width) + ") is " + std::to_string(labels[i]) +
                  ", outside -1.." + std::to_string(count - 1));
  for (std::size_t i = 0; i < kernels.size(); ++i)
    if (!std::isfinite(kernels[i]) || kernels[i] < 0)
      return fail("kernel of cluster " + std::to_string(i / kernel_floats()) +
                  " holds a negative or non-finite value");
  for (float f : features)
    if (!std::isfinite(f)) return fail("a feature value is not finite");
  return true;
}

io::CommitResult write_clusters(const std::filesystem::path& path, const Clusters& c) {
  if (std::string why; !c.IsValid(&why))
    throw Error("cannot write " + quote(path.string()) + ": " + why);
  io::AtomicFile out(path);
  {
    h5::File f = h5::File::create(out.temp_path(), out.destination());
    f.set("schema", kSchema);
    f.set("clusters", c.count);
    f.set("kernel_mode", c.kernel_mode);
    f.set("eps", c.eps);
    f.set("kernel_size", c.kernel_size);
    f.set("width", c.width);
    f.set("height", c.height);
    const std::size_t h = c.height, w = c.width, k = c.kernel_size;
    auto labels = f.create_dataset("/labels", h5::DType::kInt32, {h, w});
    labels.write_all<std::int32_t>(c.labels);
    labels.set("meaning", "cluster of each point; -1: no measured response");
    auto kernels =
        f.create_dataset("/kernels", h5::DType::kFloat32, {std::size_t(c.count), k, k, 3});
    kernels.write_all<float>(c.kernels);
    kernels.set("layout", "[cluster][dy + K/2][dx + K/2][rgb]");
    auto features =
        f.create_dataset("/features", h5::DType::kFloat32, {h, w, std::size_t(c.feature_size)});
    features.write_all<float>(c.features);
    f.close();
  }
  return out.commit();
}

Clusters read_clusters(const std::filesystem::path& path) {
  const std::string name = quote(path.string());
  const std::string hint = "pass a clusters.h5 written by cluster";
  std::error_code ec;
  if (!h5::MemoryImage::find(path) && !std::filesystem::exists(path, ec))
    throw Error("clusters file " + name + " does not exist", hint);
  const h5::File f = h5::File::open(path);
  if (!f.has("schema") || f.get_string("schema") != kSchema)
    throw Error(name + " is not a clusters file (no schema attribute \"clusters/1\")", hint);
  Clusters c;
  c.count = f.get_int32("clusters");
  c.kernel_mode = f.get_string("kernel_mode");
  c.eps = f.get_double("eps");
  c.kernel_size = f.get_int32("kernel_size");
  c.width = f.get_int32("width");
  c.height = f.get_int32("height");
  if (c.count < 1 || c.width < 1 || c.height < 1 || c.kernel_size < 1 || c.kernel_size % 2 == 0)
    throw Error(name + ": impossible sizes (clusters " + std::to_string(c.count) + ", grid " +
                    grid_string(c.width, c.height) + ", kernel " + std::to_string(c.kernel_size) +
                    ")",
                hint);
  const std::size_t h = c.height, w = c.width, k = c.kernel_size;
  const h5::Dataset labels = f.dataset("/labels");
  labels.require(h5::DType::kInt32, {h, w});
  const h5::Dataset kernels = f.dataset("/kernels");
  kernels.require(h5::DType::kFloat32, {std::size_t(c.count), k, k, 3});
  const h5::Dataset features = f.dataset("/features");
  features.require(h5::DType::kFloat32, {h, w, 0});
  c.feature_size = static_cast<int>(features.shape()[2]);
  c.labels = labels.read_all<std::int32_t>();
  c.kernels = kernels.read_all<float>();
  c.features = features.read_all<float>();
  if (std::string why; !c.IsValid(&why)) throw Error(name + ": " + why, hint);
  return c;
}

void floor_kernels(std::span<float> kernels, int count, int kernel_size, double eps) {
  const std::size_t win = std::size_t(kernel_size) * kernel_size;
  for (int cl = 0; cl < count; ++cl) {
    float* g = kernels.data() + std::size_t(cl) * win * 3;
    for (int ch = 0; ch < 3; ++ch) {
      float peak = 0;
      for (std::size_t k = 0; k < win; ++k) peak = std::max(peak, g[k * 3 + ch]);
      // A flat 1 keeps W = 1/sqrt(G) finite where there is nothing to fit.
      const float floor = peak > 0 ? static_cast<float>(eps * peak) : 1.0f;
      for (std::size_t k = 0; k < win; ++k) g[k * 3 + ch] = std::max(g[k * 3 + ch], floor);
    }
  }
}

std::vector<float> cluster_kernels(const responses::Reader& r,
                                   const std::vector<std::int32_t>& labels, int count,
                                   const std::string& mode, double eps, const Progress& progress) {
  const responses::Info& info = r.info();
  const std::string name = quote(r.path().string());
  if (count < 1) throw Error("cluster kernels: at least one cluster is needed");
  if (mode != "mean" && mode != "max")
    throw Error("kernel mode " + quote(mode) + " is not 'mean' or 'max'");
  if (!(eps >= 0) || !std::isfinite(eps)) throw Error("kernel floor eps must be >= 0");
  const std::size_t n = std::size_t(info.width) * info.height;
  if (labels.size() != n)
    throw Error("cluster kernels: " + std::to_string(labels.size()) + " labels for the " +
                    std::to_string(n) + " points of " + name,
                "the clusters were made for another grid; re-run cluster on these responses");
  for (std::int32_t l : labels)
    if (l < -1 || l >= count)
      throw Error("cluster kernels: label " + std::to_string(l) + " outside -1.." +
                  std::to_string(count - 1));

  const int K = info.kernel_size, half = K / 2, W = info.width;
  const std::size_t win = info.window(), per_point = win * 3;
  const bool use_max = mode == "max";
  const std::vector<std::uint8_t> valid = r.valid();

  // Per cluster and offset: the sum of the members' values, their maximum, and their count,
  // side by side in doubles ([sum: count x per_point][peak: count x per_point][members: count x
  // win]; counts and float maxima are exact in doubles), summed slice by slice among the
  // processes (mpi/slices.h) so that the sums do not depend on their number.
  const std::size_t values = std::size_t(count) * per_point, counts = std::size_t(count) * win;
  const int rows = static_cast<int>(
      std::clamp<std::size_t>(kBlockBytes / (info.row_floats() * sizeof(float)), 1, info.height));
  std::vector<float> block(std::size_t(rows) * info.row_floats());
  const mpi::RowSlices slices(info.height);
  int rows_done = 0;
  const int rows_mine = slices.rows_mine();
  std::vector<double> acc;
  auto add_slice = [&](int s, std::span<double> part) {
    double* sum = part.data();
    double* peak = sum + values;
    double* members = peak + values;
    for (int y0 = slices.begin(s); y0 < slices.end(s); y0 += rows) {
      const int nrows = std::min(rows, slices.end(s) - y0);
      r.read_rows(y0, nrows,
                  std::span<float>(block.data(), std::size_t(nrows) * info.row_floats()));
      // Each thread owns window offsets and walks the points in order, so every sum is formed
      // in the same order whatever the thread count.
#pragma omp parallel for schedule(static)
      for (int k = 0; k < static_cast<int>(win); ++k) {
        const int dy = k / K - half, dx = k % K - half;
        for (int y = y0; y < y0 + nrows; ++y) {
          if (y + dy < 0 || y + dy >= info.height) continue;
          for (int x = std::max(0, -dx); x < std::min(W, W - dx); ++x) {
            const std::size_t p = std::size_t(y) * W + x;
            const std::int32_t l = labels[p];
            if (l < 0 || !valid[p]) continue;
            const float* v = block.data() + (std::size_t(y - y0) * W + x) * per_point + k * 3;
            const std::size_t at = std::size_t(l) * per_point + k * 3;
            for (int c = 0; c < 3; ++c) {
              sum[at + c] += v[c];
              peak[at + c] = std::max(peak[at + c], double(v[c]));
            }
            members[std::size_t(l) * win + k] += 1;
          }
        }
      }
      rows_done += nrows;
      report(progress, double(rows_done) / rows_mine, "cluster kernels");
    }
  };
  auto combine = [&](std::span<double> into, std::span<const double> part) {
    for (std::size_t k = 0; k < values; ++k) into[k] += part[k];
    for (std::size_t k = values; k < 2 * values; ++k) into[k] = std::max(into[k], part[k]);
    for (std::size_t k = 2 * values; k < 2 * values + counts; ++k) into[k] += part[k];
  };
  const int last = mpi::ordered_sum(slices, acc, 2 * values + counts, add_slice, combine);
  acc.resize(2 * values + counts);
  mpi::broadcast(acc, last);

  std::vector<float> g(values, 0.0f);
  const double *sum = acc.data(), *peak = sum + values, *members = peak + values;
  for (int l = 0; l < count; ++l)
    for (std::size_t k = 0; k < win; ++k) {
      const double m = members[std::size_t(l) * win + k];
      for (int c = 0; c < 3; ++c) {
        const std::size_t at = std::size_t(l) * per_point + k * 3 + c;
        g[at] = m == 0 ? 0.0f : use_max ? float(peak[at]) : static_cast<float>(sum[at] / m);
      }
    }
  floor_kernels(g, count, K, eps);
  return g;
}

}  // namespace tl::factor
