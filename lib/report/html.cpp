#include "report/html.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <opencv2/imgproc.hpp>
#include <optional>
#include <sstream>

#include "export/textures.h"
#include "factor/clusters.h"
#include "factor/model.h"
#include "factor/nmf_model.h"
#include "io/atomic.h"
#include "io/exr.h"
#include "render/relight.h"
#include "report/plot.h"
#include "util/error.h"
#include "util/version.h"

namespace tl::reports {

namespace {

// Matplotlib's "tab10" (BGR): one colour per cluster and per method, on every picture and plot.
const std::vector<cv::Scalar> kPalette = {
    {180, 119, 31}, {14, 127, 255},  {44, 160, 44},   {40, 39, 214},  {189, 103, 148},
    {75, 86, 140},  {194, 119, 227}, {127, 127, 127}, {34, 189, 188}, {207, 190, 23}};

cv::Scalar palette(std::size_t i) {
  return kPalette[i % kPalette.size()];
}

std::string css_colour(const cv::Scalar& bgr) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", int(bgr[2]), int(bgr[1]), int(bgr[0]));
  return buf;
}

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) switch (c) {
      case '&':
        o += "&amp;";
        break;
      case '<':
        o += "&lt;";
        break;
      case '>':
        o += "&gt;";
        break;
      case '"':
        o += "&quot;";
        break;
      default:
        o += c;
    }
  return o;
}

std::string fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v);
  return buf;
}

// A method's name as a file name: letters, digits, '-' and '_' kept, the rest '_'.
std::string slug(const std::string& name) {
  std::string s;
  for (char c : name)
    s += std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' ? c : '_';
  return s.empty() ? "model" : s;
}

// The pictures, written into the staging folder; each call returns the page's link.
class Pictures {
 public:
  Pictures(fs::path stage, std::string prefix)
      : stage_(std::move(stage)), prefix_(std::move(prefix)) {}
  // Writes `m` (8-bit, 1 or 3 channels) as name.
  std::string png(const std::string& name, const cv::Mat& m) {
    render::write_png(stage_ / name, m);
    return prefix_ + "/" + name;
  }
  std::string copy(const std::string& name, const fs::path& from) {
    io::write_file_atomic(stage_ / name, io::read_file(from));
    return prefix_ + "/" + name;
  }

 private:
  fs::path stage_;
  std::string prefix_;
};

// A factor texture as its three channels side by side, in grey, each on its own scale (the
// channels are fitted apart: term t of R has nothing to do with term t of G). Values >= 0 on
// their 99.5th percentile (sRGB); signed ones (svd-ga's) as 0.5 + 0.5 v / max|v|, grey is 0.
cv::Mat channel_strip(const exr::Image& image, bool* is_signed) {
  cv::Mat strip(image.height, 3 * image.width + 2, CV_8UC1, cv::Scalar(255));
  *is_signed = false;
  for (int c = 0; c < image.channels; ++c) {
    exr::Image ch(image.width, image.height, 1);
    for (std::size_t i = 0; i < ch.pixels.size(); ++i)
      ch.pixels[i] = image.pixels[i * image.channels + c];
    double peak = 0;
    bool neg = false;
    for (float v : ch.pixels) peak = std::max(peak, double(std::abs(v))), neg = neg || v < 0;
    cv::Mat m;
    if (neg) {
      *is_signed = true;
      for (float& v : ch.pixels) v = float(0.5 + 0.5 * v / (peak > 0 ? peak : 1));
      m = render::preview_image(ch, 1.0);
    } else {
      m = render::preview_image(ch, render::preview_white(ch));
    }
    m.copyTo(strip(cv::Rect(c * (image.width + 1), 0, image.width, image.height)));
  }
  return strip;
}

