// svd-ga: factors responses.h5 into Kurt et al.'s model (GA-tuned transform + rank-K SVD).
#include <chrono>
#include <cmath>
#include <filesystem>

#include "cli/tool.h"
#include "factor/model.h"
#include "factor/svdga.h"
#include "factor/tsvd.h"
#include "io/manifest.h"
#include "mpi/comm.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  svd-ga truth.h5 -o model-svdga.h5\n"
    "      transform ID3, 5 terms per channel, pagmo's sga (population 30, 30 generations)\n"
    "  svd-ga responses.h5 --transform 0 --terms 1 -o model-svdga.h5\n"
    "      the untransformed rank-1 model (no search)\n"
    "  svd-ga responses.h5 --algorithm cmaes --fitness-rows 2000 --seed 7 -o model-svdga.h5\n"
    "      search with CMA-ES on 2000 seeded rows; the final model uses every row\n"
    "  svd-ga truth.h5 --match model-nmf.h5 -o model-svdga.h5\n"
    "      as many terms as fit in model-nmf.h5's storage (equal-storage comparisons)\n"
    "  mpirun -np 4 svd-ga responses.h5 -o model-svdga.h5\n"
    "      four processes share every fitness evaluation; the same model\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("svd-ga",
                 "Factor measured responses into Kurt et al.'s model: a transformation of "
                 "R'(xi, d) tuned by a genetic algorithm, then K rank-1 terms per colour channel, "
                 "each the best rank-1 fit of the residual of the terms before.",
                 kExamples);
  tool.distribute();
  fs::path responses_path, match_path;
  factor::SvdGaOptions opt;
  int fitness_rows = 0;
  tool.app()
      .add_option("responses", responses_path, "Input responses.h5 (responses/1)")
      ->required();
  tool.describe_output("Output model-svdga.h5 (a manifest is written beside it as .json)");
  auto* terms =
      tool.option("--terms", opt.terms, "Rank-1 terms K per colour channel (1..kernel_size^2)",
                  INT32_MIN, INT32_MAX);
  auto* match = tool.option("--match", match_path,
                            "A model of the same responses: take the most terms whose float32 "
                            "storage, K (N + 1 + K^2) per channel, does not exceed its factored "
                            "bytes (instead of --terms)");
  tool.option("--transform", opt.transform,
              "Transformation ID: 0 none, 1 ln(1+R/a_s), 2 ln(a_d+R/a_s), 3 linear within "
              "|d| <= range, ln(1+R/(a_s max)) outside (docs/svd-ga.md)",
              INT32_MIN, INT32_MAX);
  tool.option("--algorithm", opt.algorithm, "Optimiser from pagmo2: sga, cmaes or de");
  tool.option("--population", opt.population, "Individuals per generation", 5, 100000);
  tool.option("--generations", opt.generations, "Generations at most", 1, 1000000);
  tool.option("--stall", opt.stall, "Stop after this many generations without improvement", 1,
              1000000);
  tool.option("--stall-tolerance", opt.stall_tolerance,
              "An improvement lowers the best RMSE by more than this fraction");
  tool.option("--fitness-rows", fitness_rows,
              "Rows (measured points) the search scores, a seeded subsample; 0: all", 0, INT32_MAX);
  tool.option("--refine", opt.refine_evaluations,
              "Evaluations of the bounded local refinement (compass search) of the best; 0: none",
              0, 1000000);
  tool.option("--scale-min", opt.bounds.scale_lo, "Lower bound of a_s and a_d");
  tool.option("--scale-max", opt.bounds.scale_hi, "Upper bound of a_s and a_d");
  tool.option("--range-min", opt.bounds.range_lo, "Lower bound of ID3's range (grid points)");
  tool.option("--range-max", opt.bounds.range_hi,
              "Upper bound of ID3's range (grid points); negative: kernel_size/2 * sqrt(2)");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    if (terms->count() && match->count())
      throw UsageError("give at most one of --terms and --match");
    io::check_output(out, tool.standard().overwrite, {responses_path, match_path, params});
    io::check_output(io::manifest_path(out), true, {responses_path, match_path, params});
    opt.seed = tool.standard().seed;
    opt.fitness_rows = std::size_t(fitness_rows);
    if (std::string why; !opt.IsValid(&why)) throw UsageError(why);

    const responses::Reader r(responses_path);
    const responses::Info& info = r.info();
    std::size_t matched_bytes = 0;
    if (!match_path.empty()) {
      // K terms of Kurt's model are stored as K rank-1 terms of the truncated SVD are:
      // 3 K (N + 1 + K^2) floats, so the same count answers.
      const auto m = factor::match_size(
          match_path, info, responses_path,
          [&](std::size_t bytes) { return factor::tsvd_rank_for_bytes(info, bytes); },
          factor::tsvd_bytes(info, 1), "a one-term model", "--terms");
      matched_bytes = m.bytes;
      opt.terms = m.size;
    }
    if (std::size_t(opt.terms) > info.window())
      throw UsageError("--terms " + std::to_string(opt.terms) + " exceeds kernel_size^2 = " +
                       std::to_string(info.window()) + " of " + quote(responses_path.string()));
    Progress progress = tool.progress();
    const factor::SvdGaData data = factor::read_svdga_data(r, scaled(progress, 0, 0.05));
    const factor::SvdGaResult res = factor::factor_svdga(data, opt, scaled(progress, 0.05, 1));
    const io::Json processes = tool.processes_timing();
    if (!mpi::root()) return;
    factor::write_svdga_model(out, res.model);

    const factor::SvdGaSummary& s = res.summary;
    const factor::SvdGaModelData& model = res.model;
    io::Manifest m = tool.manifest("model-svdga/1");
    m.add_input(responses_path);
    if (!match_path.empty()) m.add_input(match_path);
    if (!params.empty()) m.add_input(params);
    m.add_output(out);
    m["terms"] = opt.terms;
    m["transform_id"] = opt.transform;
    m["chromosome"] = model.transform.genes;
    m["gene_names"] = factor::Transform::gene_names(opt.transform);
    m["channel_max"] = model.transform.channel_max;
    m["kernel_size"] = info.kernel_size;
    m["grid"] = {info.width, info.height};
    m["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
    m["pixel_pitch_mm"] = info.pixel_pitch_mm;
    // The paper counts doubles: K (N + 1 + K^2) per channel against N K^2 per channel.
    const std::size_t values = model.f.size() + model.s.size() + model.v.size();
    const std::size_t original = info.bytes() / sizeof(float);
    m.stats() = {{"points", info.width * info.height},
                 {"rows", s.rows},
                 {"search_rows", s.search_rows},
                 {"rmse", s.rmse},
                 {"search_rmse", s.search_rmse},
                 {"ga_rmse", s.ga_rmse},
                 {"id0_rmse", s.id0_rmse},
                 {"gain_over_id0", s.gain_over_id0},
                 {"generations", s.generations},
                 {"stopped_by", s.stopped_by},
                 {"evaluations", s.evaluations},
                 {"factored_bytes", values * sizeof(float)},
                 {"original_bytes", original * sizeof(float)},
                 {"factored_bytes_double", values * sizeof(double)},
                 {"original_bytes_double", original * sizeof(double)},
                 {"compression_ratio", double(values) / double(original)}};
    if (!match_path.empty()) m.stats()["matched_bytes"] = matched_bytes;
    m.timing().update(
        {{"seconds",
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()},
         {"search_seconds", s.search_seconds}});
    m.timing().update(processes);
    m.write(io::manifest_path(out));
    tool.note("ID" + std::to_string(opt.transform) + ", " + s.BriefReport() + "; compression 1/" +
              std::to_string(int(std::lround(double(original) / double(values)))) + " in " +
              out.string());
  });
}
