// proj-pattern: writes the projector pattern set of an acquisition as PNGs + patterns.json.
#include <chrono>
#include <filesystem>

#include "acquire/patterns.h"
#include "cli/tool.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  proj-pattern --projector 1024x768 --roi 256,128,512,512 --spacing 21 -o patterns\n"
    "      441 grid patterns (21x21 offsets), 4 dot patterns, white and black in patterns/\n"
    "  proj-pattern --params capture.json -o patterns --overwrite\n"
    "      the same with the options kept in a JSON file, e.g. {\"spacing\": 21}\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("proj-pattern",
                 "Write the projector patterns of an acquisition: single-pixel grids over every "
                 "offset (in a seeded random order), dot calibration patterns, white and black.",
                 kExamples);
  acquire::PatternOptions opt;
  tool.describe_output("Output folder (created if missing): <id>.png files and patterns.json",
                       "patterns");
  tool.option("--projector", opt.projector, "Projector resolution");
  tool.option("--roi", opt.roi, "Region of interest in projector pixels, or all");
  tool.option("--dot-roi", opt.dot_roi,
              "Where the calibration dots go (a larger area than the ROI fits better)")
      ->default_str("the ROI");
  tool.option("--spacing", opt.spacing, "Grid spacing S: one lit pixel every S pixels; S*S patterns", 1,
              1 << 20);
  tool.option("--dot-radius", opt.dot_radius, "Radius of the calibration dots (pixels)", 1, 1 << 16);
  tool.option("--dot-spacing", opt.dot_spacing, "Spacing of the calibration dots (pixels)", 1,
              1 << 20);
  tool.option("--dot-shifts", opt.dot_shifts, "Dot patterns, each shifted by a fraction of the spacing",
              1, 1 << 16);
  tool.option("--bit-depth", opt.bit_depth, "PNG bit depth: 8 or 16", 8, 16);
  tool.option("--multiplex", opt.multiplex,
              "none: each grid offset shown alone; hadamard: the offsets in groups of Hadamard S-matrix "
              "codes, each pattern lighting about half a group (mux-G-J), the single-offset images "
              "recovered by demultiplexing")
      ->check(CLI::IsMember({"none", "hadamard"}));
  tool.option("--group", opt.group,
              "hadamard: offsets per group, 2^k - 1 (1, 3, 7, 15, 31, 63, ...); the rest of the offsets go "
              "into smaller codes",
              1, 1 << 16);

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    opt.seed = tool.standard().seed;
    const fs::path dir = tool.standard().output;
    const fs::path manifest = dir / "patterns.json";
    const fs::path params = tool.standard().params_file;
    if (!params.empty()) io::check_not_input(manifest, {params});
    const acquire::PatternSet set = acquire::plan_patterns(opt);

    std::error_code ec;
    if (fs::exists(manifest, ec) && !tool.standard().overwrite)
      throw UsageError("output " + quote(dir.string()) + " already holds a pattern set",
                       "pass --overwrite to replace it");
    // The images and patterns.json are replaced as one folder: a kill at any moment leaves
    // the old set or the new one, never new images under the old patterns.json.
    io::AtomicFolder folder(dir);
    std::vector<std::string> stale;
    const auto stats = acquire::write_pattern_images(set, folder, io::manifest_outputs(manifest, "patterns"),
                                                     stale, tool.progress());
    io::Manifest m = tool.manifest("patterns/1");
    if (!params.empty()) m.add_input(params);
    for (const auto& p : set.patterns)
      m.add_output(folder.stage() / p.file(), {}, {}, folder.stage());
    io::Json fields;
    acquire::to_json(set, fields);
    for (auto& [k, v] : fields.items()) m[k] = v;
    int grid = 0, dots = 0, mux = 0;
    for (const auto& p : set.patterns) {
      grid += p.kind == acquire::PatternKind::kGrid;
      dots += p.kind == acquire::PatternKind::kDots;
      mux += p.kind == acquire::PatternKind::kMux;
    }
    m.stats() = {{"patterns", set.patterns.size()}, {"grid", grid}, {"dots", dots}, {"mux", mux},
                 {"written", stats.written}, {"unchanged", stats.unchanged},
                 {"removed", stats.removed}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    folder.carry("patterns.json");  // restat: kept when equal to the old one up to timing
    m.write(folder.stage() / "patterns.json");
    folder.commit(stale);
    tool.note(std::to_string(set.patterns.size()) + " patterns in " + dir.string() + " (" +
              std::to_string(stats.written) + " written, " + std::to_string(stats.unchanged) +
              " unchanged)");
  });
}
