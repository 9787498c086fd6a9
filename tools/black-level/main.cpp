// black-level: the projector's black level, per-pixel mean and variance over many HDR
// captures of the black pattern (Peers et al. 2006, section 4.2).
#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "cli/tool.h"
#include "hdr/pipeline.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  black-level raw/black-*.h5 -o calib/black.h5\n"
    "      mean and variance of the black over every bracket (the paper uses about 100)\n"
    "  black-level raw/black-000.h5 raw/black-001.h5 --saturation 1000 -o calib/black.h5\n"
    "      the same, with samples from 1000 DN up counted as saturated\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("black-level",
                 "Measure the projector's black level: merge each raw bracket of the black "
                 "pattern to HDR and keep the per-pixel mean and variance (DN/s).",
                 kExamples);
  hdr::BlackOptions opt;
  bool any_pattern = false;
  std::vector<std::string> brackets;
  tool.describe_output("Output black level (HDF5, kind black/1), e.g. calib/black.h5");
  tool.option("--saturation", opt.merge.saturation,
              "Raw value (DN) from which a sample is saturated; -1: 95% of full scale", -1, 65535);
  tool.option("--noise-floor", opt.merge.noise_floor,
              "Raw value (DN) at or below which a sample is noise; -1: 2^(bits-8)");
  tool.option("--pedestal", opt.merge.pedestal,
              "Raw value (DN) at zero exposure; -1: estimate it per bracket");
  tool.flag("--any-pattern", any_pattern, "Accept brackets whose pattern is not 'black'");
  tool.app()
      .add_option("brackets", brackets, "Raw brackets (raw/1) of the black pattern, at least 2")
      ->required()
      ->type_name("RAW.h5...");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    if (brackets.size() < 2)
      throw UsageError(
          "black-level needs at least 2 black brackets, got " + std::to_string(brackets.size()),
          "pass every raw bracket of the black pattern (the paper uses about 100)");
    if (std::string why; !opt.merge.IsValid(&why)) throw UsageError(why);
    opt.require_black_pattern = !any_pattern;
    const fs::path out = tool.standard().output;
    std::vector<fs::path> inputs(brackets.begin(), brackets.end());
    io::check_output(out, tool.standard().overwrite, {tool.standard().params_file});
    for (const fs::path& in : inputs) io::check_not_input(out, {in});

    hdr::BlackStats stats;
    const hdr::BlackLevel black = hdr::measure_black(inputs, opt, &stats, tool.progress());
    hdr::write_black(out, black);

    io::Manifest m = tool.manifest("black/1");
    if (!tool.standard().params_file.empty()) m.add_input(tool.standard().params_file);
    for (const fs::path& in : inputs) m.add_input(in);
    m.add_output(out, {std::size_t(black.height), std::size_t(black.width)}, "float32");
    m["width"] = black.width;
    m["height"] = black.height;
    m["cfa"] = camera::cfa_name(black.cfa);
    m["bit_depth"] = black.bit_depth;
    m["camera_model"] = black.camera_model;
    m["camera_serial"] = black.camera_serial;
    m["units"] = "DN/s";
    m["count"] = black.count;
    m.stats() = hdr::to_json(stats);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.timing()["seconds"] = seconds;
    m.write(io::manifest_path(out));
    tool.note(std::to_string(black.count) + " brackets -> " + out.string() + " (median sigma " +
              std::to_string(stats.median_sigma) + " DN/s)");
  });
}
