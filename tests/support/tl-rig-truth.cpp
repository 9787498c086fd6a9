// tl-rig-truth: the virtual rig's noise-free truth for one pattern, in the units of the
// acquisition front end, and a comparison of a pipeline's output against it
// (sim/virtual_rig.h and docs/rig.md, "Truth", define every quantity).
// Test support only: built into build/test-bin, not installed, not a tool.
//
//   tl-rig-truth render --rig R --patterns P --pattern ID --what W [W...] -o DIR
//                       [--scene cover|sample] [--truth responses.h5]
//       DIR/<W>.exr for each W:
//           signal       mosaic (Y, cfa), DN/s: what hdr-merge --black gives
//           background   mosaic (Y, cfa), DN/s: what black-level's mean estimates
//           flat         mosaic (Y, cfa), DN/s: the black-subtracted flat (white on the cover)
//           flat-fielded RGB: what hdr-merge --black --flat | demosaic gives, per channel
//           flat-fielded-mosaic  the same at each pixel's own colour (Y, cfa)
//   tl-rig-truth compare GOT.exr TRUTH.exr [--above F] [--border N] [--smooth T] [--sites]
//                        [--cfa RGGB]
//       prints "median=<m> p95=<p> pixels=<n> bias=<b>" (absolute relative errors, and the
//       median signed one, over the values whose truth
//       exceeds F (0.01) times its maximum, N (0) pixels from the borders). --smooth T keeps
//       only the pixels where Malvar demosaicing of TRUTH's own mosaic (layout
//       --cfa, RGGB) returns TRUTH within a relative T on every channel:
//       where the truth is smooth enough for the interpolation to be exact. --sites keeps,
//       at each pixel, only the colour the CFA sampled there (what demosaicing keeps).
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "acquire/patterns.h"
#include "demosaic/demosaic.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "sim/rig.h"
#include "sim/virtual_rig.h"
#include "support/relative_error.h"
#include "util/error.h"

using namespace tl;
namespace fs = std::filesystem;

