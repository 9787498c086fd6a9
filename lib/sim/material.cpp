#include "sim/material.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "io/atomic.h"
#include "io/manifest.h"
#include "util/error.h"
#include "util/rng.h"

namespace tl::sim {
namespace {

// Field access that names the file and the field in every complaint.
class Fields_ {
 public:
  Fields_(const io::Json& j, std::string where, std::string source)
      : j_(j), where_(std::move(where)), source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& field, const std::string& what) const {
    throw Error(quote(source_) + ": " + path(field) + " " + what,
                "fix the material description (see docs/materials.md)");
  }
  std::string path(const std::string& field) const {
    return where_.empty() ? field : where_ + "." + field;
  }
  bool has(const std::string& f) const { return j_.is_object() && j_.contains(f); }
  const io::Json& at(const std::string& f) const {
    if (!has(f)) fail(f, "is missing");
    return j_.at(f);
  }
  Fields_ object(const std::string& f) const {
    const io::Json& v = at(f);
    if (!v.is_object()) fail(f, "must be an object");
    return Fields_(v, path(f), source_);
  }
  double number(const std::string& f) const {
    const io::Json& v = at(f);
    if (!v.is_number()) fail(f, "must be a number");
    return v.get<double>();
  }
  double number(const std::string& f, double fallback) const {
    return has(f) ? number(f) : fallback;
  }
  double positive(const std::string& f) const {
    const double v = number(f);
    if (!(v > 0)) fail(f, "must be positive, got " + std::to_string(v));
    return v;
  }
  double positive(const std::string& f, double fallback) const {
    return has(f) ? positive(f) : fallback;
  }
  double non_negative(const std::string& f, double fallback) const {
    const double v = number(f, fallback);
    if (v < 0) fail(f, "must not be negative, got " + std::to_string(v));
    return v;
  }
  double fraction(const std::string& f, double fallback) const {
    const double v = number(f, fallback);
    if (!(v > 0 && v <= 1)) fail(f, "must be in (0, 1], got " + std::to_string(v));
    return v;
  }
  int integer(const std::string& f) const {
    const io::Json& v = at(f);
    const std::optional<int> i = io::json_int(v);
    if (!i) fail(f, "must be a whole number that fits an int, got " + v.dump());
    return *i;
  }
  int integer(const std::string& f, int fallback) const { return has(f) ? integer(f) : fallback; }
  std::uint64_t seed(const std::string& f, std::uint64_t fallback) const {
    if (!has(f)) return fallback;
    const io::Json& v = at(f);
    if (!v.is_number_unsigned()) fail(f, "must be a non-negative whole number");
    return v.get<std::uint64_t>();
  }
  std::string text(const std::string& f) const {
    const io::Json& v = at(f);
    if (!v.is_string()) fail(f, "must be a string");
    return v.get<std::string>();
  }
  std::string text(const std::string& f, const std::string& fallback) const {
    return has(f) ? text(f) : fallback;
  }
  std::array<double, 3> rgb(const std::string& f) const {
    const io::Json& v = at(f);
    if (!v.is_array() || v.size() != 3) fail(f, "must be an array of 3 numbers (R, G, B)");
    std::array<double, 3> out;
    for (int c = 0; c < 3; ++c) {
      if (!v[c].is_number()) fail(f, "must be an array of 3 numbers (R, G, B)");
      out[c] = v[c].get<double>();
    }
    return out;
  }
  const io::Json& json() const { return j_; }
  const std::string& source() const { return source_; }

 private:
  const io::Json& j_;
  std::string where_, source_;
};

std::vector<std::string> kinds_list(std::initializer_list<const char*> kinds) {
  return {kinds.begin(), kinds.end()};
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : ", ") + x;
  return s;
}

void check_kind(const Fields_& f, const std::string& kind, const std::vector<std::string>& known) {
  if (std::find(known.begin(), known.end(), kind) == known.end())
    f.fail("kind", "is " + quote(kind) + ", which is not one of: " + join(known));
}

BasisMaterial parse_basis(const Fields_& f) {
  BasisMaterial b;
  b.name = f.text("name");
  const auto sa = f.rgb("sigma_a"), ss = f.rgb("sigma_s_prime");
  const double eta = f.positive("eta", 1.3);
  if (eta < 1) f.fail("eta", "must be at least 1 (relative index of refraction)");
  for (int c = 0; c < 3; ++c) {
    if (!(sa[c] > 0)) f.fail("sigma_a", "must be positive in every channel");
    if (!(ss[c] > 0)) f.fail("sigma_s_prime", "must be positive in every channel");
    b.rgb[c] = {sa[c], ss[c], eta};
  }
  b.transmittance_per_mm = f.fraction("transmittance_per_mm", 1.0);
  return b;
}

