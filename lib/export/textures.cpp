#include "export/textures.h"

#include <algorithm>
#include <cmath>

#include "factor/svdga_model.h"
#include "io/h5.h"
#include "io/hash.h"
#include "util/error.h"

namespace tl::textures {
namespace {

// "F_03.exr": two digits at least, more when there are 100 or more.
std::string numbered(const std::string& stem, int index, int count) {
  const std::size_t digits =
      std::max<std::size_t>(2, std::to_string(std::max(count - 1, 0)).size());
  std::string n = std::to_string(index);
  if (n.size() < digits) n.insert(0, digits - n.size(), '0');
  return stem + "_" + n + ".exr";
}

std::string grid_string(const responses::Info& i) {
  return std::to_string(i.width) + "x" + std::to_string(i.height);
}

}  // namespace

TextureSet nmf_textures(const factor::NmfModelData& m) {
  if (std::string why; !m.IsValid(&why)) throw Error("invalid nmf model: " + why);
  const responses::Info& info = m.info;
  const int W = info.width, H = info.height, K = info.kernel_size, T = m.terms;
  const std::size_t N = m.points();
  const bool v_terms = m.term_kernels();  // knmf: a kernel per term
  TextureSet set;
  set.method = v_terms ? "knmf" : "nmf";

  Texture labels{"labels.exr", "labels", -1, true, exr::Image(W, H, 1)};
  for (std::size_t i = 0; i < N; ++i) labels.image.pixels[i] = float(m.labels[i]);
  labels.image.attributes["quantity"] = "cluster of each point (-1: not measured)";
  set.textures.push_back(std::move(labels));
  const std::size_t kf = std::size_t(K) * K * 3;
  for (int c = 0; c < m.clusters; ++c) {
    Texture k{numbered("kernel", c, m.clusters), "kernel", c, false, exr::Image(K, K, 3)};
    std::copy_n(m.kernels.begin() + std::ptrdiff_t(c * kf), kf, k.image.pixels.begin());
    k.image.attributes["quantity"] = "g_c(d), cluster " + std::to_string(c);
    set.textures.push_back(std::move(k));
  }
  for (int t = 0; t < T; ++t) {
    Texture f{numbered("F", t, T), "F", t, false, exr::Image(W, H, 3)};
    Texture h{numbered("H", t, T), "H", t, false, exr::Image(W, H, 3)};
    for (std::size_t i = 0; i < N; ++i)
      for (int c = 0; c < 3; ++c) {
        f.image.pixels[i * 3 + c] = m.F[(c * N + i) * T + t];
        h.image.pixels[i * 3 + c] = m.H[(c * std::size_t(T) + t) * N + i];
      }
    f.image.attributes["quantity"] = "F term " + std::to_string(t) + " (lit point)";
    h.image.attributes["quantity"] = "H term " + std::to_string(t) + " (exit point)";
    set.textures.push_back(std::move(f));
    set.textures.push_back(std::move(h));
    if (!v_terms) continue;
    Texture v{numbered("V", t, T), "V", t, false, exr::Image(K, K, 3)};
    const std::size_t kk = info.window();
    for (std::size_t d = 0; d < kk; ++d)
      for (int c = 0; c < 3; ++c)
        v.image.pixels[d * 3 + c] = m.V[(c * std::size_t(T) + t) * kk + d];
    v.image.attributes["quantity"] = "V term " + std::to_string(t) + " (offset kernel)";
    set.textures.push_back(std::move(v));
  }
  set.rd = {
      {"model", v_terms ? "Peers et al. 2006 with a kernel per term (knmf)" : "Peers et al. 2006"},
      {"formula",
       v_terms ? "Rd(xi, xo)_c = (sum_t F_t(xi)_c * H_t(xo)_c * V_t(xo - xi)_c) * "
                 "kernel_{labels(xi)}(xo - xi)_c"
               : "Rd(xi, xo)_c = (sum_t F_t(xi)_c * H_t(xo)_c) * kernel_{labels(xi)}(xo - xi)_c"},
      {"support",
       "xo on the grid and inside xi's K x K window (|xo - xi| <= K/2 texels per axis), "
       "labels(xi) >= 0; Rd is 0 elsewhere"},
      {"terms", T},
      {"clusters", m.clusters},
      {"roles",
       {{"F", "F_t(xi): RGB over the grid, one texture per term t, read at the lit point"},
        {"H", "H_t(xo): RGB over the grid, one texture per term t, read at the exit point"},
        {"kernel", "kernel_c(d): K x K RGB per cluster c, texel (u, v) is d = (u - K/2, v - K/2)"},
        {"labels", "labels(xi): Y over the grid, the cluster index (-1: no response, Rd = 0)"}}}};
  if (v_terms)
    set.rd["roles"]["V"] =
        "V_t(d): K x K RGB, one texture per term t, texel (u, v) is "
        "d = (u - K/2, v - K/2)";
  return set;
}

bool SeparableTerms::IsValid(const responses::Info& info, std::string* error) const {
  const std::size_t N = std::size_t(info.width) * info.height, J = std::size_t(terms);
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (terms < 1) return fail("no terms");
  if (s.size() != 3 * J) return fail("s holds " + std::to_string(s.size()) + " values, not 3 J");
  if (f.size() != 3 * J * N)
    return fail("f holds " + std::to_string(f.size()) + " values, not 3 J N");
  if (v.size() != 3 * J * info.window())
    return fail("v holds " + std::to_string(v.size()) + " values, not 3 J K^2");
  for (const auto* a : {&s, &f, &v})
    if (!std::all_of(a->begin(), a->end(), [](float x) { return std::isfinite(x); }))
      return fail("a term holds a value that is not finite");
  return true;
}

TextureSet separable_textures(const responses::Info& info, const SeparableTerms& t,
                              const std::string& method) {
  if (std::string why; !t.IsValid(info, &why)) throw Error("invalid separable model: " + why);
  const int W = info.width, H = info.height, K = info.kernel_size, J = t.terms;
  const std::size_t N = std::size_t(W) * H, KK = info.window();
  TextureSet set;
  set.method = method;
  for (int j = 0; j < J; ++j) {
    Texture f{numbered("f", j, J), "f", j, false, exr::Image(W, H, 3)};
    Texture v{numbered("v", j, J), "v", j, false, exr::Image(K, K, 3)};
    for (int c = 0; c < 3; ++c) {
      const float s = t.s[std::size_t(c) * J + j];
      for (std::size_t i = 0; i < N; ++i)
        f.image.pixels[i * 3 + c] = s * t.f[(std::size_t(c) * J + j) * N + i];
      for (std::size_t d = 0; d < KK; ++d)
        v.image.pixels[d * 3 + c] = t.v[(std::size_t(c) * J + j) * KK + d];
    }
    f.image.attributes["quantity"] = "s_j f_j, term " + std::to_string(j) + " (lit point)";
    v.image.attributes["quantity"] = "v_j, term " + std::to_string(j) + " (offset kernel)";
    set.textures.push_back(std::move(f));
    set.textures.push_back(std::move(v));
  }
  set.rd = {
      {"model", "Kurt et al. (separable terms of a transformed R')"},
      {"formula", "Rd(xi, xi + d)_c = inverse_c(sum_j f_j(xi)_c * v_j(d)_c)"},
      {"support", "d inside the K x K window (|d| <= K/2 texels per axis); Rd is 0 elsewhere"},
      {"terms", J},
      {"inverse", t.inverse},
      {"roles",
       {{"f", "f_j(xi): RGB over the grid, s_j f_j with the singular value folded in"},
        {"v", "v_j(d): K x K RGB, texel (u, v) is d = (u - K/2, v - K/2)"}}}};
  return set;
}

namespace {

// How a renderer undoes svd-ga's transform T = forward(R') (docs/svd-ga.md), per channel c and
// offset d, with the model's genes by name.
io::Json svdga_inverse(const factor::Transform& t) {
  static const char* formulas[] = {
      "R' = T", "R' = a_s[c] * (exp(T) - 1)", "R' = a_s * (exp(T) - a_d)",
      "|d| <= range[c]: R' = T * max[c]; otherwise R' = a_s[c] * max[c] * (exp(T) - 1)"};
  io::Json j = {{"id", "ID" + std::to_string(t.id)}, {"formula", formulas[t.id]}};
  const std::vector<std::string> names = factor::Transform::gene_names(t.id);
  io::Json genes = io::Json::object();
  for (std::size_t k = 0; k < names.size() && k < t.genes.size(); ++k) genes[names[k]] = t.genes[k];
  j["genes"] = genes;
  if (t.id == 3) j["max"] = t.channel_max;
  j["d"] = "offset (dx, dy) in projector pixels; |d| = sqrt(dx^2 + dy^2)";
  return j;
}

TextureSet svdga_textures(const fs::path& path) {
  const factor::SvdGaModelData m = factor::read_svdga_model(path);
  SeparableTerms t;
  t.terms = m.terms;
  t.s.assign(m.s.begin(), m.s.end());
  t.f = m.f;
  t.v = m.v;
  t.inverse = svdga_inverse(m.transform);
  return separable_textures(m.info, t);
}

}  // namespace

TextureSet model_textures(const fs::path& path) {
  const std::string name = quote(path.string());
  std::string schema;
  {
    const h5::File file = h5::File::open(path);
    if (!file.has("schema"))
      throw Error(name + " has no 'schema' attribute, so it is not a translucent model",
                  "pass a model-nmf.h5 or model-svdga.h5");
    schema = file.get_string("schema");
  }
  if (schema == "model-nmf/1" || schema == "model-knmf/1")
    return nmf_textures(factor::read_nmf_model(path));
  if (schema == "model-svdga/1") return svdga_textures(path);
  if (schema == "responses/1")
    throw Error(name + " holds measured responses, not a compact model",
                "factor it first (cluster, nmf) and export the model; relight and sss-eval "
                "take responses as they are");
  if (schema.rfind("model-", 0) == 0)
    throw Error(
        name + " is a " + schema +
            " file; this build exports model-nmf/1, model-knmf/1 and model-svdga/1 textures",
        "use a translucent build whose export-textures reads " + schema);
  throw Error(name + " is a " + schema + " file, not a model",
              "pass a model-nmf.h5 or model-svdga.h5");
}

exr::Image albedo_map(const factor::Model& model, const Progress& progress) {
  const responses::Info& info = model.info();
  const int W = info.width, H = info.height, h = info.kernel_size / 2;
  const std::size_t per_point = info.window() * 3;
  const int block = int(std::clamp<std::size_t>(
      (std::size_t(32) << 20) / (info.row_floats() * sizeof(float)), 1, std::size_t(H)));
  exr::Image out(W, H, 3);
  out.attributes["quantity"] = "diffuse albedo: sum over xo on the grid of Rd(xi, xo)";
  std::vector<float> rows;
  for (int y0 = 0; y0 < H; y0 += block) {
    const int n = std::min(block, H - y0);
    rows.resize(info.row_floats() * n);
    model.rows(y0, n, rows);
#pragma omp parallel for schedule(static)
    for (long p = 0; p < long(n) * W; ++p) {
      const int x = int(p % W), y = y0 + int(p / W);
      double sum[3] = {0, 0, 0};
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx) {
          if (!factor::in_support(info, x, y, dx, dy)) continue;
          const float* r =
              rows.data() + p * per_point + responses::window_index(info.kernel_size, dx, dy, 0);
          for (int c = 0; c < 3; ++c) sum[c] += r[c];
        }
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = float(sum[c]);
    }
    report(progress, double(y0 + n) / H, "albedo");
  }
  return out;
}

