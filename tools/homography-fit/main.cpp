// homography-fit: the projector -> camera mapping (homography and lens distortion) from captures
// of the dot patterns on the white cover; writes homography.json (homography/2, which is its
// own manifest).
#include <chrono>
#include <filesystem>
#include <map>

#include "acquire/patterns.h"
#include "cli/tool.h"
#include "geometry/dots.h"
#include "geometry/homography.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  homography-fit --patterns patterns/patterns.json --images rgb -o calib/homography.json\n"
    "      every dots-* pattern's capture from rgb/<id>.exr\n"
    "  homography-fit --patterns patterns/patterns.json dots-0=a.exr dots-2=b.exr -o h.json\n"
    "      named captures of some of the dot patterns\n"
    "  homography-fit --patterns p/patterns.json --images rgb --lens none -o h.json\n"
    "      a pinhole (homography only), for a lens known to be free of distortion\n"
    "  rig-sim camera rig.json --homography h.json -o camera-error.json\n"
    "      on a virtual rig: the fit's error against the rig's true mapping\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("homography-fit",
                 "Fit the projector -> camera homography to captures of the dot calibration "
                 "patterns on the white cover.",
                 kExamples);
  fs::path patterns_path, images_dir;
  std::string lens = "brown";
  std::vector<std::string> args;
  geometry::FitOptions fit_opt;
  geometry::MatchOptions match_opt;
  tool.describe_output("Output homography.json (homography/2)", "homography.json");
  tool.option("--patterns", patterns_path, "The pattern set's patterns.json")->required();
  tool.option("--images", images_dir, "Folder of the captures, <id>.exr per dots pattern");
  tool.app().add_option("captures", args, "ID=FILE: the capture of one dots pattern (EXR, RGB or Y)");
  tool.option("--ransac-px", fit_opt.ransac_px, "RANSAC inlier threshold, camera pixels");
  tool.option("--huber-px", fit_opt.huber_px, "Huber loss scale of the refinement, camera pixels");
  tool.option("--min-points", fit_opt.min_points, "Fewest matched dots accepted", 4, 1 << 20);
  tool.option("--gate", match_opt.gate, "Matching gate, fraction of the dot spacing");
  tool.option("--lens", lens,
              "Lens distortion fitted with the homography: brown (k1, k2, p1, p2), radial (k1, k2) "
              "or none (a pinhole)");
  tool.option("--max-rms-px", fit_opt.max_rms_px,
              "Largest RMS residual accepted, camera pixels (above it the fit is an error)");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    if (!(match_opt.gate > 0 && match_opt.gate < 0.5))
      throw UsageError("--gate must be in (0, 0.5), got " + std::to_string(match_opt.gate));
    try {
      fit_opt.lens = geometry::parse_lens_model(lens);
    } catch (const Error& e) {
      throw UsageError(std::string("--lens: ") + e.what(), "use none, radial or brown");
    }
    if (std::string why; !fit_opt.IsValid(&why)) throw UsageError(why);
    const fs::path out = tool.standard().output;
    io::check_output(out, tool.standard().overwrite, {patterns_path});
    const io::Json pdoc = io::read_manifest(patterns_path, "patterns");
    const acquire::PatternSet set = acquire::pattern_set_from_json(pdoc, patterns_path.string());
    const auto files = acquire::dot_captures(set, args, images_dir, "dots-0=rgb/dots-0.exr");

    io::Manifest m = tool.manifest("homography/2");
    m.add_input(patterns_path);
    std::vector<geometry::PatternMatch> matches;
    Size camera{};
    for (const auto& [id, file] : files) {
      if (!fs::exists(file))
        throw Error("the capture of " + quote(id) + ", " + quote(file.string()) + ", does not exist",
                    "demosaic it first, or pass ID=FILE for the captures you have");
      const exr::Image img = exr::read(file);
      if (camera.w == 0) camera = {img.width, img.height};
      if (camera != Size{img.width, img.height})
        throw Error(quote(file.string()) + " is " + to_string(Size{img.width, img.height}) +
                        ", the other captures are " + to_string(camera),
                    "pass captures from one camera");
      m.add_input(file);
      matches.push_back(geometry::match_dots(set.find(id), geometry::luminance(img), match_opt));
    }
    const geometry::HomographyFit fit = geometry::fit_homography(matches, set.projector, camera, fit_opt);

    io::Json fields;
    geometry::to_json(fit.mapping, fields);
    for (auto& [k, v] : fields.items()) m[k] = v;
    io::Json per = io::Json::array();
    for (std::size_t k = 0; k < fit.patterns.size(); ++k) {
      const auto& p = fit.patterns[k];
      per.push_back({{"id", p.id}, {"expected", p.expected}, {"detected", matches[k].detected},
                     {"rejected", matches[k].rejected}, {"matched", p.total}, {"inliers", p.inliers}});
    }
    m.stats() = {{"rms_px", fit.rms_px}, {"p95_px", fit.p95_px}, {"max_px", fit.max_px},
                 {"inliers", fit.inliers}, {"total", fit.total}, {"lens", lens},
                 {"ceres_iterations", fit.ceres_iterations}, {"patterns", per}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.write(out);
    char line[160];
    std::snprintf(line, sizeof line, "%s: %d/%d dots, RMS %.4f px, max %.4f px", out.string().c_str(),
                  fit.inliers, fit.total, fit.rms_px, fit.max_px);
    tool.note(line);
  });
}
