// nmf: factors responses.h5 into Peers et al. 2006's model (per-cluster kernel + weighted NMF).
#include <chrono>
#include <filesystem>

#include "cli/parse.h"
#include "cli/tool.h"
#include "factor/kernel_options.h"
#include "factor/nmf.h"
#include "io/manifest.h"
#include "mpi/comm.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  nmf truth.h5 -o model-nmf.h5\n"
    "      one cluster (the mean kernel of every point), 16 terms\n"
    "  nmf responses.h5 --clusters clusters.h5 --terms 12 --iterations 200 -o model-nmf.h5\n"
    "  nmf responses.h5 --memory-mb 100 -o model-nmf.h5\n"
    "      stream the responses from the file when they do not fit 100 MB\n"
    "  mpirun -np 4 nmf responses.h5 --clusters clusters.h5 -o model-nmf.h5\n"
    "      four processes, each holding a quarter of the responses; the same model\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("nmf",
                 "Factor measured responses into Peers et al. 2006's compact model: divide out "
                 "each cluster's homogeneous kernel g_c, factor the rest per colour channel with "
                 "weighted non-negative matrix factorisation, Rd ~ (F H) .* G.",
                 kExamples);
  tool.distribute();
  fs::path responses_path;
  factor::NmfOptions opt;
  factor::KernelOptions kernels;
  std::string scheme = factor::scheme_name(opt.scheme);
  tool.app()
      .add_option("responses", responses_path, "Input responses.h5 (responses/1)")
      ->required();
  tool.describe_output("Output model-nmf.h5 (a manifest is written beside it as .json)");
  tool.option("--terms", opt.terms, "Terms T of the factorisation (F: N x T, H: T x N)", 1,
              1 << 20);
  tool.option("--iterations", opt.iterations, "Iterations at most", 1, 1 << 24);
  tool.option("--tolerance", opt.tolerance,
              "Stop when the weighted error of every channel changes by less than this fraction");
  tool.option("--scheme", scheme,
              "Updates: 'cd' (block coordinate descent on the same weighted objective; "
              "reaches the error of 1000 multiplicative iterations in far less time) or 'mu' "
              "(Peers' multiplicative updates)");
  kernels.add_to(tool,
                 "Memory budget; the responses are streamed from the file when they do not fit");
  tool.option("--tile", opt.tile, "Entry points per tile edge (speed; results differ by rounding)",
              1, 4096);

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    const fs::path& clusters_path = kernels.clusters();
    io::check_output(out, tool.standard().overwrite, {responses_path, clusters_path, params});
    io::check_output(io::manifest_path(out), true, {responses_path, clusters_path, params});
    kernels.check();
    if (!factor::parse_scheme(scheme, &opt.scheme))
      throw UsageError("--scheme must be 'cd' or 'mu', got " + quote(scheme));
    opt.seed = tool.standard().seed;
    opt.memory_budget = kernels.memory_budget();

    const responses::Reader r(responses_path);
    const responses::Info& info = r.info();
    Progress progress = tool.progress();
    const factor::NmfKernels k = kernels.load(r, scaled(progress, 0, 0.05));
    const factor::NmfResult res = factor::factor_nmf(r, k, opt, scaled(progress, 0.05, 1));
    const io::Json processes = tool.processes_timing();
    if (!mpi::root()) return;
    factor::write_nmf_model(out, res.model);

    const factor::NmfSummary& s = res.summary;
    io::Manifest m = tool.manifest("model-nmf/1");
    m.add_input(responses_path);
    if (!clusters_path.empty()) m.add_input(clusters_path);
    if (!params.empty()) m.add_input(params);
    m.add_output(out);
    factor::describe_nmf_fit(
        m, res.model, k, s,
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    m.stats()["scheme"] = scheme;
    m.timing().update(processes);
    const std::size_t factored = res.model.factored_bytes();
    m.write(io::manifest_path(out));
    tool.note(s.BriefReport() + "; compression 1/" +
              std::to_string(int(std::lround(double(info.bytes()) / double(factored)))) + " in " +
              out.string());
  });
}
