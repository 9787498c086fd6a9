#include "factor/svdga_model.h"

#include <algorithm>
#include <cmath>

#include "io/h5.h"
#include "util/error.h"

namespace tl::factor {
namespace {

constexpr const char* kSchema = "model-svdga/1";

bool all_finite(const auto& v) {
  return std::ranges::all_of(v, [](auto x) { return std::isfinite(x); });
}

class SvdGaModel final : public Model {
 public:
  explicit SvdGaModel(SvdGaModelData m) : m_(std::move(m)) {
    for (int c = 0; c < 3; ++c) coef_[c] = m_.transform.coefficients(c, m_.info.kernel_size);
  }
  std::string method() const override { return "svd-ga"; }
  const responses::Info& info() const override { return m_.info; }
  std::size_t factored_bytes() const override { return m_.factored_bytes(); }

  void response(int x, int y, std::span<float> out) const override {
    const responses::Info& in = m_.info;
    const int K = in.kernel_size, r = K / 2, W = in.width, T = m_.terms;
    const std::size_t n = m_.points(), k2 = in.window(), i = std::size_t(y) * W + x;
    if (x < 0 || x >= W || y < 0 || y >= in.height || out.size() != k2 * 3)
      throw Error("internal: svd-ga model response (" + std::to_string(x) + ", " +
                  std::to_string(y) + ") outside the grid or into a buffer of the wrong size");
    std::ranges::fill(out, 0.0f);
    if (!m_.valid[i]) return;
    std::vector<float> row(k2);
    for (int c = 0; c < 3; ++c) {
      std::ranges::fill(row, 0.0f);
      for (int j = 0; j < T; ++j) {
        const float a = float(m_.s[c * T + j]) * m_.f[(std::size_t(c) * T + j) * n + i];
        const float* v = m_.v.data() + (std::size_t(c) * T + j) * k2;
        for (std::size_t d = 0; d < k2; ++d) row[d] += a * v[d];
      }
      inverse_row(coef_[c], row);
      for (int dy = -r; dy <= r; ++dy)
        for (int dx = -r; dx <= r; ++dx)
          if (in_support(in, x, y, dx, dy))
            out[responses::window_index(K, dx, dy, c)] = row[(dy + r) * K + dx + r];
    }
  }