cv::Mat viridis(const exr::Image& map, double top) {
  cv::Mat grey(map.height, map.width, CV_8UC1);
  for (int y = 0; y < map.height; ++y)
    for (int x = 0; x < map.width; ++x)
      grey.at<std::uint8_t>(y, x) = std::uint8_t(
          std::lround(255 * std::clamp(double(map.at(x, y)) / (top > 0 ? top : 1), 0.0, 1.0)));
  cv::Mat out;
  cv::applyColorMap(grey, out, cv::COLORMAP_VIRIDIS);
  return out;
}

// The labels as cluster colours over the albedo's luminance (half and half); black where
// a point was not measured.
cv::Mat label_picture(const factor::Clusters& c, const cv::Mat& albedo) {
  cv::Mat out(c.height, c.width, CV_8UC3, cv::Scalar(0, 0, 0));
  cv::Mat grey;
  if (!albedo.empty() && albedo.rows == c.height && albedo.cols == c.width) {
    if (albedo.channels() == 3)
      cv::cvtColor(albedo, grey, cv::COLOR_BGR2GRAY);
    else
      grey = albedo;
  }
  for (int y = 0; y < c.height; ++y)
    for (int x = 0; x < c.width; ++x) {
      const int l = c.labels[std::size_t(y) * c.width + x];
      if (l < 0) continue;
      const cv::Scalar col = palette(std::size_t(l));
      const double g = grey.empty() ? 255 : grey.at<std::uint8_t>(y, x);
      for (int k = 0; k < 3; ++k)
        out.at<cv::Vec3b>(y, x)[k] = cv::saturate_cast<std::uint8_t>(0.55 * col[k] + 0.45 * g);
    }
  return out;
}

// Each cluster kernel's radial mean per channel: value at integer distances 0..K/2*sqrt2.
std::vector<std::array<std::vector<double>, 3>> radial_profiles(const factor::Clusters& c) {
  const int K = c.kernel_size, h = K / 2;
  const int bins = int(std::ceil(h * std::sqrt(2.0))) + 1;
  std::vector<std::array<std::vector<double>, 3>> out(std::size_t(c.count));
  for (int k = 0; k < c.count; ++k) {
    const auto g = c.kernel(k);
    std::array<std::vector<double>, 3> sum;
    std::vector<int> n(std::size_t(bins), 0);
    for (auto& v : sum) v.assign(std::size_t(bins), 0.0);
    for (int v = 0; v < K; ++v)
      for (int u = 0; u < K; ++u) {
        const int r = int(std::lround(std::hypot(u - h, v - h)));
        ++n[std::size_t(r)];
        for (int ch = 0; ch < 3; ++ch)
          sum[std::size_t(ch)][std::size_t(r)] += g[(std::size_t(v) * K + u) * 3 + ch];
      }
    for (int ch = 0; ch < 3; ++ch)
      for (int r = 0; r < bins; ++r)
        sum[std::size_t(ch)][std::size_t(r)] =
            n[std::size_t(r)] ? sum[std::size_t(ch)][std::size_t(r)] / n[std::size_t(r)] : NAN;
    out[std::size_t(k)] = std::move(sum);
  }
  return out;
}

// An image read for the page: every value finite, or a clear error naming the file.
exr::Image read_finite(const fs::path& path) {
  exr::Image img = exr::read(path);
  for (float v : img.pixels)
    if (!std::isfinite(v))
      throw Error(quote(path.string()) + " holds a non-finite value (NaN or infinity)",
                  "re-run the step that wrote it");
  return img;
}

// The grid of a clusters or responses file against the models': pictures of another sample
// must not sit beside them.
void check_grid(const io::Json& methods, int width, int height, const fs::path& path) {
  if (methods.empty()) return;
  const io::Json& r = methods[0]["resolution"];
  if (r[0] != width || r[1] != height)
    throw Error(quote(path.string()) + " covers a " + std::to_string(width) + "x" +
                    std::to_string(height) + " grid, the models a " + r[0].dump() + "x" +
                    r[1].dump() + " one",
                "pass the clusters and responses the models were fitted to");
}

