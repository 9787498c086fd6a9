// extract-responses: the measured Rd from the grid-pattern captures, rectified through the
// homography into projector (sample) space and white balanced (Peers et al. 2006, section 4);
// writes responses.h5 (responses/1) and its manifest.
#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>

#include "acquire/patterns.h"
#include "cli/parse.h"
#include "cli/tool.h"
#include "geometry/homography.h"
#include "geometry/psf_fit.h"
#include "io/atomic.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "responses/defocus.h"
#include "responses/extract.h"
#include "responses/responses.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  extract-responses --patterns patterns/patterns.json --homography calib/homography.json \\\n"
    "      --images rgb --white rgb/white.exr --reference 0.8 -o responses.h5\n"
    "      every grid pattern's capture from rgb/<id>.exr, balanced so the white cover of\n"
    "      albedo 0.8 reads 0.8\n"
    "  extract-responses ... --gains 1.02,1,1.21 -K 15 -o responses.h5\n"
    "      gains given by hand\n"
    "  rig-sim responses-error responses.h5 truth.h5 -o responses-error.json\n"
    "      on a virtual rig: the result against rig-sim truth (a comparison step)\n";

// "r,g,b" or one value for all three channels; each positive and finite.
std::array<double, 3> parse_rgb(const std::string& text, const std::string& what) {
  std::vector<double> v;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = text.find(',', start);
    v.push_back(cli::parse_double(text.substr(start, comma - start), what));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  if (v.size() == 1) v = {v[0], v[0], v[0]};
  if (v.size() != 3) throw UsageError(what + ": expected R,G,B or one value, got " + quote(text));
  for (double x : v)
    if (!(x > 0)) throw UsageError(what + ": values must be positive, got " + quote(text));
  return {v[0], v[1], v[2]};
}

// The largest odd kernel a grid spacing allows: neighbouring lit points stay out of a window.
int default_kernel(int spacing) { return spacing % 2 ? spacing : spacing - 1; }

