// Benchmark: knmf on the paper-size marble (128 x 128 points, K = 39, 3 channels: 299 MB of
// responses), T = 15 (nmf's storage at T = 16), one cluster.
//   build/bin/bench_knmf [examples/materials/marble.json] [iterations]   (make bench builds it)
// Reports, with the load average before and after (the machine may be shared):
//   - the weighted Gram kernels of lib/factor/cd.h (portable and AVX2: those the CPU has)
//     at a window's size (m = K^2 = 1521 vectors) and the widths knmf meets, in GFLOP/s
//     counting 2 m T^2 flops per call (the full matrix, though the kernels compute the blocks
//     on and above the diagonal),
//   - knmf with plain block coordinate descent and with extrapolation (the default), from the
//     same start, for the same number of sweeps: seconds per sweep, and the sweeps and seconds
//     the extrapolated fit takes to reach the error plain descent ends at; that ratio is the
//     speed-up, measured in this run.
// The data file is shared with bench_nmf (TMPDIR/tl-bench-nmf/marble-paper.h5).
#include <omp.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <vector>

#include "factor/cd.h"
#include "factor/knmf.h"
#include "responses/responses.h"
#include "sim/truth.h"
#include "util/load.h"
#include "util/rng.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

using Clock = std::chrono::steady_clock;

double total(const std::array<double, 3>& e) {
  return e[0] + e[1] + e[2];
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path material = argc > 1 ? argv[1] : "examples/materials/marble.json";
  const int iterations = argc > 2 ? std::atoi(argv[2]) : 40;
  if (iterations < 1) {
    std::fprintf(stderr, "bench_knmf: error: iterations must be at least 1\n");
    return 2;
  }
  const fs::path dir = fs::temp_directory_path() / "tl-bench-nmf";
  const fs::path data = dir / "marble-paper.h5";
  fs::create_directories(dir);
  if (!fs::exists(data)) {
    std::printf("writing %s (rig-sim truth --preset paper)...\n", data.c_str());
    sim::write_truth(sim::load_material(material, "paper"), data, {});
  }
  const responses::Reader r(data);
  const responses::Info& info = r.info();
  std::printf("data            %dx%d points, K=%d, %.1f MB of responses; %d threads; load average "
              "%.2f\n",
              info.width, info.height, info.kernel_size, double(info.bytes()) / 1e6,
              omp_get_max_threads(), load_average());

  // The Gram kernels at a window's size.
  const int m = int(info.window());
  std::printf("\nGram kernels, m = %d vectors, GFLOP/s (2 m T^2 flops per call)\n%-10s", m, "T");
  const std::vector<int> widths = {4, 8, 15, 16, 20, 30};
  for (int T : widths) std::printf(" %8d", T);
  std::printf("\n");
  for (const auto& [name, gram] : factor::cd::gram_kernels()) {
    std::printf("%-10s", name.c_str());
    for (int T : widths) {
      Rng rng(3);
      std::vector<float> u(std::size_t(m) * T), w(m), A(std::size_t(T) * T);
      std::vector<const float*> rows(m);
      for (auto& v : u) v = float(rng.uniform());
      for (int j = 0; j < m; ++j) w[j] = float(rng.uniform()), rows[j] = u.data() + j * T;
      int calls = 0;
      const auto t0 = Clock::now();
      double seconds = 0;
      while (seconds < 0.2) {
        for (int k = 0; k < 64; ++k) gram(rows.data(), w.data(), m, T, A.data());
        calls += 64;
        seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      }
      std::printf(" %8.1f", 2.0 * m * T * T * calls / seconds / 1e9);
    }
    std::printf("\n");
  }

  // knmf, plain and extrapolated, from the same start.
  const factor::NmfKernels k = factor::single_cluster(r, "mean", 1e-4);
  factor::KnmfOptions opt;
  opt.terms = 15;
  opt.iterations = iterations;
  opt.tolerance = 0;
  std::printf("\nknmf, T = %d, %d sweeps after nmf's start (%d iterations)\n", opt.terms,
              iterations, opt.start_iterations);
  opt.extrapolate = false;
  const factor::KnmfResult plain = factor::factor_knmf(r, k, opt);
  opt.extrapolate = true;
  const factor::KnmfResult fast = factor::factor_knmf(r, k, opt);
  const auto line = [](const char* name, const factor::KnmfResult& res) {
    std::printf("%-13s %6.3f s/sweep, error %.5g, relative error avg %.5f, %d extrapolated steps "
                "kept\n",
                name, res.summary.seconds_per_iteration, total(res.summary.final_error),
                res.summary.relative_error_avg, res.extrapolated);
  };
  line("plain", plain);
  line("extrapolated", fast);
  const double target = total(plain.summary.final_error);
  const auto& h = fast.model.error_history;
  const std::size_t first = h.size() - std::size_t(fast.summary.iterations);
  int reached = 0;
  for (std::size_t i = first; i < h.size() && !reached; ++i)
    if (total(h[i]) <= target) reached = int(i - first) + 1;
  if (reached) {
    const double plain_s = iterations * plain.summary.seconds_per_iteration;
    const double fast_s = reached * fast.summary.seconds_per_iteration;
    std::printf("extrapolated reaches plain's %d-sweep error in %d sweeps: %.1f s against %.1f s, "
                "%.2fx faster\n",
                iterations, reached, fast_s, plain_s, plain_s / fast_s);
  } else {
    std::printf("extrapolated does not reach plain's %d-sweep error in %d sweeps\n", iterations,
                iterations);
  }
  std::printf("load average   %.2f at the end\n", load_average());
}