MapSpec parse_map(const Fields_& f) {
  MapSpec m;
  m.kind = f.text("kind");
  check_kind(f, m.kind, kinds_list({"uniform", "checker", "veins", "lines", "blobs"}));
  if (m.kind == "uniform") {
    m.materials = {f.text("material")};
    return m;
  }
  const io::Json& mats = f.at("materials");
  if (!mats.is_array() || mats.size() != 2)
    f.fail("materials", "must name two basis materials: [base, other]");
  for (const auto& x : mats) {
    if (!x.is_string()) f.fail("materials", "must name two basis materials: [base, other]");
    m.materials.push_back(x.get<std::string>());
  }
  if (m.kind == "checker") {
    const io::Json& cells = f.at("cells");
    const bool pair = cells.is_array() && cells.size() == 2;
    const std::optional<int> x = pair ? io::json_int(cells[0], 1) : std::nullopt,
                             y = pair ? io::json_int(cells[1], 1) : std::nullopt;
    if (!x || !y) f.fail("cells", "must be [columns, rows] of the checkerboard, each at least 1");
    m.cells_x = *x;
    m.cells_y = *y;
  }
  m.angle_deg = f.number("angle_deg", 0);
  if (m.kind == "veins" || m.kind == "lines") {
    m.period_mm = f.positive("period_mm");
    m.width = f.fraction("width", m.kind == "veins" ? 0.15 : 0.5);
  }
  if (m.kind == "veins") m.turbulence = f.non_negative("turbulence", 1.0);
  if (m.kind == "veins" || m.kind == "blobs") m.scale_mm = f.positive("scale_mm", 2.0);
  if (m.kind == "blobs") m.threshold = f.number("threshold", 0.0);
  m.seed = f.seed("seed", 1);
  return m;
}

AlbedoSpec parse_albedo(const Fields_& f) {
  AlbedoSpec a;
  a.kind = f.text("kind");
  check_kind(f, a.kind, kinds_list({"constant", "noise"}));
  a.mean = f.positive("mean", 1.0);
  if (a.kind == "noise") {
    a.amplitude = f.non_negative("amplitude", 0.1);
    if (a.amplitude >= 1) f.fail("amplitude", "must be below 1 (albedo would turn negative)");
    a.scale_mm = f.positive("scale_mm", 1.0);
    a.seed = f.seed("seed", 2);
  }
  return a;
}

Blocker parse_blocker(const Fields_& f) {
  Blocker b;
  b.kind = f.text("kind");
  check_kind(f, b.kind, kinds_list({"polyline", "random-cracks"}));
  b.width_mm = f.positive("width_mm");
  b.transmittance = f.fraction("transmittance", 0.2);
  if (b.kind == "polyline") {
    const io::Json& pts = f.at("points_mm");
    if (!pts.is_array() || pts.size() < 2)
      f.fail("points_mm", "must list at least two [x, y] points");
    for (const auto& p : pts) {
      if (!p.is_array() || p.size() != 2 || !p[0].is_number() || !p[1].is_number())
        f.fail("points_mm", "must list [x, y] points in mm");
      b.points_mm.push_back({p[0].get<double>(), p[1].get<double>()});
    }
  } else {
    b.count = f.integer("count");
    if (b.count < 1) f.fail("count", "must be at least 1");
    b.length_mm = f.positive("length_mm");
    b.seed = f.seed("seed", 3);
  }
  return b;
}

// Smooth value noise in [-1, 1] (fractal, 4 octaves), hashed from the lattice so that it is
// the same on every platform.
double lattice_value(std::int64_t ix, std::int64_t iy, std::uint64_t seed) {
  Rng r(seed, (static_cast<std::uint64_t>(ix) * 0x9E3779B1u) ^
                  (static_cast<std::uint64_t>(iy) * 0x85EBCA77C2B2AE63ull));
  return 2 * r.uniform() - 1;
}

double value_noise(double x, double y, std::uint64_t seed) {
  const double fx = std::floor(x), fy = std::floor(y);
  const auto ix = static_cast<std::int64_t>(fx), iy = static_cast<std::int64_t>(fy);
  auto fade = [](double t) { return t * t * t * (t * (t * 6 - 15) + 10); };
  const double u = fade(x - fx), v = fade(y - fy);
  const double a = lattice_value(ix, iy, seed), b = lattice_value(ix + 1, iy, seed);
  const double c = lattice_value(ix, iy + 1, seed), d = lattice_value(ix + 1, iy + 1, seed);
  return (a + (b - a) * u) + ((c + (d - c) * u) - (a + (b - a) * u)) * v;
}

double fbm(double x, double y, std::uint64_t seed) {
  double sum = 0, amp = 0.5, norm = 0;
  for (int o = 0; o < 4; ++o) {
    sum += amp * value_noise(x, y, seed + 101 * o);
    norm += amp;
    x *= 2.03;
    y *= 2.03;
    amp *= 0.5;
  }
  return sum / norm;
}