exr::Image evaluation_map(const fs::path& errors, const fs::path& model,
                          const responses::Info& info) {
  const std::string name = quote(errors.string());
  const io::Json m = io::read_manifest(io::manifest_path(errors), "evaluation");
  const auto& inputs = m.value("inputs", io::Json::array());
  if (inputs.empty() || !inputs[0].contains("hash"))
    throw Error("the manifest of " + name + " lists no model among its inputs",
                "pass an errors.exr that sss-eval wrote");
  if (inputs[0]["hash"].get<std::string>() != io::hash_file(model))
    throw Error(name + " evaluates " + quote(inputs[0].value("path", std::string("?"))) +
                    ", not this model " + quote(model.string()) + " (their contents differ)",
                "run sss-eval on this model and pass its errors.exr");
  exr::Image map = exr::read(errors);
  if (map.width != info.width || map.height != info.height || map.channels != 1)
    throw Error(name + " is " + std::to_string(map.width) + "x" + std::to_string(map.height) +
                    " with " + std::to_string(map.channels) + " channels, the grid " +
                    grid_string(info),
                "pass the relative-error map (Y) that sss-eval wrote for this model");
  map.attributes.clear();
  map.attributes["quantity"] = "relative error ||R - R~|| / ||R|| per response";
  return map;
}

