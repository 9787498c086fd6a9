#include "factor/evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

#include "util/error.h"

namespace tl::factor {
namespace {

std::string grid_string(const responses::Info& i) {
  return std::to_string(i.width) + "x" + std::to_string(i.height) +
         " grid with K = " + std::to_string(i.kernel_size);
}

// Sums of one response over its support.
struct PointSums {
  double squared_error = 0;  // sum of (R - R~)^2
  double squared_ref = 0;    // sum of R^2
  double peak = 0;           // max R
  std::int64_t entries = 0;  // support entries x channels
  std::int64_t negative = 0;  // model values < 0
  double negative_min = 0;    // the most negative
  double negative_sum = 0;    // sum of |R~| over them
  double absolute_sum = 0;    // sum of |R~|
};

PointSums point_sums(const responses::Info& info, int x, int y, const float* ref,
                     const float* model) {
  PointSums s;
  const int h = info.kernel_size / 2;
  for (int dy = -h; dy <= h; ++dy)
    for (int dx = -h; dx <= h; ++dx) {
      if (!in_support(info, x, y, dx, dy)) continue;
      const std::size_t at = responses::window_index(info.kernel_size, dx, dy, 0);
      for (int c = 0; c < 3; ++c) {
        const double r = ref[at + c], m = model[at + c], d = r - m;
        s.squared_error += d * d;
        s.squared_ref += r * r;
        s.peak = std::max(s.peak, r);
        s.absolute_sum += std::fabs(m);
        if (m < 0) {
          ++s.negative;
          s.negative_min = std::min(s.negative_min, m);
          s.negative_sum -= m;
        }
      }
      s.entries += 3;
    }
  return s;
}

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

std::string escape_cell(const std::string& s) {
  std::string out;
  for (char c : s) {
    if (c == '|') out += '\\';
    out += c == '\n' ? ' ' : c;
  }
  return out;
}

}  // namespace

Evaluation evaluate(const Model& model, const std::string& model_name,
                    const responses::Reader& reference, const EvaluateOptions& opt,
                    const Progress& progress) {
  const responses::Info& ri = reference.info();
  const responses::Info& mi = model.info();
  const std::string ref_name = quote(reference.path().string());
  if (mi.width != ri.width || mi.height != ri.height || mi.kernel_size != ri.kernel_size)
    throw Error("model " + quote(model_name) + " covers a " + grid_string(mi) + ", reference " +
                    ref_name + " a " + grid_string(ri),
                "compare a model with the responses it was fitted to (same grid and kernel)");

  Evaluation e;
  e.method = model.method();
  e.width = ri.width;
  e.height = ri.height;
  e.kernel_size = ri.kernel_size;
  e.original_bytes = ri.bytes();
  e.factored_bytes = model.factored_bytes();
  e.ratio = double(e.factored_bytes) / double(e.original_bytes);
  e.error_map.assign(std::size_t(ri.width) * ri.height, 0.0f);

  const std::vector<std::uint8_t> valid = reference.valid();
  const std::size_t row_bytes = ri.row_floats() * sizeof(float);
  const int block = int(std::clamp<std::size_t>(opt.block_bytes / row_bytes, 1, ri.height));
  const std::size_t per_point = ri.window() * 3;
  std::vector<float> ref, mod;
  std::vector<PointSums> sums;
  double squared_error = 0, relative_sum = 0, squared_sum = 0, negative_sum = 0, absolute_sum = 0;
  std::int64_t entries = 0;
  e.relative_min = INFINITY;
  e.squared_min = INFINITY;
  for (int y0 = 0; y0 < ri.height; y0 += block) {
    const int n = std::min(block, ri.height - y0);
    ref.resize(ri.row_floats() * n);
    mod.resize(ri.row_floats() * n);
    reference.read_rows(y0, n, ref);
    model.rows(y0, n, mod);
    const long points = long(n) * ri.width;
    sums.assign(points, {});
#pragma omp parallel for schedule(static)
    for (long p = 0; p < points; ++p)
      sums[p] = point_sums(ri, int(p % ri.width), y0 + int(p / ri.width),
                           ref.data() + p * per_point, mod.data() + p * per_point);
    // Serial, in point order: the figures do not depend on the thread count.
    for (long p = 0; p < points; ++p) {
      const std::size_t i = std::size_t(y0) * ri.width + p;
      if (!valid[i]) {
        ++e.unmeasured;
        continue;
      }
      const PointSums& s = sums[p];
      squared_error += s.squared_error;
      entries += s.entries;
      e.peak = std::max(e.peak, s.peak);
      e.negative_count += s.negative;
      e.negative_min = std::min(e.negative_min, s.negative_min);
      negative_sum += s.negative_sum;
      absolute_sum += s.absolute_sum;
      if (!(s.squared_ref > 0)) {
        ++e.dark;
        continue;
      }
      const double rel = std::sqrt(s.squared_error / s.squared_ref);
      e.error_map[i] = static_cast<float>(rel);
      relative_sum += rel;
      e.relative_min = std::min(e.relative_min, rel);
      e.relative_max = std::max(e.relative_max, rel);
      const double sq = s.squared_error / s.squared_ref;
      squared_sum += sq;
      e.squared_min = std::min(e.squared_min, sq);
      e.squared_max = std::max(e.squared_max, sq);
      ++e.evaluated;
    }
    report(progress, double(y0 + n) / ri.height, "evaluating");
  }
  if (e.evaluated == 0)
    throw Error("reference " + ref_name + " has no valid, non-zero response to compare with",
                "pass measured or ground-truth responses as the reference");
  e.relative_avg = relative_sum / double(e.evaluated);
  e.squared_avg = squared_sum / double(e.evaluated);
  e.entries = entries;
  e.negative_share = absolute_sum > 0 ? negative_sum / absolute_sum : 0.0;
  e.rmse = std::sqrt(squared_error / double(entries));
  if (e.rmse > 0) e.psnr = 20 * std::log10(e.peak / e.rmse);
  return e;
}

std::string ratio_string(double ratio) {
  if (!(ratio > 0) || !std::isfinite(ratio)) return "-";
  if (ratio <= 1) return "1/" + std::to_string(static_cast<long long>(std::llround(1 / ratio)));
  return fixed(ratio, 2);
}

std::string bytes_string(std::size_t bytes) {
  const double b = double(bytes);
  if (b >= 1e9) return fixed(b / 1e9, 2) + " GB";
  if (b >= 1e6) return fixed(b / 1e6, 2) + " MB";
  if (b >= 1e3) return fixed(b / 1e3, 1) + " kB";
  return std::to_string(bytes) + " B";
}

io::Json evaluation_json(const Evaluation& e, const std::string& name, const std::string& model,
                         const std::string& reference) {
  io::Json j;
  j["name"] = name;
  j["model"] = model;
  j["reference"] = reference;
  j["method"] = e.method;
  j["grid"] = {e.width, e.height};
  j["kernel_size"] = e.kernel_size;
  j["points"] = {{"evaluated", e.evaluated}, {"unmeasured", e.unmeasured}, {"dark", e.dark}};
  j["relative_error"] = {{"min", e.relative_min}, {"avg", e.relative_avg}, {"max", e.relative_max}};
  j["relative_error_squared"] = {{"min", e.squared_min}, {"avg", e.squared_avg}, {"max", e.squared_max}};
  j["rmse"] = e.rmse;
  j["peak"] = e.peak;
  j["psnr_db"] = e.psnr ? io::Json(*e.psnr) : io::Json(nullptr);
  j["negative"] = {{"count", e.negative_count},
                   {"fraction", e.entries ? double(e.negative_count) / double(e.entries) : 0.0},
                   {"min", e.negative_min},
                   {"share", e.negative_share}};
  j["original_bytes"] = e.original_bytes;
  j["factored_bytes"] = e.factored_bytes;
  j["ratio"] = e.ratio;
  j["ratio_text"] = ratio_string(e.ratio);
  return j;
}

std::string markdown_header() {
  return "| name | method | grid | K | original | factored | ratio | relative error min / avg / "
         "max | squared avg | RMSE | PSNR (dB) | negative | relight mean |\n"
         "|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
}

std::string markdown_row(const Evaluation& e, const std::string& name, std::optional<double> relight_mean) {
  std::ostringstream s;
  char negative[32];
  std::snprintf(negative, sizeof negative, "%.2g%%",
                e.entries ? 100.0 * double(e.negative_count) / double(e.entries) : 0.0);
  s << "| " << escape_cell(name) << " | " << e.method << " | " << e.width << "x" << e.height
    << " | " << e.kernel_size << " | " << bytes_string(e.original_bytes) << " | "
    << bytes_string(e.factored_bytes) << " | " << ratio_string(e.ratio) << " | "
    << fixed(e.relative_min, 3) << " / " << fixed(e.relative_avg, 3) << " / "
    << fixed(e.relative_max, 3) << " | " << fixed(e.squared_avg, 5) << " | " << fixed(e.rmse, 6) << " | "
    << (e.psnr ? fixed(*e.psnr, 2) : std::string("inf")) << " | " << negative << " | "
    << (relight_mean ? fixed(*relight_mean, 4) : std::string("-")) << " |\n";
  return s.str();
}

std::string upsert_markdown_row(const std::string& existing, const std::string& source,
                                const std::string& name, const std::string& row) {
  const std::string header = markdown_header();
  if (existing.empty()) return header + row;
  if (existing.compare(0, header.size(), header) != 0)
    throw Error(quote(source) + " is not a table that sss-eval writes (its header differs)",
                "pass a new file, or one an earlier sss-eval --markdown wrote");
  const std::string key = "| " + escape_cell(name) + " |";
  std::string out = header;
  bool replaced = false;
  std::istringstream in(existing.substr(header.size()));
  for (std::string line; std::getline(in, line);) {
    if (line.empty()) continue;
    if (line.compare(0, key.size(), key) == 0) {
      if (!replaced) out += row;
      replaced = true;
    } else {
      out += line + "\n";
    }
  }
  if (!replaced) out += row;
  return out;
}

}  // namespace tl::factor
