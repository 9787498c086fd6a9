// Benchmark: svd-ga on the paper-size marble (128 x 128 points, K_w = 39, 3 channels: 299 MB
// of responses), Kurt et al.'s Table 2 setting (K = 5, transform ID3).
//   build/bin/bench_svd_ga [examples/materials/marble.json] [fitness rows]   (make bench)
// Reports
//   - fitness evaluations per second of the fast fit (block power iteration, float32 sgemm,
//     warm-started from the previous evaluation as in a search), on all rows and on the
//     seeded row subsample the search uses,
//   - the same evaluation with a full SVD per channel (Eigen BDCSVD, double), measured in the
//     same run: the baseline,
//   - a whole run (population 30, 30 generations at most, K = 5, ID3, pagmo's sga + compass
//     search) and its final RMSE against an exact, full-data BDCSVD scoring of the same
//     chromosome.
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>

#include "factor/svdga.h"
#include "responses/responses.h"
#include "sim/truth.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }

// All threads' CPU time: the machine may be shared, so speed-ups are taken on it.
double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path material = argc > 1 ? argv[1] : "examples/materials/marble.json";
  const std::size_t rows = argc > 2 ? std::size_t(std::atol(argv[2])) : 2048;
  const fs::path dir = fs::temp_directory_path() / "tl-bench-svd-ga";
  const fs::path data_path = dir / "marble-paper.h5";
  fs::create_directories(dir);
  if (!fs::exists(data_path)) {
    std::printf("writing %s (rig-sim truth --preset paper)...\n", data_path.c_str());
    sim::write_truth(sim::load_material(material, "paper"), data_path, {});
  }
  const responses::Reader reader(data_path);
  const factor::SvdGaData data = factor::read_svdga_data(reader);
  const responses::Info& info = data.info;
  std::printf("data            %dx%d points, K_w=%d, %.1f MB of responses; K=5, ID3, %d threads\n",
              info.width, info.height, info.kernel_size, double(info.bytes()) / 1e6,
              omp_get_max_threads());

  factor::Transform t;
  t.id = 3;
  t.genes = {0.05, 0.05, 0.05, 2.0, 2.0, 2.0};
  t.channel_max = data.channel_max;
  const int terms = 5;

  auto rate = [&](const factor::SvdGaData& d, const char* label) {
    factor::SvdGaEvaluator e(d, terms);
    const double first = e.rmse(t);  // cold start
    const std::int64_t cold = e.iterations();
    factor::Transform u = t;
    const auto start = Clock::now();
    const double cpu0 = cpu_now();
    int n = 0;
    for (; n < 40 && (n < 3 || since(start) < 20); ++n) {
      u.genes[0] = t.genes[0] * (1 + 0.01 * (n % 5));  // as a search would move it
      e.rmse(u);
    }
    const double per_second = n / since(start), cpu_each = (cpu_now() - cpu0) / n;
    std::printf("%-15s %zu rows: %.2f evaluations/s (RMSE %.6g; block iterations per channel: "
                "%.1f cold, %.1f warm; %.3f CPU s each)\n",
                label, d.m(), per_second, first, cold / 3.0,
                double(e.iterations() - cold) / (3.0 * n), cpu_each);
    return cpu_each;
  };
  const double fast = rate(data, "fast, all");
  const factor::SvdGaData sub = factor::subsample_rows(data, rows, 1);
  const double fast_sub = rate(sub, "fast, subsample");

  auto start = Clock::now();
  const double cpu0 = cpu_now();
  const double exact_rmse = factor::svdga_rmse_exact(data, t, terms);
  const double exact_seconds = since(start), exact_cpu = cpu_now() - cpu0;
  std::printf("BDCSVD baseline %zu rows: %.4f evaluations/s (%.1f s each, %.1f CPU s; RMSE %.6g)\n",
              data.m(), 1 / exact_seconds, exact_seconds, exact_cpu, exact_rmse);
  std::printf("speed-up (CPU)  %.0fx on all rows, %.0fx with the %zu-row subsample\n",
              exact_cpu / fast, exact_cpu / fast_sub, sub.m());

  factor::SvdGaOptions opt;
  opt.terms = terms;
  opt.transform = 3;
  opt.population = 30;
  opt.generations = 30;
  opt.fitness_rows = rows;
  start = Clock::now();
  const double run_cpu0 = cpu_now();
  const factor::SvdGaResult res = factor::factor_svdga(data, opt);
  const double run_seconds = since(start), run_cpu = cpu_now() - run_cpu0;
  const double check = factor::svdga_rmse_exact(data, res.model.transform, terms);
  std::printf("whole run       %s in %.1f s, %.1f CPU s (search %.1f s)\n",
              res.summary.BriefReport().c_str(), run_seconds, run_cpu,
              res.summary.search_seconds);
  std::printf("chromosome      ");
  for (double g : res.model.transform.genes) std::printf("%.5g ", g);
  std::printf("\nexact scoring   RMSE %.6g, the run's %.6g: %+.3f%%\n", check, res.summary.rmse,
              100 * (res.summary.rmse - check) / check);
  return 0;
}
