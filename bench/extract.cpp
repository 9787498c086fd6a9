// extract-responses on the virtual rig: accuracy against rig-sim truth (median and 95th
// percentile of ||R - R_true|| / ||R_true|| per response) and time per point, for the
// inversion of the camera model and for plain resampling.
//
//   make bench && build/bin/bench_extract [key=value ...]
//     rig=small|default   material=marble|checker4|...   k=15 (spacing = K)   size=64
//     psf=<rig's camera.psf_sigma_px, for the rig>   model_psf=<psf, for the inversion>
//     scale=<rig's geometry.scale>   noise=0|1   cfa=1|0 (fit native samples)   native=1 (native_density)   energy=1|0 (keep_energy)   coupling=1[,0,...]   tikhonov=-1 (the default)[,1e-2,...]   margin=2   iterations=300
//     methods=invert,resample   solver=auto[,window,pattern] (the inversion's, each in turn)
//     threads=<OpenMP default>   repeat=1
//
// The sample is placed at the rig's ROI corner (+16). Time per point is the wall time of
// extract_responses (images already in memory; building the camera model included) over the
// points extracted, the best of `repeat` runs.
#include <omp.h>
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "support/extract_scene.h"
#include "util/error.h"

namespace {

using Clock = std::chrono::steady_clock;

double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> arg;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto eq = a.find('=');
    if (eq == std::string::npos) {
      std::fprintf(stderr, "bench_extract: arguments are key=value, got %s\n", a.c_str());
      return 2;
    }
    arg[a.substr(0, eq)] = a.substr(eq + 1);
  }
  auto get = [&](const std::string& k, const std::string& d) { return arg.count(k) ? arg[k] : d; };
  try {
    tl::fixture::SceneOptions so;
    so.rig = get("rig", "small");
    so.material = get("material", "marble");
    so.kernel_size = so.spacing = std::stoi(get("k", "15"));
    so.size = std::stoi(get("size", "64"));
    if (so.rig != "small") {
      const tl::sim::RigOptions r = tl::sim::read_rig(tl::fixture::source_dir() / "examples/rigs" / (so.rig + ".json"));
      const tl::Rect roi = r.geometry.effective_roi(r.projector.resolution);
      so.roi_x = roi.x + 16;
      so.roi_y = roi.y + 16;
    }
    if (arg.count("threads")) omp_set_num_threads(std::stoi(arg["threads"]));
    const std::string psf = get("psf", ""), scale = get("scale", ""), noise = get("noise", "1");
    so.edit = [&](tl::sim::RigOptions& r) {
      if (!psf.empty()) r.camera.psf_sigma_px = std::stod(psf);
      if (noise == "0") {
        r.camera.read_noise_dn = 0;
        r.camera.shot_noise = false;
      }
      if (!scale.empty()) {
        r.geometry.scale = std::stod(scale);
        // Keep the camera large enough to see the projector at the new scale.
        const double need = r.geometry.scale * 1.15;
        r.camera.resolution = {int(r.projector.resolution.w * need) + 8, int(r.projector.resolution.h * need) + 8};
      }
    };
    auto t0 = Clock::now();
    tl::fixture::Scene s;
    tl::fixture::capture(so, s);
    std::printf("scene    %s on %s: %dx%d points, K=%d, psf %.2f px, scale %.2f, %d threads; captured in %.1f s\n",
                so.material.c_str(), so.rig.c_str(), so.size, so.size, so.kernel_size, s.rig.camera.psf_sigma_px,
                s.rig.geometry.scale, omp_get_max_threads(), since(t0));
    const int repeat = std::stoi(get("repeat", "1"));
    std::stringstream methods(get("methods", "invert,resample"));
    struct Run {
      std::string method, tikhonov, coupling, solver;
    };
    std::vector<Run> runs;
    for (std::string method; std::getline(methods, method, ',');) {
      std::stringstream weights(get("tikhonov", "-1"));
      for (std::string t; std::getline(weights, t, ',');) {
        std::stringstream couplings(get("coupling", "1"));
        for (std::string c; std::getline(couplings, c, ',');) {
          std::stringstream solvers(get("solver", "auto"));
          for (std::string v; std::getline(solvers, v, ',');) {
            runs.push_back({method, t, c, v});
            if (method != "invert") break;
          }
          if (method != "invert") break;
        }
        if (method != "invert") break;
      }
    }
    for (const auto& [method, tikhonov, coupling, solver] : runs) {
      tl::responses::ExtractOptions opt;
      opt.kernel_size = so.kernel_size;
      opt.invert = method == "invert";
      opt.psf = tl::camera::Psf{std::stod(get("model_psf", std::to_string(s.rig.camera.psf_sigma_px))), 0, 0, 0};
      opt.tikhonov = std::stod(tikhonov);
      opt.margin = std::stoi(get("margin", "2"));
      if (get("cfa", "1") == "1") opt.cfa = s.rig.camera.cfa;
      opt.native_density = std::stod(get("native", "1"));
      opt.keep_energy = get("energy", "1") == "1";
      opt.coupling = std::stod(coupling);
      opt.max_iterations = std::stoi(get("iterations", "300"));
      opt.solver = tl::responses::parse_solver(solver);
      double best = 1e30;
      tl::responses::Comparison c;
      tl::responses::ExtractStats st;
      for (int i = 0; i < repeat; ++i) {
        t0 = Clock::now();
        c = tl::fixture::extract_and_compare(s, opt, &st);
        best = std::min(best, since(t0));
      }
      std::printf("%-8s median %.4f p95 %.4f mean %.4f | energy median %.4f p95 %.4f | %.3f ms per point "
                  "(%.2f s for %d)",
                  method.c_str(), c.median, c.p95, c.mean, c.energy_median, c.energy_p95,
                  1e3 * best / st.valid, best, st.valid);
      if (opt.invert)
        std::printf(" | solver %s, model psf %.2f, tikhonov %g, coupling %g, margin %d: CG iterations mean %.1f max %d, "
                    "%d unconverged, residual median %.4f, %zu weights, native RGB %d%d%d, factor %zu non-zeros in %.2f s",
                    st.solver.c_str(), opt.psf.sigma_px, st.tikhonov, opt.coupling, opt.margin, st.iterations_mean,
                    st.iterations_max, st.unconverged, st.residual_median, st.model_weights, st.native[0], st.native[1],
                    st.native[2], st.factor_nonzeros, st.factor_seconds);
      std::printf("\n");
    }
    rusage ru{};
    getrusage(RUSAGE_SELF, &ru);
    std::printf("peak RSS %.0f MB\n", ru.ru_maxrss / 1024.0);
  } catch (const tl::Error& e) {
    std::fprintf(stderr, "bench_extract: error: %s\n", e.message().c_str());
    return 1;
  }
  return 0;
}
