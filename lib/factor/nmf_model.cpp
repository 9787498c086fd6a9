#include "factor/nmf_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "io/h5.h"
#include "util/error.h"

namespace tl::factor {
namespace {

bool all_finite_non_negative(const std::vector<float>& v) {
  return std::ranges::all_of(v, [](float x) { return std::isfinite(x) && x >= 0; });
}

class NmfModel final : public Model {
 public:
  explicit NmfModel(NmfModelData m) : m_(std::move(m)) {}
  std::string method() const override { return m_.term_kernels() ? "knmf" : "nmf"; }
  const responses::Info& info() const override { return m_.info; }
  std::size_t factored_bytes() const override { return m_.factored_bytes(); }

  void response(int x, int y, std::span<float> out) const override {
    const responses::Info& in = m_.info;
    const int K = in.kernel_size, r = K / 2, W = in.width, T = m_.terms;
    if (x < 0 || x >= W || y < 0 || y >= in.height || out.size() != in.window() * 3)
      throw Error("internal: nmf model response (" + std::to_string(x) + ", " + std::to_string(y) +
                  ") outside the grid or into a buffer of the wrong size");
    std::ranges::fill(out, 0.0f);
    const std::int32_t label = m_.labels[std::size_t(y) * W + x];
    if (label < 0) return;
    const std::size_t n = m_.points(), i = std::size_t(y) * W + x;
    const float* g = m_.kernels.data() + std::size_t(label) * in.window() * 3;
    const int x0 = std::max(0, x - r), x1 = std::min(W - 1, x + r);
    std::vector<float> row(K);
    const std::size_t kk = in.window();
    for (int c = 0; c < 3; ++c) {
      const float* f = m_.F.data() + (c * n + i) * T;
      const float* h = m_.H.data() + std::size_t(c) * T * n;
      for (int yo = std::max(0, y - r); yo <= std::min(in.height - 1, y + r); ++yo) {
        // Contiguous exit points of one window row, term by term: vectorises.
        std::fill(row.begin(), row.end(), 0.0f);
        for (int t = 0; t < T; ++t) {
          const float* ht = h + std::size_t(t) * n + std::size_t(yo) * W;
          if (!m_.term_kernels()) {
            for (int xo = x0; xo <= x1; ++xo) row[xo - x0] += f[t] * ht[xo];
            continue;
          }
          // The term's kernel along this window row, at dx = xo - x.
          const float* v = m_.V.data() + (std::size_t(c) * T + t) * kk +
                           std::size_t(yo - y + r) * K + (x0 - x + r);
          for (int xo = x0; xo <= x1; ++xo) row[xo - x0] += f[t] * ht[xo] * v[xo - x0];
        }
        for (int xo = x0; xo <= x1; ++xo) {
          const std::size_t k = responses::window_index(K, xo - x, yo - y, c);
          out[k] = row[xo - x0] * g[k];
        }
      }
    }
  }

 private:
  NmfModelData m_;
};

}  // namespace

std::size_t NmfModelData::factored_bytes() const {
  return (F.size() + H.size() + V.size() + kernels.size()) * sizeof(float);
}

bool NmfModelData::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (std::string why; !info.IsValid(&why)) return fail(why);
  if (terms < 1) return fail("a model needs at least one term");
  if (clusters < 1) return fail("a model needs at least one cluster");
  const std::size_t n = points(), nt = 3 * n * std::size_t(terms);
  if (F.size() != nt || H.size() != nt)
    return fail("F and H must hold 3 x " + std::to_string(n) + " x " + std::to_string(terms) +
                " values");
  if (labels.size() != n) return fail("labels must hold one value per grid point");
  if (kernels.size() != std::size_t(clusters) * info.window() * 3)
    return fail("kernels must hold " + std::to_string(clusters) + " x K x K x 3 values");
  for (std::int32_t l : labels)
    if (l < -1 || l >= clusters)
      return fail("label " + std::to_string(l) + " is outside -1.." + std::to_string(clusters - 1));
  if (!all_finite_non_negative(F) || !all_finite_non_negative(H))
    return fail("F and H must be finite and non-negative");
  if (term_kernels()) {
    if (V.size() != 3 * std::size_t(terms) * info.window())
      return fail("V must hold 3 x " + std::to_string(terms) + " x K x K values");
    if (!all_finite_non_negative(V)) return fail("V must be finite and non-negative");
  }
  if (!std::ranges::all_of(kernels, [](float g) { return std::isfinite(g) && g > 0; }))
    return fail("kernels must be finite and positive");
  if (error_history.empty()) return fail("the error history is empty (no iteration ran)");
  return true;
}

