// cam-bracket: shows one projector pattern and captures an exposure bracket of raw frames.
#include <chrono>
#include <filesystem>
#include <optional>

#include "acquire/aravis_camera.h"
#include "acquire/bracket.h"
#include "acquire/patterns.h"
#include "acquire/projectors.h"
#include "acquire/raw.h"
#include "cli/tool.h"
#include "hdr/mosaic.h"
#include "io/atomic.h"
#include "io/manifest.h"
#include "sim/rig.h"
#include "sim/virtual_rig.h"
#include "util/error.h"
#include "util/format.h"
#include "util/rng.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  cam-bracket --rig examples/rigs/small.json --patterns patterns/patterns.json \\\n"
    "      --pattern grid-03-07 --scene sample -o raw/grid-03-07.h5\n"
    "  cam-bracket --rig lab.json --patterns patterns/patterns.json --pattern black \\\n"
    "      --capture 17 -o raw/black-017.h5      (one of ~100 black captures)\n"
    "  cam-bracket --rig lab.json ... --no-packet-socket --retries 10   (a GigE camera)\n"
    "  cam-bracket --rig lab.json --patterns patterns/patterns.json --pattern mux-000-03 \\\n"
    "      --white calib/flat.exr --fill 0.5 -o raw/mux-000-03.h5\n"
    "      (the longest exposure planned from the white: shorter for brighter patterns)\n";

// One noise stream per (seed, pattern, capture): repeated captures of one pattern (the ~100
// black frames) must not share their noise.
std::uint64_t capture_seed(std::uint64_t seed, const std::string& pattern, int capture) {
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a of the pattern id
  for (unsigned char c : pattern) h = (h ^ c) * 1099511628211ull;
  return Rng(seed ^ h, static_cast<std::uint64_t>(capture)).next();
}

// The camera and projector the rig file names: the virtual rig of rig-sim, an Aravis camera, a
// projector window or none. The choice lives here, above both the acquisition library and the
// simulator, so that neither knows the other: a recipe switches between simulation and
// hardware by its rig file alone.
struct RigDevices {
  std::shared_ptr<acquire::Camera> camera;
  std::shared_ptr<acquire::Projector> projector;
  std::shared_ptr<sim::VirtualRig> virtual_rig;  // set when the camera is the virtual one
};

// A virtual camera needs the virtual projector (it renders what that projector shows) and the
// reverse; `seed` seeds the virtual rig's noise, `aravis` applies to an Aravis camera only.
RigDevices open_rig_devices(const sim::RigOptions& rig, std::uint64_t seed,
                            const acquire::AravisOptions& aravis, const fs::path& optics_cache) {
  const bool virtual_camera = rig.camera.kind == sim::CameraKind::kVirtual;
  const bool virtual_projector = rig.projector.kind == sim::ProjectorKind::kVirtual;
  if (virtual_camera != virtual_projector)
    throw Error(
        std::string("the rig pairs a ") + sim::kind_name(rig.camera.kind) + " camera with a " +
            sim::kind_name(rig.projector.kind) + " projector",
        "the virtual camera only sees the virtual projector: make both virtual, or neither");
  RigDevices d;
  if (virtual_camera) {
    sim::VirtualDevices v = sim::make_virtual_devices(rig, seed, optics_cache);
    d.camera = v.camera;
    d.projector = v.projector;
    d.virtual_rig = v.rig;
    return d;
  }
  auto camera = std::make_shared<acquire::AravisCamera>(rig.camera.device, aravis);
  // The camera knows its sensor: a rig file need not say it, and must not contradict it.
  if (rig.camera.resolution != Size{} && rig.camera.resolution != camera->sensor_size())
    throw Error("the rig file gives camera.resolution " + to_string(rig.camera.resolution) +
                    ", camera " + quote(camera->device_id()) + " reports a " +
                    to_string(camera->sensor_size()) + " sensor",
                "correct camera.resolution in the rig file, or leave it out: the camera reports it");
  d.camera = camera;
  if (rig.projector.kind == sim::ProjectorKind::kWindow) {
    acquire::WindowProjectorOptions w;
    w.display = rig.projector.display;
    w.x = rig.projector.position[0];
    w.y = rig.projector.position[1];
    w.resolution = rig.projector.resolution;
    w.refresh_hz = rig.projector.refresh_hz;
    d.projector = std::make_shared<acquire::WindowProjector>(w);
  } else {
    d.projector =
        std::make_shared<acquire::NoProjector>(rig.projector.refresh_hz, rig.projector.resolution);
  }
  return d;
}