struct Figure {
  std::string src;
  std::string caption;
  int width = 192;        // CSS pixels
  bool pixelated = true;  // grid pictures: one texel, one block
};

std::string figure(const Figure& f) {
  return "<figure style=\"width:" + std::to_string(f.width) + "px\"><img src=\"" + esc(f.src) +
         "\" width=\"" + std::to_string(f.width) + "\" alt=\"" + esc(f.caption) + "\"" +
         (f.pixelated ? " class=\"px\"" : "") + "><figcaption>" + esc(f.caption) +
         "</figcaption></figure>";
}

std::string table(const TextTable& t) {
  std::string s = "<table><thead><tr>";
  for (const auto& h : t.header) s += "<th>" + esc(h) + "</th>";
  s += "</tr></thead><tbody>";
  for (const auto& row : t.rows) {
    s += "<tr>";
    for (const auto& c : row) s += "<td>" + esc(c) + "</td>";
    s += "</tr>";
  }
  return s + "</tbody></table>";
}

const char* kStyle = R"(
body { font: 15px/1.45 system-ui, sans-serif; color: #1e1e1e; margin: 2em auto; max-width: 76em; padding: 0 1.5em; }
h1 { font-size: 1.6em; } h2 { margin-top: 2em; border-bottom: 1px solid #ccc; } h3 { margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.85em; margin: 0.6em 0; }
th, td { border: 1px solid #d0d0d0; padding: 0.25em 0.5em; text-align: right; }
th { background: #f2f2f2; } td:first-child, th:first-child { text-align: left; }
.figs { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
figure { margin: 0; } figcaption { font-size: 0.8em; color: #555; max-width: 34em; }
img.px { image-rendering: pixelated; }
.bar { display: flex; justify-content: space-between; font-size: 0.8em; width: 192px; }
.swatch { display: inline-block; width: 1em; height: 1em; vertical-align: middle; margin-right: 0.3em; }
.note { color: #666; font-size: 0.9em; }
)";

}  // namespace

fs::path html_folder(const fs::path& html) {
  return html.parent_path() / html.stem();
}

void write_html(const fs::path& html, const io::Json& report, const ReportInputs& in,
                const HtmlInputs& extra, const Progress& progress) {
  const fs::path dir = html_folder(html);
  std::vector<std::string> old;
  std::error_code ec;
  if (fs::is_directory(dir, ec))
    for (const auto& e : fs::directory_iterator(dir)) old.push_back(e.path().filename().string());
  io::AtomicFolder folder(dir);
  Pictures pics(folder.stage(), html.stem().string());
  const ReportText text = report_text(report);
  const io::Json& methods = report.at("methods");
  std::ostringstream s;
  std::size_t steps = 2 + in.methods.size(), step = 0;
  const auto tick = [&](const std::string& what) {
    tl::report(progress, double(step++) / double(steps), what);
  };

  s << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>translucent "
       "report</title>"
    << "<style>" << kStyle << "</style></head><body>\n<h1>translucent report</h1>\n"
    << "<p class=\"note\">Written by sss-report " << kVersion
    << " from the manifests of the chain's tools; the same figures as report.md and "
       "report.json.</p>\n";

  // ---- Acquisition ----
  tick("acquisition");
  s << "<h2>Acquisition</h2>\n<ul>";
  for (const auto& line : text.acquisition) s << "<li>" << esc(line) << "</li>";
  s << "</ul>\n<div class=\"figs\">";
  if (!extra.white.empty()) {
    // The sample fills most of the white capture: its 99.99th percentile is white, so that
    // the sample's own variation shows.
    const exr::Image white = read_finite(extra.white);
    s << figure(
        {pics.png("white.png", render::preview_image(
                                   white, std::max(render::quantile(white.pixels, 0.9999), 1e-30))),
         "the white capture (camera view, " + std::to_string(white.width) + " x " +
             std::to_string(white.height) + " px; its 99.99th percentile shown white)",
         384, false});
  }
  double albedo_white = 0;
  cv::Mat measured_albedo;
  if (!extra.responses.empty()) {
    const auto responses = factor::load_model(extra.responses);
    check_grid(methods, responses->info().width, responses->info().height, extra.responses);
    const exr::Image a = textures::albedo_map(*responses, {});
    albedo_white = render::preview_white(a);
    measured_albedo = render::preview_image(a, albedo_white);
    s << figure({pics.png("albedo-measured.png", measured_albedo),
                 "measured albedo: each point's response summed over the grid (" +
                     std::to_string(a.width) + " x " + std::to_string(a.height) + " points)"});
  }
  std::optional<factor::Clusters> clusters;
  if (!extra.clusters.empty()) {
    clusters = factor::read_clusters(extra.clusters);
    check_grid(methods, clusters->width, clusters->height, extra.clusters);
    std::string legend;
    for (int c = 0; c < clusters->count; ++c)
      legend += "<span class=\"swatch\" style=\"background:" + css_colour(palette(std::size_t(c))) +
                "\"></span>cluster " + std::to_string(c) + " ";
    s << "<figure style=\"width:192px\"><img src=\""
      << esc(pics.png("labels.png", label_picture(*clusters, measured_albedo)))
      << "\" width=\"192\" class=\"px\" alt=\"cluster label map\"><figcaption>cluster label map ("
      << clusters->count << (clusters->count == 1 ? " cluster" : " clusters")
      << ") over the measured albedo; black: not measured<br>" << legend
      << "</figcaption></figure>";
  }
  s << "</div>\n";

  // ---- Factorisations: the numbers and the error-vs-compression plot ----
  s << "<h2>Factorisations</h2>\n" << table(text.methods) << "\n";
  for (const auto& line : text.searches) s << "<p>" << esc(line) << "</p>\n";
  if (!text.relight.rows.empty())
    s << "<h3>Relighting</h3>\n<p>" << esc(text.relight_caption) << ":</p>\n"
      << table(text.relight) << "\n";
  if (!methods.empty()) {
    plot::Plot p{"relative error against storage",
                 {"factored / original bytes", true},
                 {"relative error per response (avg)", true},
                 {}};
    bool truth = false;
    for (std::size_t i = 0; i < methods.size(); ++i) {
      const io::Json& m = methods[i];
      const double ratio = m["factored_bytes"].get<double>() / m["original_bytes"].get<double>();
      p.series.push_back({m["name"].get<std::string>(),
                          {ratio},
                          {m["rel_error"]["avg"].get<double>()},
                          palette(i),
                          false,
                          true,
                          false});
      if (!m["rel_error_vs_truth"].is_null()) {
        p.series.push_back({"",
                            {ratio},
                            {m["rel_error_vs_truth"]["avg"].get<double>()},
                            palette(i),
                            false,
                            true,
                            true});
        truth = true;
      }
    }
    s << "<div class=\"figs\">"
      << figure({pics.png("compression.png", plot::render(p)),
                 std::string(
                     "each model's average relative error against the measured responses (discs)") +
                     (truth ? " and against ground truth (rings)" : "") + ", by its size",
                 540, false});
    // Convergence: the fits that keep an error history (nmf, knmf).
    plot::Plot c{"convergence of the fits",
                 {"iteration", false},
                 {"weighted error (sum over R, G, B)", true},
                 {}};
    for (std::size_t i = 0; i < in.methods.size(); ++i) {
      const std::string schema = methods[i]["method"].get<std::string>();
      if (schema != "nmf" && schema != "knmf") continue;
      const factor::NmfModelData d = factor::read_nmf_model(in.methods[i].model);
      plot::Series series{in.methods[i].name, {}, {}, palette(i)};
      for (std::size_t k = 0; k < d.error_history.size(); ++k) {
        series.x.push_back(double(k + 1));
        series.y.push_back(d.error_history[k][0] + d.error_history[k][1] + d.error_history[k][2]);
      }
      series.markers = series.x.size() == 1;
      c.series.push_back(std::move(series));
    }
    if (!c.series.empty())
      s << figure({pics.png("convergence.png", plot::render(c)),
                   "the weighted error after each iteration; knmf's curve is its nmf start, then "
                   "its own error, "
                   "weighted otherwise: the step at the switch is not a gain",
                   540, false});
    if (clusters) {
      plot::Plot f{"radial fall-off of the cluster kernels",
                   {"distance |xo - xi| (grid texels)", false},
                   {"kernel g_c (mean over the ring)", true},
                   {}};
      const auto profiles = radial_profiles(*clusters);
      const char* names[3] = {"R", "G", "B"};
      const cv::Scalar channel[3] = {{40, 39, 214}, {44, 160, 44}, {180, 119, 31}};
      for (std::size_t k = 0; k < profiles.size(); ++k)
        for (int ch = 0; ch < 3; ++ch) {
          plot::Series series{
              "cluster " + std::to_string(k) + " " + names[ch],
              {},
              profiles[k][std::size_t(ch)],
              channel[ch] *
                  (1.0 - 0.5 * double(k) / double(std::max<std::size_t>(1, profiles.size())))};
          for (std::size_t r = 0; r < series.y.size(); ++r) series.x.push_back(double(r));
          f.series.push_back(std::move(series));
        }
      s << figure({pics.png("falloff.png", plot::render(f)),
                   "each cluster's kernel g_c by distance from the lit point, per channel (shade: "
                   "cluster); a flat "
                   "tail is the kernel's floor (eps of its peak)",
                   540, false});
    }
    s << "</div>\n";
  }

  // ---- Per model: relit pairs, error map, albedo, factors ----
  std::vector<exr::Image> maps;
  std::vector<float> all;
  for (const auto& m : in.methods) {
    maps.push_back(read_finite(evaluation_map(m.evaluation)));
    all.insert(all.end(), maps.back().pixels.begin(), maps.back().pixels.end());
  }
  // One scale for every model's map, so they compare by colour: the 99th percentile of all.
  const double top = std::max(render::quantile(all, 0.99), 1e-12);
  if (!in.methods.empty()) {
    cv::Mat ramp(1, 256, CV_8UC1);
    for (int i = 0; i < 256; ++i) ramp.at<std::uint8_t>(0, i) = std::uint8_t(i);
    cv::Mat bar;
    cv::applyColorMap(ramp, bar, cv::COLORMAP_VIRIDIS);
    pics.png("scale.png", bar);
  }
  for (std::size_t i = 0; i < in.methods.size(); ++i) {
    const MethodInput& mi = in.methods[i];
    const io::Json& m = methods[i];
    const std::string id = slug(mi.name);
    tick(mi.name);
    s << "<h2 id=\"" << esc(id) << "\">" << esc(mi.name) << "</h2>\n<p>"
      << esc(m["method"].get<std::string>()) << ", " << esc(m["ratio_text"].get<std::string>())
      << " of the measured responses' size; relative error "
      << fmt("%.4f", m["rel_error"]["avg"].get<double>()) << " on average against them"
      << (m["rel_error_vs_truth"].is_null()
              ? std::string()
              : ", " + fmt("%.4f", m["rel_error_vs_truth"]["avg"].get<double>()) +
                    " against ground truth")
      << ".</p>\n<div class=\"figs\">";
    s << "<figure style=\"width:192px\"><img src=\""
      << esc(pics.png(id + "-error.png", viridis(maps[i], top)))
      << "\" width=\"192\" class=\"px\" alt=\"" << esc(mi.name) << " error map\">"
      << "<figcaption>relative error of each point's response (sss-eval)<br><img src=\""
      << html.stem().string()
      << "/scale.png\" width=\"192\" height=\"12\" alt=\"scale\"><span "
         "class=\"bar\"><span>0</span><span>"
      << fmt("%.3g", top / 2) << "</span><span>" << fmt("%.3g", top)
      << "+</span></span></figcaption></figure>";
    const auto model = factor::load_model(mi.model);
    const exr::Image albedo = textures::albedo_map(*model, {});
    s << figure(
        {pics.png(id + "-albedo.png",
                  render::preview_image(
                      albedo, albedo_white > 0 ? albedo_white : render::preview_white(albedo))),
         "albedo" + std::string(albedo_white > 0 ? " (on the measured albedo's scale)" : "")});
    s << "</div>\n";

    // Relit pairs: sss-eval's previews, listed in its manifest.
    if (!m["relight"].is_null()) {
      std::map<std::string, fs::path> previews;
      for (const auto& o : io::manifest_outputs(evaluation_manifest(mi.evaluation), "evaluation"))
        if (fs::path(o).extension() == ".png") previews[fs::path(o).filename().string()] = o;
      s << "<h3>" << esc(mi.name) << " relit</h3>\n";
      bool any = false;
      std::string missing;
      std::string measured, modelled;
      for (const auto& p : m["relight"]["projections"]) {
        const std::string name = p["name"].get<std::string>();
        const auto ref = previews.find(name + "-reference.png"),
                   mod = previews.find(name + "-model.png");
        if (ref == previews.end() || mod == previews.end() || !fs::exists(ref->second) ||
            !fs::exists(mod->second)) {
          missing += (missing.empty() ? "" : ", ") + name;
          continue;
        }
        any = true;
        measured += figure({pics.copy(id + "-" + slug(name) + "-measured.png", ref->second),
                            name + ": measured", 160});
        modelled += figure({pics.copy(id + "-" + slug(name) + "-model.png", mod->second),
                            name + ": " + mi.name + ", relative error " +
                                fmt("%.4f", p["relative_error"].get<double>()),
                            160});
      }
      if (any)
        s << "<p class=\"note\">The sample rendered from the measured responses (top) and from the "
             "model (below) "
             "under each projection, each pair on one scale.</p>\n"
          << "<div class=\"figs\">" << measured << "</div>\n<div class=\"figs\">" << modelled
          << "</div>\n";
      if (!missing.empty())
        s << "<p class=\"note\">No relit previews for " << esc(missing)
          << ": sss-eval was run without --relight-dir, or its files moved.</p>\n";
    }

    // Factors.
    try {
      const textures::TextureSet set = textures::model_textures(mi.model);
      std::string figs;
      std::map<std::string, int> shown;
      bool any_signed = false;
      for (const auto& t : set.textures) {
        if (t.role != "F" && t.role != "H" && t.role != "V" && t.role != "f" && t.role != "v")
          continue;
        if (shown[t.role]++ >= 4) continue;
        bool is_signed = false;
        const cv::Mat pic = channel_strip(t.image, &is_signed);
        any_signed = any_signed || is_signed;
        const std::string base = fs::path(t.file).stem().string();
        figs += figure({pics.png(id + "-" + base + ".png", pic),
                        t.role + "_" + std::to_string(t.index) + ": R | G | B",
                        t.image.width > 2 * t.image.height ? 480 : 240});
      }
      if (!figs.empty())
        s << "<h3>" << esc(mi.name)
          << " factors</h3>\n<p class=\"note\">The first terms (at most four of each), "
          << "each channel apart, on its own scale"
          << (any_signed ? "; signed ones with grey at 0" : "")
          << ". F, f: over the lit points; H: over the exit points; V, v: kernels over the offset "
             "xo - xi.</p>\n"
          << "<div class=\"figs\">" << figs << "</div>\n";
    } catch (const Error& e) {
      s << "<p class=\"note\">No factor pictures: " << esc(e.what()) << "</p>\n";
    }
  }
  tick("writing");
  s << "</body></html>\n";
  folder.commit(folder.stale(old));
  io::write_file_atomic(html, s.str());
  tl::report(progress, 1.0, "done");
}

}  // namespace tl::reports