namespace {

exr::Image image_of(const cv::Mat& m, camera::Cfa cfa) {
  exr::Image img(m.cols, m.rows, m.channels());
  const cv::Mat c = m.isContinuous() ? m : m.clone();
  std::copy(c.ptr<float>(), c.ptr<float>() + img.pixels.size(), img.pixels.begin());
  if (img.channels == 1) img.attributes["cfa"] = camera::cfa_name(cfa);
  img.attributes["units"] = img.channels == 1 ? "DN/s" : "flat-fielded DN/s";
  return img;
}

cv::Mat mosaic_of(const cv::Mat& rgb, camera::Cfa cfa) {
  cv::Mat out(rgb.rows, rgb.cols, CV_32FC1);
  const cv::Mat c = rgb.isContinuous() ? rgb : rgb.clone();
  demosaic::mosaic(c.ptr<float>(), rgb.cols, rgb.rows, cfa, out.ptr<float>());
  return out;
}

void render(const fs::path& rig_path, const fs::path& patterns, const std::string& id,
            const std::string& scene, const fs::path& truth, const std::vector<std::string>& what,
            const fs::path& dir) {
  const sim::RigOptions opt = sim::read_rig(rig_path);
  const acquire::PatternSet set =
      acquire::pattern_set_from_json(io::read_manifest(patterns, "patterns"), patterns.string());
  sim::VirtualRig rig(opt, 1);
  if (!truth.empty()) rig.set_responses(truth);
  if (!scene.empty()) rig.set_scene(sim::parse_scene_kind(scene));
  rig.show(acquire::render_pattern(set, set.find(id)));
  const camera::Cfa cfa = opt.camera.cfa;
  fs::create_directories(dir);
  for (const std::string& w : what) {
    cv::Mat m;
    if (w == "signal") m = rig.signal_rate();
    if (w == "background") m = rig.background_rate();
    if (w == "flat") m = rig.flat_rate();
    if (w == "flat-fielded") m = sim::flat_fielded_radiance(rig);
    if (w == "flat-fielded-mosaic") m = mosaic_of(sim::flat_fielded_radiance(rig), cfa);
    exr::write(dir / (w + ".exr"), image_of(m, cfa));
  }
}

std::vector<std::uint8_t> smooth_mask(const exr::Image& truth, camera::Cfa cfa, double tol) {
  std::vector<float> mosaic(std::size_t(truth.width) * truth.height);
  demosaic::mosaic(truth.pixels.data(), truth.width, truth.height, cfa, mosaic.data());
  std::vector<float> ideal(truth.pixels.size());
  demosaic::demosaic(mosaic.data(), truth.width, truth.height, cfa, ideal.data());
  std::vector<std::uint8_t> use(truth.pixels.size(), 0);
  for (std::size_t p = 0; p < use.size(); p += 3) {
    bool ok = true;
    for (int c = 0; c < 3; ++c)
      ok = ok && std::abs(ideal[p + c] - truth.pixels[p + c]) <= tol * truth.pixels[p + c];
    use[p] = use[p + 1] = use[p + 2] = ok;
  }
  return use;
}

void compare(const fs::path& got_path, const fs::path& truth_path, double above, int border,
             double smooth, bool sites, const std::string& cfa_name) {
  const exr::Image got = exr::read(got_path), truth = exr::read(truth_path);
  if (got.width != truth.width || got.height != truth.height || got.channels != truth.channels)
    throw Error(got_path.string() + " and " + truth_path.string() + " differ in size or channels",
                "compare images of one camera and layout");
  std::vector<std::uint8_t> use(truth.pixels.size(), 1);
  if (sites) {
    if (truth.channels != 3) throw Error("--sites needs RGB images", "compare demosaiced images");
    const camera::Cfa cfa = camera::parse_cfa(cfa_name);
    for (int y = 0; y < truth.height; ++y)
      for (int x = 0; x < truth.width; ++x)
        for (int c = 0; c < 3; ++c)
          use[(std::size_t(y) * truth.width + x) * 3 + c] = c == camera::cfa_channel(cfa, x, y);
  }
  if (smooth > 0) {
    if (truth.channels != 3) throw Error("--smooth needs RGB images", "compare demosaiced images");
    const std::vector<std::uint8_t> keep = smooth_mask(truth, camera::parse_cfa(cfa_name), smooth);
    for (std::size_t i = 0; i < use.size(); ++i) use[i] = use[i] && keep[i];
  }
  for (int y = 0; y < truth.height; ++y)
    for (int x = 0; x < truth.width; ++x)
      if (x < border || y < border || x >= truth.width - border || y >= truth.height - border)
        for (int c = 0; c < truth.channels; ++c)
          use[(std::size_t(y) * truth.width + x) * truth.channels + c] = 0;
  const test_support::RelativeErrors e =
      test_support::relative_errors(got.pixels, truth.pixels, use, above);
  std::printf("median=%.6f p95=%.6f pixels=%zu bias=%.6f\n", e.median, e.p95, e.pixels, e.bias);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("The virtual rig's noise-free truth for the translucent CLI suites", "tl-rig-truth");
  app.require_subcommand(1);
  std::string rig, patterns, pattern, scene, truth, out, got, ref, cfa = "RGGB";
  std::vector<std::string> what;
  double above = 0.01, smooth = 0;
  int border = 0;
  bool sites = false;
  auto* ren = app.add_subcommand("render", "Write the rig's truth for one pattern as EXRs");
  ren->add_option("--rig", rig)->required();
  ren->add_option("--patterns", patterns)->required();
  ren->add_option("--pattern", pattern)->required();
  ren->add_option("--scene", scene);
  ren->add_option("--truth", truth);
  ren->add_option("--what", what)
      ->required()
      ->check(
          CLI::IsMember({"signal", "background", "flat", "flat-fielded", "flat-fielded-mosaic"}));
  ren->add_option("-o", out)->required();
  auto* cmp = app.add_subcommand("compare", "Relative errors of an image against the truth");
  cmp->add_option("got", got)->required();
  cmp->add_option("truth", ref)->required();
  cmp->add_option("--above", above);
  cmp->add_option("--border", border);
  cmp->add_option("--smooth", smooth);
  cmp->add_flag("--sites", sites);
  cmp->add_option("--cfa", cfa);
  CLI11_PARSE(app, argc, argv);
  try {
    if (*ren) render(rig, patterns, pattern, scene, truth, what, out);
    if (*cmp) compare(got, ref, above, border, smooth, sites, cfa);
  } catch (const Error& e) {
    std::cerr << "tl-rig-truth: error: " << e.message() << "\n";
    return 1;
  }
  return 0;
}
