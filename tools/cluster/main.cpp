// cluster: groups the responses into basis materials by their radial fall-off (k-means) and
// forms each cluster's homogeneous kernel g_c(d) (Peers et al. 2006, section 5.4).
#include <chrono>
#include <filesystem>

#include "cli/tool.h"
#include "factor/cluster.h"
#include "factor/clusters.h"
#include "io/manifest.h"
#include "mpi/comm.h"
#include "responses/responses.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  cluster responses.h5 --clusters 2 -o clusters.h5\n"
    "      two basis materials (e.g. the two marbles of a checkerboard), mean kernels\n"
    "  cluster responses.h5 --clusters 5 --kernel max --eps 1e-4 --seed 7 -o clusters.h5\n"
    "  mpirun -np 4 cluster responses.h5 --clusters 2 -o clusters.h5\n"
    "      four processes share the features and kernels (docs/scaling.md); the same file\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("cluster",
                 "Cluster the responses of a responses.h5 into basis materials by their radial "
                 "fall-off (k-means) and form each cluster's homogeneous kernel g_c(d); writes "
                 "clusters.h5 for nmf.",
                 kExamples);
  tool.distribute();
  fs::path input;
  factor::ClusterOptions opt;
  std::string normalise = factor::to_string(opt.feature.normalise);
  int clusters = 0;
  tool.app().add_option("responses", input, "Responses to cluster (responses.h5)")->required();
  tool.describe_output("Output clusters.h5 (a manifest is written beside it as .json)");
  tool.option("-c,--clusters", clusters, "Number of clusters: one per basis material of the sample",
              1, 1 << 20)
      ->required();
  tool.option("--kernel", opt.kernel_mode, "Kernel of a cluster: mean or max of its responses");
  tool.option("--eps", opt.eps, "Floor of each kernel, relative to its maximum per channel");
  tool.option("--normalise", normalise,
              "Feature scale: sum, peak (keep the colour) or channel-sum, channel-peak");
  tool.flag("--log", opt.feature.log, "Cluster the logarithm of the normalised fall-off");
  tool.option("--attempts", opt.kmeans.attempts, "k-means runs from different seeds", 1, 1000);
  tool.option("--iterations", opt.kmeans.max_iterations, "k-means iterations per run", 1, 1 << 20);

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    opt.kmeans.clusters = clusters;
    opt.kmeans.seed = tool.standard().seed;
    if (!factor::normalise_from_string(normalise, &opt.feature.normalise))
      throw UsageError("--normalise: " + quote(normalise) +
                       " is not one of sum, peak, "
                       "channel-sum, channel-peak");
    if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
    io::check_output(out, tool.standard().overwrite, {input});
    io::check_output(io::manifest_path(out), true, {input});

    const responses::Reader rd(input);
    const factor::ClusterRun run = factor::cluster_responses(rd, opt, tool.progress());
    const io::Json processes = tool.processes_timing();
    if (!mpi::root()) return;
    factor::write_clusters(out, run.clusters);

    const factor::Clusters& c = run.clusters;
    io::Manifest m = tool.manifest("clusters/1");
    m.add_input(input);
    if (!tool.standard().params_file.empty()) m.add_input(tool.standard().params_file);
    m.add_output(out, {std::size_t(c.height), std::size_t(c.width)}, "int32");
    m["clusters"] = c.count;
    m["kernel_mode"] = c.kernel_mode;
    m["eps"] = c.eps;
    m["kernel_size"] = c.kernel_size;
    m["grid"] = {c.width, c.height};
    m["feature"] = {{"size", c.feature_size},
                    {"normalise", factor::to_string(opt.feature.normalise)},
                    {"log", opt.feature.log}};
    m.stats() = {{"points", c.points()},
                 {"unmeasured", run.unmeasured},
                 {"sizes", run.sizes},
                 {"compactness", run.compactness}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.timing().update(processes);
    m.write(io::manifest_path(out));
    std::string sizes;
    for (const auto s : run.sizes) sizes += (sizes.empty() ? "" : ", ") + std::to_string(s);
    tool.note(std::to_string(c.count) + " clusters of " + sizes + " points in " + out.string());
  });
}
