#pragma once
// A virtual-rig scene for extract-responses' test and benchmark: ground-truth responses of a
// material sample, the grid-pattern captures of that sample through a rig (crude HDR merge of
// tests/support/crude_hdr.h, flat-fielded, demosaiced) and the white cover's capture, with the
// rig's true mapping.

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <unistd.h>

#include "acquire/patterns.h"
#include "geometry/homography.h"
#include "io/exr.h"
#include "responses/extract.h"
#include "support/crude_hdr.h"
#include "sim/material.h"
#include "sim/rig.h"
#include "sim/truth.h"
#include "sim/virtual_rig.h"

namespace tl::fixture {

namespace fs = std::filesystem;

inline fs::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

struct SceneOptions {
  std::string material = "marble";  // examples/materials/<material>.json
  std::string rig = "small";        // examples/rigs/<rig>.json
  std::string preset = "small";     // the material's preset (pixel pitch)
  int roi_x = 96, roi_y = 64, size = 64;  // the sample's projector ROI (size x size)
  int kernel_size = 15, spacing = 15;
  std::uint64_t seed = 5;
  // Changes to the rig before it is built (e.g. psf_sigma_px = 0 or another scale).
  std::function<void(sim::RigOptions&)> edit;
};

struct Scene {
  fs::path dir, truth;
  acquire::PatternSet set;
  geometry::Calibration cal;
  sim::RigOptions rig;
  std::map<std::string, exr::Image> images;  // grid captures and "white"
  ~Scene() {
    std::error_code ec;
    if (!dir.empty()) fs::remove_all(dir, ec);
  }
};

inline void capture(const SceneOptions& o, Scene& s) {
  static int counter = 0;
  s.dir = fs::temp_directory_path() /
          ("tl-extract-" + o.material + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
  fs::create_directories(s.dir);
  sim::Material m = sim::load_material(source_dir() / "examples/materials" / (o.material + ".json"), o.preset);
  m.width = m.height = o.size;
  m.kernel_size = o.kernel_size;
  s.truth = s.dir / "truth.h5";
  sim::TruthOptions topt;
  topt.origin_x = o.roi_x;
  topt.origin_y = o.roi_y;
  sim::write_truth(m, s.truth, topt);

  s.rig = sim::read_rig(source_dir() / "examples/rigs" / (o.rig + ".json"));
  if (o.edit) o.edit(s.rig);
  s.rig.scene.responses = s.truth;
  s.rig.geometry.roi = {o.roi_x, o.roi_y, o.size, o.size};
  acquire::PatternOptions popt;
  popt.projector = s.rig.projector.resolution;
  popt.roi = {o.roi_x, o.roi_y, o.size, o.size};
  popt.spacing = o.spacing;
  popt.dot_spacing = 13;
  s.set = acquire::plan_patterns(popt);
  sim::VirtualRig rig(s.rig, o.seed);
  s.cal = s.rig.mapping();
  rig.set_scene(sim::SceneKind::kCover);
  const cv::Mat white = test_support::capture_rate(rig, acquire::render_pattern(s.set, s.set.find("white")));
  const cv::Mat black_cover = test_support::capture_rate(rig, acquire::render_pattern(s.set, s.set.find("black")));
  const cv::Mat flat = white - black_cover;
  s.images["white"] = test_support::flat_fielded_rgb(white, black_cover, flat, s.rig.camera.cfa);
  rig.set_scene(sim::SceneKind::kSample);
  const cv::Mat black = test_support::capture_rate(rig, acquire::render_pattern(s.set, s.set.find("black")));
  for (const auto& p : s.set.patterns)
    if (p.kind == acquire::PatternKind::kGrid)
      s.images[p.id] = test_support::flat_fielded_rgb(test_support::capture_rate(rig, acquire::render_pattern(s.set, p)), black,
                                             flat, s.rig.camera.cfa);
}

// Extracts the scene's responses with `opt` (K, gains from the white cover of albedo
// cover_albedo filled in) and compares them with the truth.
inline responses::Comparison extract_and_compare(const Scene& s, responses::ExtractOptions opt,
                                                 responses::ExtractStats* stats_out = nullptr) {
  opt.kernel_size = s.set.spacing < opt.kernel_size || opt.kernel_size == 0 ? s.set.spacing : opt.kernel_size;
  // The cover's albedo is the reference white: responses come out as Rd.
  const auto white = responses::mean_white(s.images.at("white"), s.cal, s.set.roi);
  opt.white_balance = responses::white_balance_gains(white, s.rig.scene.cover_albedo);
  const fs::path out = s.dir / "measured.h5";
  {
    responses::Writer w(out, responses::extract_info(s.set, opt));
    const responses::ExtractStats st = responses::extract_responses(
        s.set, s.cal, [&](const acquire::Pattern& p) { return s.images.at(p.id); }, w, opt);
    if (stats_out) *stats_out = st;
    w.commit();
  }
  return responses::compare(responses::Reader(out), responses::Reader(s.truth));
}

}  // namespace tl::fixture