 private:
  SvdGaModelData m_;
  std::array<Transform::Coefficients, 3> coef_;
};

}  // namespace

std::size_t SvdGaModelData::factored_bytes() const {
  return (f.size() + s.size() + v.size()) * sizeof(float);
}

bool SvdGaModelData::IsValid(std::string* error) const {
  auto fail = [error](std::string msg) {
    *error = std::move(msg);
    return false;
  };
  if (std::string why; !info.IsValid(&why)) return fail(why);
  if (terms < 1) return fail("a model needs at least one term");
  if (std::size_t(terms) > info.window())
    return fail("terms (" + std::to_string(terms) + ") exceed the K*K = " +
                std::to_string(info.window()) + " offsets of a response");
  if (std::string why; !transform.IsValid(&why)) return fail(why);
  const std::size_t t = 3 * std::size_t(terms);
  if (f.size() != t * points()) return fail("f must hold 3 x terms x W*H values");
  if (s.size() != t) return fail("s must hold 3 x terms values");
  if (v.size() != t * info.window()) return fail("v must hold 3 x terms x K*K values");
  if (valid.size() != points()) return fail("valid must hold one value per grid point");
  if (!all_finite(f) || !all_finite(s) || !all_finite(v)) return fail("f, s and v must be finite");
  return true;
}

io::CommitResult write_svdga_model(const std::filesystem::path& path, const SvdGaModelData& m) {
  if (std::string why; !m.IsValid(&why))
    throw Error("cannot write " + quote(path.string()) + ": " + why);
  const responses::Info& in = m.info;
  io::AtomicFile out(path);
  {
    h5::File file = h5::File::create(out.temp_path(), out.destination());
    file.set("schema", kSchema);
    file.set("terms", m.terms);
    file.set("transform_id", m.transform.id);
    file.set("channel_max", std::vector<double>(m.transform.channel_max.begin(),
                                                m.transform.channel_max.end()));
    file.set("algorithm", m.algorithm);
    file.set("seed", std::to_string(m.seed));  // decimal: every 64-bit seed exactly
    file.set("evaluations", m.evaluations);
    file.set("rmse", m.rmse);
    responses::write_info(file, in);
    const std::size_t t = m.terms, n = m.points(), k2 = in.window();
    auto f = file.create_dataset("/f", h5::DType::kFloat32, {3, t, n});
    f.write_all<float>(m.f);
    f.set("layout", "[rgb][term j][y * W + x]");
    auto s = file.create_dataset("/s", h5::DType::kFloat64, {3, t});
    s.write_all<double>(m.s);
    auto v = file.create_dataset("/v", h5::DType::kFloat32, {3, t, k2});
    v.write_all<float>(m.v);
    v.set("layout", "[rgb][term j][(dy + K/2) * K + dx + K/2]");
    auto valid = file.create_dataset("/valid", h5::DType::kUInt8,
                                     {std::size_t(in.height), std::size_t(in.width)});
    valid.write_all<std::uint8_t>(m.valid);
    // HDF5 has no empty datasets: ID0's empty chromosome and a run without a search (ID0) have
    // no attribute and no /history; readers take their absence as empty.
    if (!m.transform.genes.empty()) {
      file.set("chromosome", m.transform.genes);
      std::string names;
      for (const auto& g : Transform::gene_names(m.transform.id))
        names += (names.empty() ? "" : ",") + g;
      file.set("genes", names);
    }
    if (!m.history.empty()) {
      std::vector<double> h;
      for (const auto& e : m.history) h.insert(h.end(), e.begin(), e.end());
      auto history = file.create_dataset("/history", h5::DType::kFloat64, {m.history.size(), 2});
      history.write_all<double>(h);
      history.set("meaning", "best and mean fitness (RMSE) of each generation");
    }
    file.close();
  }
  return out.commit();
}

SvdGaModelData read_svdga_model(const std::filesystem::path& path) {
  const std::string name = quote(path.string());
  const std::string hint = "pass a model-svdga.h5 written by svd-ga";
  const h5::File file = h5::File::open(path);
  if (!file.has("schema") || file.get_string("schema") != kSchema)
    throw Error(name + " is not an svd-ga model (no schema attribute \"model-svdga/1\")", hint);
  SvdGaModelData m;
  m.info = responses::read_info(file, name, hint);
  const responses::Info& in = m.info;
  m.terms = file.get_int32("terms");
  if (m.terms < 1 || std::size_t(m.terms) > in.window())
    throw Error(name + ": attribute 'terms' must be 1..K*K", hint);
  m.transform.id = file.get_int32("transform_id");
  if (m.transform.id < 0 || m.transform.id > 3)
    throw Error(name + ": unknown transform ID " + std::to_string(m.transform.id), hint);
  const auto mx = file.get_doubles("channel_max");
  if (mx.size() != 3) throw Error(name + ": attribute 'channel_max' must hold 3 numbers", hint);
  for (int c = 0; c < 3; ++c) m.transform.channel_max[c] = mx[c];
  m.algorithm = file.get_string("algorithm");
  m.evaluations = file.get_int("evaluations");
  m.rmse = file.get_double("rmse");
  const std::string seed = file.get_string("seed");
  try {
    std::size_t used = 0;
    m.seed = std::stoull(seed, &used);
    if (used != seed.size()) throw std::invalid_argument(seed);
  } catch (const std::exception&) {
    throw Error(name + ": attribute 'seed' is not a decimal number", hint);
  }
  const std::size_t t = m.terms, n = m.points(), k2 = in.window();
  const std::size_t genes = Transform::gene_count(m.transform.id);
  const h5::Dataset f = file.dataset("/f"), s = file.dataset("/s"), v = file.dataset("/v");
  f.require(h5::DType::kFloat32, {3, t, n});
  s.require(h5::DType::kFloat64, {3, t});
  v.require(h5::DType::kFloat32, {3, t, k2});
  const h5::Dataset valid = file.dataset("/valid");
  valid.require(h5::DType::kUInt8, {std::size_t(in.height), std::size_t(in.width)});
  if (file.has("chromosome")) m.transform.genes = file.get_doubles("chromosome");
  if (m.transform.genes.size() != genes)
    throw Error(name + ": transform ID" + std::to_string(m.transform.id) + " takes " +
                    std::to_string(genes) + " genes, the file holds " +
                    std::to_string(m.transform.genes.size()),
                hint);
  if (file.has_dataset("/history")) {
    const h5::Dataset history = file.dataset("/history");
    history.require(h5::DType::kFloat64, {0, 2});
    const auto h = history.read_all<double>();
    for (std::size_t i = 0; i + 1 < h.size(); i += 2) m.history.push_back({h[i], h[i + 1]});
  }
  m.f = f.read_all<float>();
  m.s = s.read_all<double>();
  m.v = v.read_all<float>();
  m.valid = valid.read_all<std::uint8_t>();
  if (std::string why; !m.IsValid(&why)) throw Error(name + ": " + why, hint);
  return m;
}

std::unique_ptr<Model> make_svdga_model(SvdGaModelData m) {
  if (std::string why; !m.IsValid(&why)) throw Error("internal: svd-ga model: " + why);
  return std::make_unique<SvdGaModel>(std::move(m));
}

std::unique_ptr<Model> load_svdga_model(const std::filesystem::path& path) {
  return make_svdga_model(read_svdga_model(path));
}

}  // namespace tl::factor
