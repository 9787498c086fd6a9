// nmf: factors responses.h5 into Peers et al. 2006's model (per-cluster kernel + weighted NMF).
#include <sys/resource.h>

#include <chrono>
#include <filesystem>

#include "cli/parse.h"
#include "cli/tool.h"
#include "factor/clusters.h"
#include "factor/nmf.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  nmf truth.h5 -o model-nmf.h5\n"
    "      one cluster (the mean kernel of every point), 16 terms\n"
    "  nmf responses.h5 --clusters clusters.h5 --terms 12 --iterations 200 -o model-nmf.h5\n"
    "  nmf responses.h5 --memory-mb 100 -o model-nmf.h5\n"
    "      stream the responses from the file when they do not fit 100 MB\n";

double peak_memory_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) * 1024.0 / 1e6;  // ru_maxrss is in KiB on Linux
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("nmf",
                 "Factor measured responses into Peers et al. 2006's compact model: divide out "
                 "each cluster's homogeneous kernel g_c, factor the rest per colour channel with "
                 "weighted non-negative matrix factorisation, Rd ~ (F H) .* G.",
                 kExamples);
  fs::path responses_path, clusters_path;
  factor::NmfOptions opt;
  double eps = 1e-4;
  std::string kernel_mode = "mean";
  std::string scheme = factor::scheme_name(opt.scheme);
  std::size_t memory_mb = 0;
  tool.app()
      .add_option("responses", responses_path, "Input responses.h5 (responses/1)")
      ->required();
  tool.describe_output("Output model-nmf.h5 (a manifest is written beside it as .json)");
  auto* clusters = tool.option("--clusters", clusters_path,
                               "clusters.h5 from cluster; without it, one cluster of every point");
  tool.option("--terms", opt.terms, "Terms T of the factorisation (F: N x T, H: T x N)", 1,
              1 << 20);
  tool.option("--iterations", opt.iterations, "Iterations at most", 1, 1 << 24);
  tool.option("--tolerance", opt.tolerance,
              "Stop when the weighted error of every channel changes by less than this fraction");
  tool.option("--scheme", scheme,
              "Updates: 'cd' (block coordinate descent on the same weighted objective; "
              "reaches the error of 1000 multiplicative iterations in far less time) or 'mu' "
              "(Peers' multiplicative updates)");
  tool.option("--eps", eps, "Kernel floor: g >= eps * max g per cluster and channel");
  auto* mode =
      tool.option("--kernel-mode", kernel_mode,
                  "Without --clusters: the kernel is the mean or the max of the responses");
  tool.option("--tile", opt.tile, "Entry points per tile edge (speed; results differ by rounding)",
              1, 4096);
  // Not recorded in the manifest's params: in memory or streamed, the output is the same.
  tool.app()
      .add_option_function<std::string>(
          "--memory-mb",
          [&](const std::string& s) {
            memory_mb = std::size_t(cli::parse_int(s, "--memory-mb", 1, std::int64_t(1) << 32));
          },
          "Memory budget; the responses are streamed from the file when they do not fit")
      ->type_name("MB")
      ->default_str("75% of physical memory");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    io::check_output(out, tool.standard().overwrite, {responses_path, clusters_path, params});
    io::check_output(io::manifest_path(out), true, {responses_path, clusters_path, params});
    if (kernel_mode != "mean" && kernel_mode != "max")
      throw UsageError("--kernel-mode must be 'mean' or 'max', got " + quote(kernel_mode));
    if (!factor::parse_scheme(scheme, &opt.scheme))
      throw UsageError("--scheme must be 'cd' or 'mu', got " + quote(scheme));
    if (!(eps > 0)) throw UsageError("--eps must be positive (the weights are 1/sqrt(G))");
    if (clusters->count() && mode->count())
      throw UsageError("--kernel-mode applies without --clusters only",
                       "the kernels of clusters.h5 are used as cluster made them");
    opt.seed = tool.standard().seed;
    opt.memory_budget = memory_mb * 1000000;

    const responses::Reader r(responses_path);
    const responses::Info& info = r.info();
    Progress progress = tool.progress();
    factor::NmfKernels k =
        clusters_path.empty()
            ? factor::single_cluster(r, kernel_mode, eps, scaled(progress, 0, 0.05))
            : factor::kernels_from_clusters(factor::read_clusters(clusters_path), info, eps,
                                            clusters_path.string());
    const factor::NmfResult res = factor::factor_nmf(r, k, opt, scaled(progress, 0.05, 1));
    factor::write_nmf_model(out, res.model);

    const factor::NmfSummary& s = res.summary;
    io::Manifest m = tool.manifest("model-nmf/1");
    m.add_input(responses_path);
    if (!clusters_path.empty()) m.add_input(clusters_path);
    if (!params.empty()) m.add_input(params);
    m.add_output(out);
    m["terms"] = opt.terms;
    m["clusters"] = k.count;
    m["kernel_mode"] = k.mode;
    m["eps"] = k.eps;
    m["kernel_size"] = info.kernel_size;
    m["grid"] = {info.width, info.height};
    m["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
    m["pixel_pitch_mm"] = info.pixel_pitch_mm;
    const std::size_t factored = res.model.factored_bytes();
    m.stats() = {{"points", info.width * info.height},
                 {"responses", s.responses},
                 {"iterations", s.iterations},
                 {"converged", s.converged},
                 {"scheme", scheme},
                 {"initial_error", s.initial_error},
                 {"final_error", s.final_error},
                 {"relative_error_min", s.relative_error_min},
                 {"relative_error_avg", s.relative_error_avg},
                 {"relative_error_max", s.relative_error_max},
                 {"rmse", s.rmse},
                 {"factored_bytes", factored},
                 {"original_bytes", info.bytes()},
                 {"compression_ratio", double(factored) / double(info.bytes())},
                 {"streamed", s.streamed}};
    // Peak memory varies from run to run like the time does, so it lives in timing: a re-run
    // with identical results keeps the manifest (restat).
    m.timing() = {{"seconds",
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()},
                  {"seconds_per_iteration", s.seconds_per_iteration},
                  {"cpu_seconds_per_iteration", s.cpu_seconds_per_iteration},
                  {"peak_memory_mb", peak_memory_mb()},
                  {"planned_memory_mb", double(s.memory_planned) / 1e6}};
    m.write(io::manifest_path(out));
    tool.note(s.BriefReport() + "; compression 1/" +
              std::to_string(int(std::lround(double(info.bytes()) / double(factored)))) + " in " +
              out.string());
  });
}