// The bracket's longest exposure planned from the white's capture (acquire::plan_longest) for
// the set's brightest grid capture, so that every capture of the set shares one bracket.
acquire::ExposurePlan plan_from_white(const fs::path& white, const acquire::PatternSet& set,
                                      const acquire::Camera& camera, double fill,
                                      const acquire::BracketOptions& b, double projector_hz) {
  hdr::MosaicInfo info;
  const hdr::HdrImage w = hdr::read_mosaic(white, &info);
  const std::string name = quote(white.string());
  const std::string redo = "plan from the white's capture merged with --black and without --flat "
                           "(calib/flat.exr)";
  if (!info.black_subtracted) throw Error(name + " is not black-subtracted", redo);
  if (info.flat_fielded) throw Error(name + " is flat-fielded: its rates are relative", redo);
  if (!info.pattern.empty() && info.pattern != "white")
    throw Error(name + " is a capture of " + quote(info.pattern) + ", not of the white", redo);
  const Size res = camera.resolution();
  if (w.width != res.w || w.height != res.h)
    throw Error(name + " is " + std::to_string(w.width) + "x" + std::to_string(w.height) +
                    " but the camera captures " + to_string(res),
                "plan from a white captured by this camera in this mode");
  if (info.sensor.bit_depth != 0 && info.sensor.bit_depth != camera.bit_depth())
    throw Error(name + " was captured at " + std::to_string(info.sensor.bit_depth) +
                    " bits, the camera gives " + std::to_string(camera.bit_depth()),
                "plan from a white captured by this camera in this mode");
  return acquire::plan_longest(acquire::white_reference_rate(w.pixels, name),
                               acquire::brightest_capture_fraction(set), camera.bit_depth(), fill,
                               b, projector_hz);
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("cam-bracket",
                 "Show one projector pattern and capture an exposure bracket of raw frames, with "
                 "the camera and projector a rig file names: the virtual rig or real hardware.",
                 kExamples);
  fs::path rig_path, patterns_path;
  std::string pattern_id, scene;
  fs::path truth;
  int capture = 0;
  acquire::BracketOptions b;
  acquire::AravisOptions arv;
  bool no_packet_socket = false;
  Rect camera_roi{};
  tool.describe_output("Output raw bracket (raw/1 HDF5; a manifest is written beside it)");
  tool.option("--rig", rig_path, "Rig file (rig/1): camera, projector, geometry, scene")
      ->required();
  tool.option("--patterns", patterns_path, "patterns.json of the pattern set")->required();
  tool.option("--pattern", pattern_id, "Id of the pattern to show (e.g. grid-03-07, black)")
      ->required();
  tool.option("--scene", scene,
              "Virtual rig only: cover (white cover) or sample; default: the "
              "rig file's");
  tool.option("--truth", truth,
              "Virtual rig only: ground-truth responses.h5 of the sample "
              "(rig-sim truth), instead of the rig file's");
  fs::path optics_cache;
  tool.option("--optics-cache", optics_cache,
              "Virtual rig only: a folder where the virtual camera's optics weights are kept for the "
              "next capture (the simulation's largest cost; the captures are identical with or "
              "without it)");
  tool.option("--capture", capture, "Index of a repeated capture of one pattern (noise stream)", 0,
              1 << 30);
  tool.option("--shortest", b.shortest_s, "Shortest exposure, s (0: one refresh period)");
  tool.option("--longest", b.longest_s, "Longest exposure, s (rounded down to whole periods)");
  tool.option("--count", b.count, "Exposures spaced evenly in log (0: doubling)", 0, 64);
  fs::path white;
  double fill = 0.5;
  tool.option("--white", white,
              "Plan the longest exposure from this capture of the white pattern (hdr/1, "
              "black-subtracted: calib/flat.exr): where the mean pixel under the set's brightest "
              "grid or multiplexed pattern reaches --fill of the full scale, at most --longest "
              "(with --count N: N exposures up to it). Every capture of the set, black included, "
              "gets the same bracket");
  CLI::Option* fill_option = tool.option("--fill", fill,
              "With --white: the share of the full scale the brightest pattern's mean pixel "
              "reaches at the longest exposure");
  tool.option("--refresh-hz", b.refresh_hz,
              "Refresh rate exposures are multiples of (0: the "
              "projector's)");
  tool.option("--settle", b.settle_s, "Wait after showing the pattern, s");
  tool.option("--retries", b.max_retries, "Captures of one frame that may arrive incomplete", 0,
              1000);
  tool.option("--pixel-format", arv.pixel_format, "Aravis: pixel format (e.g. BayerRG16)");
  tool.option("--camera-roi", camera_roi, "Aravis: sensor region X,Y,W,H, or all");
  tool.flag("--no-packet-socket", no_packet_socket,
            "Aravis: receive the stream with plain sockets, not a packet ring");
  tool.option("--timeout-margin", arv.timeout_margin_s,
              "Aravis: grab timeout beyond the exposure, s");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    io::check_output(out, tool.standard().overwrite, {rig_path, patterns_path, truth, white});
    io::check_output(io::manifest_path(out), true, {rig_path, patterns_path, truth, white});
    if (white.empty() && fill_option->count())
      throw UsageError("--fill applies to a bracket planned from --white",
                       "give --white calib/flat.exr, or leave --fill out");
    if (!(fill > 0 && fill <= 1))
      throw UsageError("--fill must be in (0, 1], got " + format_number(fill),
                       "0.5 puts the brightest pattern's mean pixel at half the full scale");
    if (std::string why; !b.IsValid(&why)) throw UsageError(why);
    arv.roi = camera_roi;
    arv.packet_socket = !no_packet_socket;

    const sim::RigOptions rig = sim::read_rig(rig_path);
    const io::Json pdoc = io::read_manifest(patterns_path, "patterns");
    const acquire::PatternSet set = acquire::pattern_set_from_json(pdoc, patterns_path.string());
    const acquire::Pattern& pattern = set.find(pattern_id);
    const cv::Mat image = acquire::read_pattern_image(patterns_path.parent_path() / pattern.file(),
                                                      rig.projector.resolution);

    RigDevices dev =
        open_rig_devices(rig, capture_seed(tool.standard().seed, pattern_id, capture), arv, optics_cache);
    if ((!scene.empty() || !truth.empty() || !optics_cache.empty()) && !dev.virtual_rig)
      throw UsageError("--scene, --truth and --optics-cache apply to the virtual rig only",
                       "for real hardware, put the white cover on or take it off by hand");
    if (!truth.empty()) dev.virtual_rig->set_responses(truth);
    if (!scene.empty()) dev.virtual_rig->set_scene(sim::parse_scene_kind(scene));
    std::optional<acquire::ExposurePlan> plan;
    if (!white.empty()) {
      plan = plan_from_white(white, set, *dev.camera, fill, b, dev.projector->refresh_hz());
      b.longest_s = plan->longest_s;
    }
    const acquire::RawBracket bracket = acquire::capture_bracket(*dev.camera, *dev.projector, image,
                                                                 pattern_id, b, tool.progress());
    acquire::write_raw(out, bracket);

    io::Manifest m = tool.manifest("raw/1");
    m.add_input(rig_path);
    m.add_input(patterns_path);
    m.add_input(patterns_path.parent_path() / pattern.file());
    if (plan) {
      m.add_input(white);
      m["plan"] = {{"white_rate", plan->white_rate},
                   {"lit_fraction", plan->lit_fraction},
                   {"full_scale", plan->full_scale},
                   {"fill", fill},
                   {"longest_s", plan->longest_s},
                   {"capped", plan->capped}};
    }
    if (dev.virtual_rig && dev.virtual_rig->scene() == sim::SceneKind::kSample)
      m.add_input(dev.virtual_rig->options().scene.responses);
    m.add_output(
        out, {bracket.frames.size(), std::size_t(bracket.height()), std::size_t(bracket.width())},
        "uint16");
    m["pattern"] = pattern_id;
    m["cfa"] = camera::cfa_name(bracket.cfa);
    m["bit_depth"] = bracket.bit_depth;
    m["camera"] = {{"model", bracket.camera_model}, {"serial", bracket.camera_serial}};
    io::Json exposures = io::Json::array();
    int saturated = 0;
    const int sat = (1 << bracket.bit_depth) - 1;
    for (const auto& f : bracket.frames) {
      exposures.push_back(f.exposure_s);
      for (auto v : f.pixels) saturated += v >= sat;
    }
    m["exposure_s"] = exposures;
    // The rig's time for this bracket (settle, exposures, readouts), not this tool's run time:
    // what a capture plan adds up (docs/multiplex.md).
    m["capture_s"] = acquire::bracket_seconds(bracket, b.settle_s);
    m.stats() = {{"frames", bracket.frames.size()},
                 {"retries", bracket.retries},
                 {"saturated_samples", saturated}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.write(io::manifest_path(out));
    tool.note(pattern_id + ": " + std::to_string(bracket.frames.size()) + " exposures" +
              (bracket.retries ? ", " + std::to_string(bracket.retries) + " retries" : "") +
              " -> " + out.string());
  });
}