io::Json material_description(const responses::Info& info, const TextureSet& set,
                              exr::PixelType pixel_type) {
  const std::string type = pixel_type == exr::PixelType::kHalf ? "half" : "float";
  io::Json j;
  j["method"] = set.method;
  j["grid"] = {info.width, info.height};
  j["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
  j["pixel_pitch_mm"] = info.pixel_pitch_mm;
  j["kernel_size"] = info.kernel_size;
  j["pixel_type"] = type;
  j["units"] =
      "per texel: the fraction of the light entering texel xi that leaves through texel xo; "
      "Rd in 1/mm^2 is the value / pixel_pitch_mm^2";
  j["texels"] = {{"grid",
                  "texel (x, y) is grid point (x, y), projector pixel (roi.x + x, roi.y + y), top "
                  "row first, pixel_pitch_mm apart"},
                 {"kernel",
                  "texel (u, v) of a K x K kernel is the offset d = (u - K/2, v - K/2) texels, "
                  "xo = xi + d"},
                 {"channels", "R, G, B: the colour channels of Rd, each evaluated on its own"}};
  j["rd"] = set.rd;
  io::Json list = io::Json::array();
  for (const Texture& t : set.textures) {
    io::Json e = {{"file", t.file},
                  {"role", t.role},
                  {"size", {t.image.width, t.image.height}},
                  {"channels", t.image.channels == 1 ? "Y" : "RGB"},
                  {"pixel_type", t.exact ? "float" : type}};
    if (t.index >= 0) e["index"] = t.index;
    list.push_back(std::move(e));
  }
  j["textures"] = std::move(list);
  return j;
}

void check_pixel_type(const TextureSet& set, exr::PixelType pixel_type) {
  if (pixel_type != exr::PixelType::kHalf) return;
  constexpr float kHalfMax = 65504.0f;
  for (const Texture& t : set.textures) {
    if (t.exact) continue;
    for (float v : t.image.pixels)
      if (std::abs(v) > kHalfMax)
        throw Error("texture " + quote(t.file) + " holds " + std::to_string(v) +
                        ", beyond the range of half floats (65504)",
                    "export without --half");
  }
}

void write_textures(const fs::path& dir, const TextureSet& set, exr::PixelType pixel_type,
                    const Progress& progress) {
  check_pixel_type(set, pixel_type);
  for (std::size_t i = 0; i < set.textures.size(); ++i) {
    const Texture& t = set.textures[i];
    exr::WriteOptions opt;
    opt.pixel_type = t.exact ? exr::PixelType::kFloat : pixel_type;
    exr::write(dir / t.file, t.image, opt);
    report(progress, double(i + 1) / double(set.textures.size()), "writing");
  }
}

}  // namespace tl::textures
