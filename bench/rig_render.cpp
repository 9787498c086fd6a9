// Benchmark: seconds to render one camera frame of a grid pattern (spacing 21) on the virtual
// rig at the paper's size (1392 x 1040 camera, 1024 x 768 projector), for the white cover and
// for a sample (the paper-size marble ground truth, 128 x 128 points, K = 39).
//   build/bin/rig_render [examples/rigs/default.json] [examples/materials/marble.json]
// A frame's cost is split into the per-pattern part (light, scene radiance, camera optics:
// paid once per shown pattern) and the per-exposure part (noise and quantisation: paid for
// every frame of a bracket). Wall-clock seconds; the machine's other load shows in them.
#include <omp.h>
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "acquire/patterns.h"
#include "sim/truth.h"
#include "sim/virtual_rig.h"

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

struct Figures {
  double first = 0;    // first pattern of the scene (includes one-time work)
  double pattern = 0;  // per further pattern: show + noise-free image
  double frame = 0;    // per exposure of a shown pattern
};

Figures measure(tl::sim::VirtualRig& rig, const tl::acquire::PatternSet& set,
                const std::vector<const tl::acquire::Pattern*>& grids) {
  Figures f;
  auto t0 = Clock::now();
  rig.show(tl::acquire::render_pattern(set, *grids[0]));
  rig.set_exposure(0.5);
  rig.grab();
  f.first = since(t0);
  const int patterns = static_cast<int>(grids.size()) - 1;
  double noise = 0;
  int frames = 0;
  for (int i = 1; i <= patterns; ++i) {
    const cv::Mat img = tl::acquire::render_pattern(set, *grids[i]);
    t0 = Clock::now();
    rig.show(img);
    rig.expected_rate();  // the noise-free image, cached for the pattern's bracket
    f.pattern += since(t0);
    for (double t : {1.0 / 30, 0.25, 2.0}) {
      rig.set_exposure(t);
      t0 = Clock::now();
      rig.grab();
      noise += since(t0);
      ++frames;
    }
  }
  f.pattern /= patterns;
  f.frame = noise / frames;
  return f;
}

void print(const char* scene, const Figures& f) {
  std::printf(
      "%-12s first pattern %.3f s | per pattern %.3f s + per exposure %.3f s "
      "=> one frame of a new pattern %.3f s\n",
      scene, f.first, f.pattern, f.frame, f.pattern + f.frame);
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path rig_file = argc > 1 ? argv[1] : "examples/rigs/default.json";
  const fs::path material = argc > 2 ? argv[2] : "examples/materials/marble.json";
  try {
    const tl::sim::RigOptions opt = tl::sim::read_rig(rig_file);
    const tl::Rect roi = opt.geometry.effective_roi(opt.projector.resolution);
    std::printf("rig          %s: camera %dx%d, projector %dx%d, ROI %s, %d threads\n",
                rig_file.c_str(), opt.camera.resolution.w, opt.camera.resolution.h,
                opt.projector.resolution.w, opt.projector.resolution.h, tl::to_string(roi).c_str(),
                omp_get_max_threads());

    tl::acquire::PatternOptions po;
    po.projector = opt.projector.resolution;
    po.roi = roi;
    po.spacing = 21;
    const tl::acquire::PatternSet set = tl::acquire::plan_patterns(po);
    std::vector<const tl::acquire::Pattern*> grids;
    for (const auto& p : set.patterns)
      if (p.kind == tl::acquire::PatternKind::kGrid && grids.size() < 6) grids.push_back(&p);

    auto t0 = Clock::now();
    tl::sim::VirtualRig rig(opt, 1);
    const double build = since(t0);
    std::printf("build rig    %.3f s (per-pixel gain, vignetting, optics weights)\n", build);
    print("white-cover", measure(rig, set, grids));

    // The sample: the paper-size marble at the ROI's corner.
    const fs::path dir = fs::temp_directory_path() / ("tl-bench-rig-" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const tl::sim::Material m = tl::sim::load_material(material, "paper");
    tl::sim::TruthOptions to;
    to.origin_x = roi.x;
    to.origin_y = roi.y;
    t0 = Clock::now();
    tl::sim::write_truth(m, dir / "truth.h5", to);
    std::printf("truth        %.1f s to write %s (%dx%d, K=%d) for the sample scene\n", since(t0),
                m.name.c_str(), m.width, m.height, m.kernel_size);
    rig.set_responses(dir / "truth.h5");
    rig.set_scene(tl::sim::SceneKind::kSample);
    print("sample", measure(rig, set, grids));
    fs::remove_all(dir);

    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::printf("peak RSS     %.0f MB\n", ru.ru_maxrss / 1024.0);
  } catch (const tl::Error& e) {
    std::fprintf(stderr, "rig_render: error: %s\n", e.message().c_str());
    return 1;
  }
}
