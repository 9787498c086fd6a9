// tl-rig-capture: captures of a pattern set through the virtual rig, as EXRs in the state
// extract-responses and homography-fit expect (HDR, black-subtracted, flat-fielded,
// demosaiced), made with the crude merge of tests/support/crude_hdr.h.
// Test support only: built into build/test-bin, not installed, not a tool.
//
//   tl-rig-capture capture --rig R --patterns P -o DIR [--scene cover|sample]
//                          [--kind dots|grid|white|all] [--seed N] [--noise-free]
//       DIR/<id>.exr for every pattern of the kind
//   tl-rig-capture check-homography --rig R FILE
//       RMS distance (camera pixels) between FILE's homography and the rig's over a 17x17
//       grid of the projector ROI
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "acquire/patterns.h"
#include "demosaic/demosaic.h"
#include "geometry/homography.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "support/crude_hdr.h"
#include "sim/rig.h"
#include "sim/virtual_rig.h"
#include "util/error.h"

using namespace tl;
namespace fs = std::filesystem;

namespace {

void capture(const fs::path& rig_path, const fs::path& patterns, const fs::path& dir,
             const std::string& scene, const std::string& kind, std::uint64_t seed, bool noise_free) {
  const sim::RigOptions opt = sim::read_rig(rig_path);
  const acquire::PatternSet set =
      acquire::pattern_set_from_json(io::read_manifest(patterns, "patterns"), patterns.string());
  sim::VirtualRig rig(opt, seed);
  const auto& black_p = set.find("black");
  const auto& white_p = set.find("white");
  rig.set_scene(sim::SceneKind::kCover);
  auto rate_of = [&](const acquire::Pattern& p) -> cv::Mat {
    if (!noise_free) return test_support::capture_rate(rig, acquire::render_pattern(set, p));
    rig.show(acquire::render_pattern(set, p));
    return rig.expected_rate();
  };
  const cv::Mat flat = rate_of(white_p) - rate_of(black_p);
  rig.set_scene(sim::parse_scene_kind(scene));
  const cv::Mat black = rate_of(black_p);
  fs::create_directories(dir);
  for (const auto& p : set.patterns) {
    const bool take = kind == "all" || kind == acquire::kind_name(p.kind);
    if (!take || p.kind == acquire::PatternKind::kBlack) continue;
    const exr::Image img = test_support::flat_fielded_rgb(rate_of(p), black, flat, opt.camera.cfa);
    exr::write(dir / (p.id + ".exr"), img);
  }
}

double check_homography(const fs::path& rig_path, const fs::path& file) {
  const sim::RigOptions opt = sim::read_rig(rig_path);
  const geometry::Calibration c = geometry::read_calibration(file);
  return camera::compare_mappings(c, opt.mapping(), opt.geometry.effective_roi(opt.projector.resolution)).rms_px;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Virtual-rig captures for the translucent CLI suites", "tl-rig-capture");
  app.require_subcommand(1);
  std::string rig, patterns, out, scene = "cover", kind = "all", file;
  std::uint64_t seed = 1;
  bool noise_free = false;
  auto* cap = app.add_subcommand("capture", "Write flat-fielded RGB captures of a pattern set");
  cap->add_option("--rig", rig)->required();
  cap->add_option("--patterns", patterns)->required();
  cap->add_option("-o", out)->required();
  cap->add_option("--scene", scene);
  cap->add_option("--kind", kind)->check(CLI::IsMember({"dots", "grid", "white", "all"}));
  cap->add_option("--seed", seed);
  cap->add_flag("--noise-free", noise_free);
  auto* chk = app.add_subcommand("check-homography", "RMS error of a homography file vs the rig's");
  chk->add_option("--rig", rig)->required();
  chk->add_option("file", file)->required();
  CLI11_PARSE(app, argc, argv);
  try {
    if (*cap) capture(rig, patterns, out, scene, kind, seed, noise_free);
    if (*chk) std::printf("%.6f\n", check_homography(rig, file));
  } catch (const Error& e) {
    std::cerr << "tl-rig-capture: error: " << e.message() << "\n";
    return 1;
  }
  return 0;
}