// Fraction of the "other" map material at a point (mm), before anti-aliasing.
double other_fraction(const MapSpec& m, const Material& mat, double u, double v) {
  const double th = m.angle_deg * std::numbers::pi / 180;
  const double s = u * std::cos(th) + v * std::sin(th);
  if (m.kind == "checker") {
    const double cw = mat.width * mat.pixel_pitch_mm / m.cells_x;
    const double ch = mat.height * mat.pixel_pitch_mm / m.cells_y;
    const auto cx = static_cast<std::int64_t>(std::floor(u / cw));
    const auto cy = static_cast<std::int64_t>(std::floor(v / ch));
    return ((cx + cy) & 1) ? 1.0 : 0.0;
  }
  if (m.kind == "veins") {
    const double phase = s / m.period_mm + m.turbulence * fbm(u / m.scale_mm, v / m.scale_mm, m.seed);
    return std::abs(phase - std::round(phase)) < m.width / 2 ? 1.0 : 0.0;
  }
  if (m.kind == "lines") {
    const double phase = s / m.period_mm;
    return phase - std::floor(phase) < m.width ? 1.0 : 0.0;
  }
  if (m.kind == "blobs") return fbm(u / m.scale_mm, v / m.scale_mm, m.seed) > m.threshold ? 1 : 0;
  return 0.0;
}

double segment_distance(std::array<double, 2> p, std::array<double, 2> a, std::array<double, 2> b) {
  const double vx = b[0] - a[0], vy = b[1] - a[1];
  const double len2 = vx * vx + vy * vy;
  double t = len2 > 0 ? ((p[0] - a[0]) * vx + (p[1] - a[1]) * vy) / len2 : 0;
  t = std::clamp(t, 0.0, 1.0);
  const double dx = p[0] - (a[0] + t * vx), dy = p[1] - (a[1] + t * vy);
  return std::sqrt(dx * dx + dy * dy);
}

// Random cracks as polylines: a seeded start and heading, bending a little at each segment.
std::vector<Blocker> expand_cracks(const Blocker& b, double extent_x, double extent_y) {
  std::vector<Blocker> out;
  Rng r(b.seed);
  const int segments = 6;
  for (int i = 0; i < b.count; ++i) {
    Blocker line = b;
    line.kind = "polyline";
    double x = r.uniform() * extent_x, y = r.uniform() * extent_y;
    double heading = r.uniform() * 2 * std::numbers::pi;
    line.points_mm = {{x, y}};
    for (int s = 0; s < segments; ++s) {
      heading += (r.uniform() - 0.5) * 0.7;
      x += std::cos(heading) * b.length_mm / segments;
      y += std::sin(heading) * b.length_mm / segments;
      line.points_mm.push_back({x, y});
    }
    out.push_back(std::move(line));
  }
  return out;
}

}  // namespace

int Material::index_of(const std::string& basis_name) const {
  for (std::size_t i = 0; i < basis.size(); ++i)
    if (basis[i].name == basis_name) return static_cast<int>(i);
  return -1;
}

Material material_from_json(const io::Json& original, const std::string& source,
                            const std::string& preset) {
  if (!original.is_object())
    throw Error(quote(source) + " must hold a JSON object", "fix the material description");
  io::Json doc = original;
  if (!preset.empty()) {
    const io::Json* presets = doc.contains("presets") ? &doc["presets"] : nullptr;
    if (!presets || !presets->is_object() || !presets->contains(preset)) {
      std::vector<std::string> names;
      if (presets && presets->is_object())
        for (const auto& [k, v] : presets->items()) names.push_back(k);
      throw Error(quote(source) + " has no preset " + quote(preset),
                  names.empty() ? "it defines no presets; leave out --preset"
                                : "choose one of: " + join(names));
    }
    // A copy: a preset may set "presets" itself, and assigning that would free what is being
    // iterated over.
    const io::Json chosen = presets->at(preset);
    if (!chosen.is_object())
      throw Error(quote(source) + ": preset " + quote(preset) + " must be an object of fields",
                  "fix the material description");
    for (const auto& [k, v] : chosen.items()) doc[k] = v;
  }
  const Fields_ f(doc, "", source);
  const std::string schema = f.text("schema");
  if (schema != "material/1")
    f.fail("schema", "is " + quote(schema) + ", expected \"material/1\"");
  Material m;
  m.name = f.text("name");
  const Fields_ grid = f.object("grid");
  m.width = grid.integer("width");
  m.height = grid.integer("height");
  if (m.width < 1 || m.height < 1) grid.fail("width", "and height must be at least 1");
  m.pixel_pitch_mm = grid.positive("pixel_pitch_mm");
  m.kernel_size = f.integer("kernel_size");
  if (m.kernel_size < 1 || m.kernel_size % 2 == 0)
    f.fail("kernel_size", "must be odd and at least 1, got " + std::to_string(m.kernel_size));
  const io::Json& basis = f.at("basis");
  if (!basis.is_array() || basis.empty()) f.fail("basis", "must list at least one material");
  for (std::size_t i = 0; i < basis.size(); ++i) {
    m.basis.push_back(parse_basis(Fields_(basis[i], "basis[" + std::to_string(i) + "]", source)));
    for (std::size_t j = 0; j < i; ++j)
      if (m.basis[j].name == m.basis[i].name)
        f.fail("basis", "names " + quote(m.basis[i].name) + " twice");
  }
  m.map = parse_map(f.object("map"));
  for (const auto& name : m.map.materials)
    if (m.index_of(name) < 0)
      f.fail("map.materials", "names " + quote(name) + ", which is not a basis material");
  if (f.has("albedo")) m.albedo = parse_albedo(f.object("albedo"));
  if (f.has("blockers")) {
    const io::Json& bl = f.at("blockers");
    if (!bl.is_array()) f.fail("blockers", "must be an array");
    for (std::size_t i = 0; i < bl.size(); ++i)
      m.blockers.push_back(
          parse_blocker(Fields_(bl[i], "blockers[" + std::to_string(i) + "]", source)));
  }
  return m;
}

