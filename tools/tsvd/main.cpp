// tsvd: the plain truncated-SVD baseline of responses.h5, at a given rank or at the storage of
// another model.
#include <chrono>
#include <cmath>
#include <filesystem>

#include "cli/tool.h"
#include "factor/model.h"
#include "factor/tsvd.h"
#include "io/manifest.h"
#include "mpi/comm.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  tsvd truth.h5 --rank 29 -o model-tsvd.h5\n"
    "  tsvd truth.h5 --match model-nmf.h5 -o model-tsvd.h5\n"
    "      the largest rank whose model is no larger than model-nmf.h5's\n"
    "  mpirun -np 4 tsvd responses.h5 --rank 29 -o model-tsvd.h5\n"
    "      four processes share the work (docs/scaling.md); the same model\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("tsvd",
                 "Approximate measured responses by a plain truncated SVD: per colour channel, "
                 "the best rank-r approximation of the N x K^2 matrix R'(xi, d), no kernel "
                 "divided out. The baseline that nmf and svd-ga are compared with at equal "
                 "storage.",
                 kExamples);
  tool.distribute();
  fs::path responses_path, match_path;
  factor::TsvdOptions opt;
  tool.app()
      .add_option("responses", responses_path, "Input responses.h5 (responses/1)")
      ->required();
  tool.describe_output("Output model-tsvd.h5 (a manifest is written beside it as .json)");
  auto* rank =
      tool.option("--rank", opt.rank, "Rank r of every channel, 1 to min(N, K^2)", 1, 1 << 20);
  auto* match = tool.option("--match", match_path,
                            "A model of the same responses: take the largest rank whose "
                            "float32 storage does not exceed its factored bytes");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    if (rank->count() + match->count() != 1)
      throw UsageError("give exactly one of --rank and --match");
    io::check_output(out, tool.standard().overwrite, {responses_path, match_path, params});
    io::check_output(io::manifest_path(out), true, {responses_path, match_path, params});

    const responses::Reader r(responses_path);
    const responses::Info& info = r.info();
    std::size_t matched_bytes = 0;
    if (!match_path.empty()) {
      const auto m = factor::match_size(
          match_path, info, responses_path,
          [&](std::size_t bytes) { return factor::tsvd_rank_for_bytes(info, bytes); },
          factor::tsvd_bytes(info, 1), "a rank-1 model", "--rank");
      matched_bytes = m.bytes;
      opt.rank = m.size;
    }
    const factor::TsvdModelData model = factor::factor_tsvd(r, opt, tool.progress());
    const io::Json processes = tool.processes_timing();
    if (!mpi::root()) return;
    factor::write_tsvd_model(out, model);

    io::Manifest m = tool.manifest("model-tsvd/1");
    m.add_input(responses_path);
    if (!match_path.empty()) m.add_input(match_path);
    if (!params.empty()) m.add_input(params);
    m.add_output(out);
    m["rank"] = opt.rank;
    m["kernel_size"] = info.kernel_size;
    m["grid"] = {info.width, info.height};
    m["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
    m["pixel_pitch_mm"] = info.pixel_pitch_mm;
    const std::size_t factored = model.factored_bytes();
    m.stats() = {{"points", info.width * info.height},
                 {"rank", opt.rank},
                 {"captured", {model.captured[0], model.captured[1], model.captured[2]}},
                 {"factored_bytes", factored},
                 {"original_bytes", info.bytes()},
                 {"compression_ratio", double(factored) / double(info.bytes())}};
    if (!match_path.empty()) m.stats()["matched_bytes"] = matched_bytes;
    m.timing().update(
        {{"seconds",
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()}});
    m.timing().update(processes);
    m.write(io::manifest_path(out));
    tool.note("rank " + std::to_string(opt.rank) + ", " + std::to_string(factored) + " bytes (1/" +
              std::to_string(int(std::lround(double(info.bytes()) / double(factored)))) +
              " of the responses) in " + out.string());
  });
}
