// knmf: factors responses.h5 into Peers et al. 2006's model with a kernel per term
// (model-knmf/1, lib/factor/knmf.h).
#include <chrono>
#include <filesystem>

#include "cli/parse.h"
#include "cli/tool.h"
#include "factor/kernel_options.h"
#include "factor/knmf.h"
#include "io/manifest.h"
#include "mpi/comm.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  knmf truth.h5 --terms 8 -o model-knmf.h5\n"
    "      one cluster (the mean kernel of every point), 8 terms\n"
    "  knmf responses.h5 --clusters clusters.h5 --terms 12 -o model-knmf.h5\n"
    "  sss-eval model-knmf.h5 responses.h5 -o errors.exr\n"
    "  mpirun -np 4 knmf responses.h5 --clusters clusters.h5 --terms 12 -o model-knmf.h5\n"
    "      four processes, each holding a quarter of the responses; the same model\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("knmf",
                 "Factor measured responses into Peers et al. 2006's model with a kernel per "
                 "term: Rd ~ G .* sum_t F_t(xi) H_t(xo) V_t(xo - xi), per colour channel, "
                 "non-negative, on a weighted error between Peers' (which favours the tails, "
                 "so relit images) and the per-response error (--alpha, --balance). Starts from "
                 "nmf's fit (V = 1).",
                 kExamples);
  tool.distribute();
  fs::path responses_path, match_path;
  factor::KnmfOptions opt;
  factor::KernelOptions kernels;
  tool.app()
      .add_option("responses", responses_path, "Input responses.h5 (responses/1)")
      ->required();
  tool.describe_output("Output model-knmf.h5 (a manifest is written beside it as .json)");
  auto* terms = tool.option("--terms", opt.terms,
                            "Terms T (F: N x T, H: T x N, V: T x K^2; V adds T K^2 floats per "
                            "channel to nmf's 2 N T)",
                            1, 1 << 20);
  auto* match = tool.option("--match", match_path,
                            "Instead of --terms: the most terms whose model is no larger than "
                            "this model's (e.g. model-nmf.h5), for comparisons at equal storage");
  tool.option("--iterations", opt.iterations, "Sweeps over F, H and V at most, after the start", 1,
              1 << 24);
  tool.option("--start-iterations", opt.start_iterations,
              "Iterations of nmf (coordinate descent) that give the start", 1, 1 << 24);
  tool.option("--tolerance", opt.tolerance,
              "Stop when the weighted error of every channel changes by less than this fraction");
  tool.option("--alpha", opt.alpha,
              "The error's weight G^-alpha per entry: 1 is Peers' (tails count as much as the "
              "peak relative to the kernel), 0 the plain squared error");
  bool plain = false;
  tool.flag("--no-extrapolation", plain,
            "Plain block coordinate descent: no extrapolated step after each sweep (it is kept "
            "only when it lowers the error, and converges in fewer sweeps; docs/knmf.md)");
  std::string balance = "responses";
  tool.option("--balance", balance,
              "'responses': each point's error is divided by its response's squared norm, so "
              "that every response counts alike; 'none': as Peers (bright responses count "
              "most)");
  kernels.add_to(tool, "Memory budget (the responses are held in memory)");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    const fs::path& clusters_path = kernels.clusters();
    if (terms->count() && match->count()) throw UsageError("give --terms or --match, not both");
    io::check_output(out, tool.standard().overwrite,
                     {responses_path, clusters_path, match_path, params});
    io::check_output(io::manifest_path(out), true,
                     {responses_path, clusters_path, match_path, params});
    kernels.check();
    if (balance != "responses" && balance != "none")
      throw UsageError("--balance must be 'responses' or 'none', got " + quote(balance));
    opt.normalise = balance == "responses";
    opt.extrapolate = !plain;
    if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
    opt.seed = tool.standard().seed;
    opt.memory_budget = kernels.memory_budget();

    const responses::Reader r(responses_path);
    const responses::Info& info = r.info();
    Progress progress = tool.progress();
    const factor::NmfKernels k = kernels.load(r, scaled(progress, 0, 0.05));
    std::size_t matched = 0;
    if (!match_path.empty()) {
      const auto m = factor::match_size(
          match_path, info, responses_path,
          [&](std::size_t bytes) { return factor::knmf_terms_for_bytes(info, k.count, bytes); },
          factor::knmf_bytes(info, 1, k.count), "a one-term model", "--terms");
      matched = m.bytes;
      opt.terms = m.size;
    }
    const factor::KnmfResult res = factor::factor_knmf(r, k, opt, scaled(progress, 0.05, 1));
    const io::Json processes = tool.processes_timing();
    if (!mpi::root()) return;
    factor::write_nmf_model(out, res.model);

    const factor::NmfSummary& s = res.summary;
    io::Manifest m = tool.manifest("model-knmf/1");
    m.add_input(responses_path);
    if (!clusters_path.empty()) m.add_input(clusters_path);
    if (!match_path.empty()) m.add_input(match_path);
    if (!params.empty()) m.add_input(params);
    m.add_output(out);
    factor::describe_nmf_fit(
        m, res.model, k, s,
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    if (!match_path.empty()) m.stats()["matched_bytes"] = matched;
    m["alpha"] = opt.alpha;
    m["balance"] = balance;
    m["extrapolation"] = opt.extrapolate;
    m.stats()["extrapolated_steps"] = res.extrapolated;
    m.timing().update(processes);
    m.stats()["start"] = {{"iterations", res.start.iterations},
                          {"final_error", res.start.final_error},
                          {"relative_error_avg", res.start.relative_error_avg}};
    m.write(io::manifest_path(out));
    const std::size_t factored = res.model.factored_bytes();
    tool.note(s.BriefReport() + " (nmf's start: " + std::to_string(res.start.relative_error_avg) +
              "); compression 1/" +
              std::to_string(int(std::lround(double(info.bytes()) / double(factored)))) + " in " +
              out.string());
  });
}