Material load_material(const std::filesystem::path& path, const std::string& preset) {
  const io::Json doc =
      io::parse_json(io::read_file(path), quote(path.string()), "fix the material description");
  return material_from_json(doc, path.string(), preset);
}

Fields rasterize(const Material& m) {
  Fields f;
  f.width = m.width;
  f.height = m.height;
  f.margin = m.kernel_size / 2 + 1;
  f.stride = m.width + 2 * f.margin;
  const int rows = m.height + 2 * f.margin;
  const std::size_t n = std::size_t(f.stride) * rows;
  f.weight.assign(m.basis.size(), std::vector<float>(n, 0.0f));
  f.albedo.assign(n, 1.0f);
  f.attenuation.assign(n, 0.0f);

  const int base = m.index_of(m.map.materials.at(0));
  const int other = m.map.materials.size() > 1 ? m.index_of(m.map.materials[1]) : base;
  std::vector<Blocker> lines;
  for (const Blocker& b : m.blockers) {
    if (b.kind == "random-cracks") {
      for (auto& l : expand_cracks(b, m.width * m.pixel_pitch_mm, m.height * m.pixel_pitch_mm))
        lines.push_back(std::move(l));
    } else {
      lines.push_back(b);
    }
  }

  constexpr int kSub = 4;  // sub-samples per pixel and axis: pixel-area fractions, not points
#pragma omp parallel for schedule(static)
  for (int gy = -f.margin; gy < m.height + f.margin; ++gy) {
    for (int gx = -f.margin; gx < m.width + f.margin; ++gx) {
      const std::size_t at = f.at(gx, gy);
      double frac = 0, block = 0;
      for (int sy = 0; sy < kSub; ++sy)
        for (int sx = 0; sx < kSub; ++sx) {
          const double u = (gx + (sx + 0.5) / kSub) * m.pixel_pitch_mm;
          const double v = (gy + (sy + 0.5) / kSub) * m.pixel_pitch_mm;
          frac += other_fraction(m.map, m, u, v);
          for (const Blocker& b : lines) {
            double d = 1e300;
            for (std::size_t k = 0; k + 1 < b.points_mm.size(); ++k)
              d = std::min(d, segment_distance({u, v}, b.points_mm[k], b.points_mm[k + 1]));
            if (d < b.width_mm / 2) block += -std::log(b.transmittance) / b.width_mm;
          }
        }
      frac /= kSub * kSub;
      block /= kSub * kSub;
      f.weight[base][at] += static_cast<float>(1 - frac);
      f.weight[other][at] += static_cast<float>(frac);
      double material_block = 0;
      for (std::size_t i = 0; i < m.basis.size(); ++i)
        material_block += f.weight[i][at] * -std::log(m.basis[i].transmittance_per_mm);
      f.attenuation[at] = static_cast<float>(block + material_block);
      if (m.albedo.kind == "noise") {
        const double u = (gx + 0.5) * m.pixel_pitch_mm, v = (gy + 0.5) * m.pixel_pitch_mm;
        f.albedo[at] = static_cast<float>(
            m.albedo.mean *
            (1 + m.albedo.amplitude * fbm(u / m.albedo.scale_mm, v / m.albedo.scale_mm, m.albedo.seed)));
      } else {
        f.albedo[at] = static_cast<float>(m.albedo.mean);
      }
    }
  }
  return f;
}

}  // namespace tl::sim