// Every grid pattern's capture, <dir>/<id>.exr, checked to exist before any work.
std::vector<fs::path> grid_images(const acquire::PatternSet& set, const fs::path& dir) {
  std::vector<fs::path> files, missing;
  for (const auto& p : set.patterns)
    if (p.kind == acquire::PatternKind::kGrid) {
      files.push_back(dir / (p.id + ".exr"));
      if (!fs::exists(files.back())) missing.push_back(files.back());
    }
  if (!missing.empty())
    throw Error("the capture of grid pattern " + quote(missing.front().stem().string()) + ", " +
                    quote(missing.front().string()) + ", does not exist" +
                    (missing.size() > 1 ? " (" + std::to_string(missing.size()) + " captures missing)"
                                        : std::string()),
                "demosaic every grid pattern's HDR image into " + quote(dir.string()) +
                    " as <pattern-id>.exr");
  return files;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("extract-responses",
                 "Extract the measured responses Rd(xi, xo) from the grid-pattern captures: "
                 "each lit projector pixel's K x K window of exit pixels, resampled from the "
                 "camera image through the homography, white balanced.",
                 kExamples);
  fs::path patterns_path, homography_path, images_dir = "rgb", white_path;
  std::string reference_text = "1", gains_text;
  int memory_mb = 2048;
  responses::ExtractOptions opt;
  responses::DefocusOptions defocus;
  tool.describe_output("Output responses.h5 (responses/1; a manifest is written beside it as .json)");
  tool.option("--patterns", patterns_path, "The pattern set's patterns.json")->required();
  tool.option("--homography", homography_path, "homography.json from homography-fit")->required();
  tool.option("--images", images_dir, "Folder of the demosaiced captures, <pattern-id>.exr");
  tool.option("-K,--kernel-size", opt.kernel_size,
              "Kernel size K, odd, at most the grid spacing (0: the largest that fits)", 0, 4095);
  tool.option("--supersample", opt.supersample, "Samples per exit pixel and axis (1: its centre)",
              1, 16);
  tool.option("--pixel-pitch", opt.pixel_pitch_mm, "Size of a projector pixel on the sample, mm");
  tool.option("--memory-mb", memory_mb,
              "Budget for buffered output rows, MB (the defocus correction holds one copy of the "
              "rows in flight; when they do not all fit, each block re-reads the rows its lines "
              "reach, and a small budget multiplies the time: a note says so)",
              1, 1 << 20);
  auto* white = tool.option("--white", white_path,
                            "The white pattern's capture on the white cover, processed as the "
                            "grid captures: white balance maps it to --reference");
  auto* reference = tool.option("--reference", reference_text,
                                "Reference white R,G,B (or one value): the cover's albedo");
  auto* gains = tool.option("--gains", gains_text, "White balance gains R,G,B given by hand");
  std::string method = "invert", cfa_text = "auto";
  tool.option("--method", method,
              "invert: fit each response to the camera model (docs/extract.md); resample: the "
              "footprint-averaged values only")
      ->check(CLI::IsMember({"invert", "resample"}));
  fs::path psf_path;
  double psf_sigma = -1;
  tool.option("--psf", psf_path,
              "psf.json from psf-fit: the system's blur the inversion undoes (without it, or "
              "--psf-sigma, the pixel box only)");
  tool.option("--psf-sigma", psf_sigma,
              "Override: a single Gaussian of this sigma in camera pixels instead of --psf's model "
              "(0: the pixel box only)");
  std::string defocus_mode = "undo";
  tool.option("--defocus", defocus_mode,
              "undo: take --psf's projector defocus out of the responses (the light that entered "
              "beside each lit point, carried by its neighbours' responses: docs/extract.md); "
              "keep: leave it in")
      ->check(CLI::IsMember({"undo", "keep"}));
  std::string beyond_text = "sample";
  tool.option("--beyond-roi", beyond_text,
              "What the defocused light past the ROI's edge lands on: sample (the sample goes "
              "on past the ROI) or nothing (the sample ends at the ROI's edge)")
      ->check(CLI::IsMember({"sample", "nothing"}));
  tool.option("--cfa", cfa_text,
              "Mosaic layout the captures were demosaiced from (auto: their source_cfa attribute)");
  std::string solver_text = "auto";
  tool.option("--solver", solver_text,
              "How the inversion is solved: pattern (all points of a grid pattern at once, on "
              "normal matrices factored once for the whole ROI: faster), window (each point alone "
              "by conjugate gradients on its window), auto (pattern unless sparse red and blue "
              "are coupled to green, which needs window)")
      ->check(CLI::IsMember({"auto", "pattern", "window"}));
  tool.option("--tikhonov", opt.tikhonov,
              "Regularisation weight of the inversion, relative to the model's mean squared weight "
              "(negative: 0.01 where red or blue is sparser than one sample per unknown, 0.002 where "
              "every channel is dense)");
  tool.option("--coupling", opt.coupling,
              "Weight tying sparse red and blue to green's shape in the inversion (0: independent)");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    const std::initializer_list<fs::path> inputs = {patterns_path, homography_path, psf_path, white_path,
                                                    params};
    io::check_output(out, tool.standard().overwrite, inputs);
    io::check_output(io::manifest_path(out), true, inputs);
    if (white->count() && gains->count())
      throw UsageError("--white and --gains both set the white balance", "pass one of them");
    if (reference->count() && !white->count())
      throw UsageError("--reference applies with --white only");
    const std::array<double, 3> ref = parse_rgb(reference_text, "--reference");
    if (gains->count()) opt.white_balance = parse_rgb(gains_text, "--gains");
    opt.memory_budget = std::size_t(memory_mb) << 20;
    defocus.memory_budget = opt.memory_budget;
    defocus.beyond_grid = beyond_text == "nothing" ? responses::BeyondGrid::kNothing : responses::BeyondGrid::kSample;

    const acquire::PatternSet set = acquire::pattern_set_from_json(
        io::read_manifest(patterns_path, "patterns"), patterns_path.string());
    const geometry::Calibration cal = geometry::read_calibration(homography_path);
    if (!psf_path.empty() && psf_sigma >= 0)
      throw UsageError("--psf and --psf-sigma both give the blur", "pass one of them");
    if (!psf_path.empty()) {
      const geometry::PsfModel model = geometry::read_psf_model(psf_path);
      opt.psf = model.psf;
      defocus.defocus_px = model.defocus_px;
    } else if (psf_sigma >= 0) {
      opt.psf = camera::Psf{psf_sigma, 0, 0, 0};
    }
    const bool blur_unknown = psf_path.empty() && psf_sigma < 0 && method == "invert";
    if (opt.kernel_size == 0) opt.kernel_size = default_kernel(set.spacing);
    opt.invert = method == "invert";
    opt.solver = responses::parse_solver(solver_text);
    if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
    const std::vector<fs::path> images = grid_images(set, images_dir);
    if (cfa_text != "auto") {
      opt.cfa = camera::parse_cfa(cfa_text);
    } else {
      const exr::Image first = exr::read(images.front());
      const auto it = first.attributes.find("source_cfa");
      opt.cfa = it == first.attributes.end() ? camera::Cfa::kMono : camera::parse_cfa(it->second);
      if (opt.invert && opt.cfa == camera::Cfa::kMono)
        tool.note("note: " + images.front().string() +
                  " records no source_cfa; the inversion fits every pixel to every channel (pass --cfa)");
    }

    if (blur_unknown)
      tool.note("note: no --psf given; the inversion models the pixel box alone (run psf-fit on the dot "
                "captures for the system's blur)");
    // What the calibration says about the rig's sampling (docs/extract.md, "What a rig needs"):
    // below about 5 camera pixels per projector pixel (area) the 3% median is out of reach.
    const double density = cal.density({set.roi.x + set.roi.w / 2.0, set.roi.y + set.roi.h / 2.0});
    if (opt.invert && density < responses::kCoarseSampling) {
      char b[300];
      std::snprintf(b, sizeof b,
                    "warning: the camera sees %.2f camera pixels per projector pixel over the ROI; below "
                    "%.1f the responses miss a 3%% median error (docs/extract.md: %s)",
                    density, responses::kCoarseSampling, responses::sampling_expectation(density).c_str());
      tool.note(b);
    }

    io::Manifest m = tool.manifest("responses/1");
    m.add_input(patterns_path);
    m.add_input(homography_path);
    if (!psf_path.empty()) m.add_input(psf_path);
    std::array<double, 3> white_mean{};
    if (!white_path.empty()) {
      white_mean = responses::mean_white(exr::read(white_path), cal, set.roi);
      opt.white_balance = responses::white_balance_gains(white_mean, ref);
      m.add_input(white_path);
    }

    const responses::Info info = responses::extract_info(set, opt);
    // With a defocus to undo, the camera-side result goes to a scratch file beside the output
    // (removed when done) and the correction, which needs neighbouring rows, streams it into place.
    const bool undo = defocus_mode == "undo" && defocus.defocus_px > 0;
    const auto images_of = [&](const acquire::Pattern& p) { return exr::read(images_dir / (p.id + ".exr")); };
    responses::ExtractStats st;
    responses::DefocusStats ds;
    if (undo) {
      io::AtomicFile scratch(out);
      {
        responses::Writer staged(scratch.temp_path(), info);
        st = responses::extract_responses(set, cal, images_of, staged, opt, scaled(tool.progress(), 0, 0.9));
        staged.commit();
      }
      const responses::Reader staged(scratch.temp_path());
      responses::Writer writer(out, info);
      ds = responses::undo_input_defocus(staged, writer, defocus, scaled(tool.progress(), 0.9, 1));
      writer.commit();
      if (ds.rows_per_output_row > 1.5) {
        char msg[256];
        std::snprintf(msg, sizeof msg,
                      "note: --memory-mb %d left the defocus correction %d blocks, %.1f rows read and "
                      "corrected per row written; --memory-mb %zu does it in one",
                      memory_mb, ds.blocks, ds.rows_per_output_row,
                      (responses::defocus_one_block_bytes(info) >> 20) + 1);
        tool.note(msg);
      }
    } else {
      responses::Writer writer(out, info);
      st = responses::extract_responses(set, cal, images_of, writer, opt, tool.progress());
      writer.commit();
    }

    for (const auto& f : images) m.add_input(f);
    if (!params.empty()) m.add_input(params);
    m.add_output(out, {std::size_t(info.height), std::size_t(info.width), std::size_t(info.kernel_size),
                       std::size_t(info.kernel_size), 3},
                 "float32");
    m["kernel_size"] = info.kernel_size;
    m["grid"] = {info.width, info.height};
    m["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
    m["pixel_pitch_mm"] = info.pixel_pitch_mm;
    io::Json wb = {{"gains", opt.white_balance},
                   {"source", white_path.empty() ? (gains->count() ? "gains" : "none") : "white"}};
    if (!white_path.empty()) wb.update({{"white", white_mean}, {"reference", ref}});
    m["white_balance"] = wb;

    const responses::Reader check(out);
    const auto energy = check.energy();
    const auto valid = check.valid();
    double emin = 0, emax = 0, esum = 0;
    long n = 0;
    for (std::size_t i = 0; i < valid.size(); ++i) {
      if (!valid[i]) continue;
      for (int c = 0; c < 3; ++c) {
        const double e = energy[i * 3 + c];
        emin = n ? std::min(emin, e) : e;
        emax = n ? std::max(emax, e) : e;
        esum += e;
        ++n;
      }
    }
    m.stats() = {{"points", st.points},
                 {"valid", st.valid},
                 {"bytes", info.bytes()},
                 {"images_read", st.images_read},
                 {"chunks", st.chunks},
                 {"energy_min", emin},
                 {"energy_mean", n ? esum / double(n) : 0.0},
                 {"energy_max", emax}};
    io::Json blur;
    geometry::to_json(geometry::PsfModel{opt.psf, defocus.defocus_px}, blur);
    m.stats()["defocus"] = {{"defocus_px", blur["defocus_px"]},
                            {"undone", undo},
                            {"spectrum_min", ds.spectrum_min},
                            {"blocks", ds.blocks},
                            {"rows_per_output_row", ds.rows_per_output_row},
                            {"clipped", ds.clipped}};
    m.stats()["inversion"] = {{"method", method},
                              {"solver", st.solver},
                              {"tikhonov", st.tikhonov},
                              {"factor_nonzeros", st.factor_nonzeros},
                              {"factor_seconds", st.factor_seconds},
                              {"camera_px_per_projector_px", density},
                              {"psf", blur["psf"]},
                              {"cfa", camera::cfa_name(opt.cfa)},
                              {"iterations_mean", st.iterations_mean},
                              {"iterations_max", st.iterations_max},
                              {"unconverged", st.unconverged},
                              {"residual_median", st.residual_median},
                              {"native", {st.native[0], st.native[1], st.native[2]}}};
    const std::string line = out.string() + ": " + std::to_string(info.width) + "x" +
                       std::to_string(info.height) + " responses (K=" +
                       std::to_string(info.kernel_size) + "), " + std::to_string(st.valid) + " measured";
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.write(io::manifest_path(out));
    tool.note(line);
  });
}