io::CommitResult write_nmf_model(const std::filesystem::path& path, const NmfModelData& m) {
  if (std::string why; !m.IsValid(&why))
    throw Error("cannot write " + quote(path.string()) + ": " + why);
  const responses::Info& in = m.info;
  io::AtomicFile out(path);
  {
    h5::File f = h5::File::create(out.temp_path(), out.destination());
    f.set("schema", m.schema());
    f.set("terms", m.terms);
    f.set("clusters", m.clusters);
    f.set("eps", m.eps);
    // A decimal string holds every 64-bit seed exactly (HDF5 attributes here are signed).
    f.set("seed", std::to_string(m.seed));
    f.set("iterations", m.iterations());
    f.set("tolerance", m.tolerance);
    f.set("kernel_mode", m.kernel_mode);
    responses::write_info(f, in);
    const std::size_t n = m.points(), t = m.terms, k = in.kernel_size;
    auto F = f.create_dataset("/F", h5::DType::kFloat32, {3, n, t});
    F.write_all<float>(m.F);
    F.set("layout", "[rgb][y * W + x][term]");
    auto H = f.create_dataset("/H", h5::DType::kFloat32, {3, t, n});
    H.write_all<float>(m.H);
    H.set("layout", "[rgb][term][y * W + x of the exit point]");
    auto labels = f.create_dataset("/labels", h5::DType::kInt32,
                                   {std::size_t(in.height), std::size_t(in.width)});
    labels.write_all<std::int32_t>(m.labels);
    auto kernels =
        f.create_dataset("/kernels", h5::DType::kFloat32, {std::size_t(m.clusters), k, k, 3});
    kernels.write_all<float>(m.kernels);
    kernels.set("layout", "[cluster][dy + K/2][dx + K/2][rgb]");
    if (m.term_kernels()) {
      auto V = f.create_dataset("/V", h5::DType::kFloat32, {3, t, k, k});
      V.write_all<float>(m.V);
      V.set("layout", "[rgb][term][dy + K/2][dx + K/2]");
    }
    std::vector<double> history;
    for (const auto& e : m.error_history) history.insert(history.end(), e.begin(), e.end());
    auto err = f.create_dataset("/error_history", h5::DType::kFloat64, {m.error_history.size(), 3});
    err.write_all<double>(history);
    err.set("meaning", "weighted error ||(R - (F H) .* G) ./ sqrt(G)||^2 after each iteration");
    f.close();
  }
  return out.commit();
}

NmfModelData read_nmf_model(const std::filesystem::path& path) {
  const std::string name = quote(path.string());
  const std::string hint = "pass a model-nmf.h5 written by nmf (or a model-knmf.h5 by knmf)";
  const h5::File f = h5::File::open(path);
  const std::string schema = f.has("schema") ? f.get_string("schema") : "";
  if (schema != "model-nmf/1" && schema != "model-knmf/1")
    throw Error(name + " is not an nmf model (no schema attribute \"model-nmf/1\")", hint);
  NmfModelData m;
  m.info = responses::read_info(f, name, hint, /*white_balance_optional=*/true);
  const responses::Info& in = m.info;
  m.terms = f.get_int32("terms");
  m.clusters = f.get_int32("clusters");
  if (m.terms < 1 || m.clusters < 1)
    throw Error(name + ": terms and clusters must be at least 1", hint);
  m.eps = f.get_double("eps");
  m.kernel_mode = f.get_string("kernel_mode");
  m.tolerance = f.get_double("tolerance");
  const std::string seed = f.get_string("seed");
  try {
    std::size_t used = 0;
    m.seed = std::stoull(seed, &used);
    if (used != seed.size()) throw std::invalid_argument(seed);
  } catch (const std::exception&) {
    throw Error(name + ": attribute 'seed' is not a decimal number", hint);
  }
  const std::size_t n = m.points(), t = m.terms, k = in.kernel_size;
  const h5::Dataset F = f.dataset("/F"), H = f.dataset("/H");
  F.require(h5::DType::kFloat32, {3, n, t});
  H.require(h5::DType::kFloat32, {3, t, n});
  const h5::Dataset labels = f.dataset("/labels");
  labels.require(h5::DType::kInt32, {std::size_t(in.height), std::size_t(in.width)});
  const h5::Dataset kernels = f.dataset("/kernels");
  kernels.require(h5::DType::kFloat32, {std::size_t(m.clusters), k, k, 3});
  const h5::Dataset err = f.dataset("/error_history");
  err.require(h5::DType::kFloat64, {0, 3});
  m.F = F.read_all<float>();
  m.H = H.read_all<float>();
  m.labels = labels.read_all<std::int32_t>();
  m.kernels = kernels.read_all<float>();
  if (schema == "model-knmf/1") {
    const h5::Dataset V = f.dataset("/V");
    V.require(h5::DType::kFloat32, {3, t, k, k});
    m.V = V.read_all<float>();
  }
  const auto history = err.read_all<double>();
  for (std::size_t i = 0; i + 2 < history.size(); i += 3)
    m.error_history.push_back({history[i], history[i + 1], history[i + 2]});
  if (static_cast<std::int64_t>(m.error_history.size()) != f.get_int("iterations"))
    throw Error(name + ": attribute 'iterations' disagrees with /error_history", hint);
  if (std::string why; !m.IsValid(&why)) throw Error(name + ": " + why, hint);
  return m;
}

std::unique_ptr<Model> make_nmf_model(NmfModelData m) {
  if (std::string why; !m.IsValid(&why)) throw Error("internal: nmf model: " + why);
  return std::make_unique<NmfModel>(std::move(m));
}

std::unique_ptr<Model> load_nmf_model(const std::filesystem::path& path) {
  return make_nmf_model(read_nmf_model(path));
}

}  // namespace tl::factor
