// psf-fit: the blur of the projector-camera system (the camera's point spread and the
// projector's defocus) from the HDR mosaics of the dot patterns on the white cover; writes
// psf.json (psf/1, which is its own manifest) for extract-responses.
#include <chrono>
#include <filesystem>
#include <map>

#include "acquire/patterns.h"
#include "camera/cfa.h"
#include "cli/tool.h"
#include "geometry/homography.h"
#include "geometry/psf_fit.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  psf-fit --patterns patterns/patterns.json --homography calib/homography.json --images hdr "
    "\\\n"
    "      -o calib/psf.json\n"
    "      every dots-* pattern's flat-fielded HDR mosaic from hdr/<id>.exr\n"
    "  psf-fit --patterns p/patterns.json --homography h.json dots-0=hdr/dots-0.exr -o psf.json\n"
    "      named captures of some of the dot patterns\n"
    "  psf-fit ... --no-halo --no-defocus -o psf.json\n"
    "      a single Gaussian (its sigma and growth towards the corners)\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool(
      "psf-fit",
      "Estimate the blur of the projector-camera system (camera point spread: core, growth "
      "towards the corners, halo; projector defocus) from the HDR mosaics of the dot "
      "patterns on the white cover, under homography-fit's mapping.",
      kExamples);
  fs::path patterns_path, homography_path, images_dir;
  std::vector<std::string> args;
  geometry::PsfFitOptions opt;
  bool no_halo = false, no_growth = false, no_defocus = false;
  tool.describe_output("Output psf.json (psf/1)", "psf.json");
  tool.option("--patterns", patterns_path, "The pattern set's patterns.json")->required();
  tool.option("--homography", homography_path, "homography.json from homography-fit")->required();
  tool.option(
      "--images", images_dir,
      "Folder of the HDR mosaics (hdr-merge, black-subtracted and flat-fielded), <id>.exr per "
      "dots pattern");
  tool.app().add_option("captures", args, "ID=FILE: the HDR mosaic of one dots pattern");
  tool.option("--max-dots", opt.max_dots, "Dots fitted, spread over the frame", 8, 100000);
  tool.option("--max-iterations", opt.max_iterations, "Iterations of the fit", 1, 10000);
  tool.option("--max-residual", opt.max_residual,
              "Largest relative RMS residual accepted (above it the fit is an error)");
  tool.flag("--no-halo", no_halo, "Fit no halo (a core alone)");
  tool.flag("--no-growth", no_growth, "Keep the core's sigma the same over the frame");
  tool.flag("--no-defocus", no_defocus, "Fit no projector defocus");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    opt.fit_halo = !no_halo;
    opt.fit_growth = !no_growth;
    opt.fit_defocus = !no_defocus;
    if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
    const fs::path out = tool.standard().output;
    io::check_output(out, tool.standard().overwrite, {patterns_path, homography_path});
    const acquire::PatternSet set = acquire::pattern_set_from_json(
        io::read_manifest(patterns_path, "patterns"), patterns_path.string());
    const geometry::Calibration cal = geometry::read_calibration(homography_path);
    if (cal.projector != set.projector)
      throw Error("the homography is for a " + to_string(cal.projector) +
                      " projector, the patterns for " + to_string(set.projector),
                  "fit the homography with this pattern set");
    const auto files = acquire::dot_captures(set, args, images_dir, "dots-0=hdr/dots-0.exr");

    io::Manifest m = tool.manifest("psf/1");
    m.add_input(patterns_path);
    m.add_input(homography_path);
    std::vector<geometry::DotCapture> dots;
    for (const auto& [id, file] : files) {
      if (!fs::exists(file))
        throw Error(
            "the capture of " + quote(id) + ", " + quote(file.string()) + ", does not exist",
            "merge it with hdr-merge first, or pass ID=FILE for the captures you have");
      const exr::Image img = exr::read(file);
      if (img.channels != 1)
        throw Error(quote(file.string()) + " has " + std::to_string(img.channels) +
                        " channels; the fit reads the HDR mosaic (one channel)",
                    "pass hdr-merge's output, not the demosaiced image");
      if (img.width != cal.camera.w || img.height != cal.camera.h)
        throw Error(quote(file.string()) + " is " + to_string(Size{img.width, img.height}) +
                        ", the homography's camera is " + to_string(cal.camera),
                    "use captures and a homography from the same camera");
      const auto cfa = img.attributes.find("cfa");
      geometry::DotCapture d;
      d.pattern = &set.find(id);
      d.cfa = cfa == img.attributes.end() ? camera::Cfa::kMono : camera::parse_cfa(cfa->second);
      d.mosaic = cv::Mat(img.height, img.width, CV_32FC1);
      std::copy(img.pixels.begin(), img.pixels.end(), d.mosaic.ptr<float>());
      d.name = file.string();
      dots.push_back(std::move(d));
      m.add_input(file);
    }
    const geometry::PsfFit fit = geometry::fit_psf(dots, cal, opt);

    io::Json fields;
    geometry::to_json(geometry::PsfModel{fit.psf, fit.defocus_px}, fields);
    for (auto& [k, v] : fields.items()) m[k] = v;
    m["camera"] = {cal.camera.w, cal.camera.h};
    m["projector"] = {cal.projector.w, cal.projector.h};
    m.stats() = {{"dots", fit.dots},
                 {"pixels", fit.pixels},
                 {"residual", fit.residual},
                 {"noise_floor", fit.noise_floor},
                 {"iterations", fit.iterations},
                 {"camera_px_per_projector_px", fit.scale},
                 {"width_centre_px", fit.width_centre_px},
                 {"width_corner_px", fit.width_corner_px}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.write(out);
    char line[240];
    std::snprintf(
        line, sizeof line,
        "%s: core sigma %.3f px (x%.2f in the corners), halo %.3f at %.2f px, defocus %.3f "
        "projector px; width %.3f / %.3f px; residual %.4f (noise %.4f), %d dots",
        out.string().c_str(), fit.psf.sigma_px, 1 + fit.psf.growth, fit.psf.halo_weight,
        fit.psf.halo_sigma_px, fit.defocus_px, fit.width_centre_px, fit.width_corner_px,
        fit.residual, fit.noise_floor, fit.dots);
    tool.note(line);
  });
}
