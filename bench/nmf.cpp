// Benchmark: nmf on the paper-size marble (128 x 128 points, K = 39, 3 channels: 299 MB of
// responses), T = 16, one cluster (Peers' "Marble (close up)").
//   build/bin/bench_nmf [examples/materials/marble.json] [iterations]   (make bench builds it)
// Reports, per configuration, seconds per iteration (wall and all threads' CPU time, since the
// machine may be shared) and achieved GFLOP/s, counting 2 N K^2 T flops per support product
// and 18 products per iteration (6 per channel: (F H) .* G twice, F^T R, F^T Q, R H^T, Q H^T),
// next to
//   - the machine's own cblas_sgemm (square n = 2048, measured in the same run),
//   - a straightforward implementation: per point, loops over its window (no tiling, no
//     BLAS), the same products and flops; parallel over points,
//   - peak resident memory (getrusage) against the data size,
//   - a memory budget below the data size (100 MB): the streamed mode and its slowdown.
// Every configuration runs in a child process (fork before any thread exists), so each peak
// memory figure is its own.
#include "factor/nmf.h"

#include <cblas.h>
#include <omp.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "responses/responses.h"
#include "sim/truth.h"
#include "util/load.h"
#include "util/rng.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

using Clock = std::chrono::steady_clock;

double cpu_now() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

double peak_mb() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_maxrss) * 1024.0 / 1e6;
}

// Runs `work` in a child process and returns what it printed into the pipe.
std::string in_child(const std::function<std::string()>& work) {
  int fd[2];
  if (pipe(fd) != 0) std::exit(1);
  std::fflush(stdout);
  const pid_t pid = fork();
  if (pid == 0) {
    close(fd[0]);
    std::string out;
    try {
      out = work();
    } catch (const std::exception& e) {
      out = std::string("error: ") + e.what();
    }
    if (write(fd[1], out.data(), out.size()) < 0) _exit(1);
    close(fd[1]);
    _exit(0);
  }
  close(fd[1]);
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = read(fd[0], buf, sizeof buf)) > 0;) out.append(buf, std::size_t(n));
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  return out;
}

std::string fmt(const char* f, auto... v) {
  char buf[512];
  std::snprintf(buf, sizeof buf, f, v...);
  return buf;
}

// Square sgemm: wall GFLOP/s, CPU GFLOP/s per core (flops / CPU seconds).
std::string sgemm_rate(int threads) {
  openblas_set_num_threads(threads);
  omp_set_num_threads(threads);
  const int n = 2048;
  std::vector<float> a(std::size_t(n) * n), b(a.size()), c(a.size());
  Rng rng(1);
  for (auto& v : a) v = float(rng.uniform());
  for (auto& v : b) v = float(rng.uniform());
  cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, n, n, n, 1, a.data(), n, b.data(), n, 0,
              c.data(), n);  // warm-up
  double best = 1e30, best_cpu = 1e30;
  for (int rep = 0; rep < 3; ++rep) {
    const auto t0 = Clock::now();
    const double c0 = cpu_now();
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, n, n, n, 1, a.data(), n, b.data(), n, 0,
                c.data(), n);
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
    best_cpu = std::min(best_cpu, cpu_now() - c0);
  }
  const double flops = 2.0 * n * n * double(n);
  return fmt("%.1f %.1f", flops / best / 1e9, flops / best_cpu / 1e9);
}

struct Run {
  double wall = 0, cpu = 0, peak = 0, rel_avg = 0;
  bool streamed = false;
  double planned = 0;
};

Run parse(const std::string& s) {
  Run r;
  int streamed = 0;
  if (std::sscanf(s.c_str(), "%lf %lf %lf %lf %d %lf", &r.wall, &r.cpu, &r.peak, &r.rel_avg,
                  &streamed, &r.planned) != 6) {
    std::fprintf(stderr, "bench: a run failed: %s\n", s.c_str());
    std::exit(1);
  }
  r.streamed = streamed;
  return r;
}

std::string run_nmf(const fs::path& data, int tile, int iterations, std::size_t budget) {
  const responses::Reader r(data);
  const factor::NmfKernels k = factor::single_cluster(r, "mean", 1e-4);
  factor::NmfOptions opt;
  opt.terms = 16;
  opt.iterations = iterations;
  opt.tolerance = 0;
  opt.tile = tile;
  opt.memory_budget = budget;
  const factor::NmfResult res = factor::factor_nmf(r, k, opt);
  const auto& s = res.summary;
  return fmt("%.6f %.6f %.1f %.6f %d %.1f", s.seconds_per_iteration, s.cpu_seconds_per_iteration,
             peak_mb(), s.relative_error_avg, int(s.streamed), double(s.memory_planned) / 1e6);
}

// The straightforward form: point by point over its window, no tiles, no BLAS. Same
// multiplicative updates and flops; H's sums gathered per thread and added in order.
std::string run_straightforward(const fs::path& data, int iterations) {
  const responses::Reader r(data);
  const auto& info = r.info();
  const factor::NmfKernels k = factor::single_cluster(r, "mean", 1e-4);
  const int W = info.width, Hh = info.height, K = info.kernel_size, h = K / 2, T = 16;
  const std::size_t N = std::size_t(W) * Hh, per = info.window() * 3;
  std::vector<float> R(N * per);
  for (int y = 0; y < Hh; ++y)
    r.read_rows(y, 1, std::span<float>(R.data() + std::size_t(y) * W * per, W * per));
  const int threads = omp_get_max_threads();
  std::vector<float> F(N * T), Ht(N * T);  // H transposed: [o][t], so term loops are contiguous
  std::vector<float> acc(std::size_t(threads) * 2 * N * T);
  double total = 0, total_cpu = 0;
  for (int c = 0; c < 3; ++c) {
    Rng rng(1, c);
    for (auto& v : F) v = float(0.5 * (0.001 + rng.uniform()));
    for (auto& v : Ht) v = float(0.5 * (0.001 + rng.uniform()));
    for (int it = 0; it < iterations; ++it) {
      const auto t0 = Clock::now();
      const double c0 = cpu_now();
      std::fill(acc.begin(), acc.end(), 0.0f);
#pragma omp parallel
      {
        float* num = acc.data() + std::size_t(omp_get_thread_num()) * 2 * N * T;
        float* den = num + N * T;
#pragma omp for schedule(static)
        for (int i = 0; i < int(N); ++i) {
          const int x = i % W, y = i / W;
          const float* f = F.data() + std::size_t(i) * T;
          for (int dy = -h; dy <= h; ++dy)
            for (int dx = -h; dx <= h; ++dx) {
              if (!factor::in_support(info, x, y, dx, dy)) continue;
              const std::size_t o = std::size_t(y + dy) * W + x + dx;
              const std::size_t kk = responses::window_index(K, dx, dy, c);
              const float* ho = Ht.data() + o * T;
              float p = 0;
              for (int t = 0; t < T; ++t) p += f[t] * ho[t];
              const float q = p * k.kernels[kk], v = R[i * per + kk];
              for (int t = 0; t < T; ++t) {
                num[o * T + t] += f[t] * v;
                den[o * T + t] += f[t] * q;
              }
            }
        }
      }
      for (std::size_t j = 0; j < N * T; ++j) {
        float n = 0, d = 0;
        for (int th = 0; th < threads; ++th) {
          n += acc[std::size_t(th) * 2 * N * T + j];
          d += acc[std::size_t(th) * 2 * N * T + N * T + j];
        }
        Ht[j] *= n / std::max(d, 1e-30f);
      }
#pragma omp parallel for schedule(static)
      for (int i = 0; i < int(N); ++i) {
        const int x = i % W, y = i / W;
        float* f = F.data() + std::size_t(i) * T;
        float nf[64] = {}, df[64] = {};
        for (int dy = -h; dy <= h; ++dy)
          for (int dx = -h; dx <= h; ++dx) {
            if (!factor::in_support(info, x, y, dx, dy)) continue;
            const std::size_t o = std::size_t(y + dy) * W + x + dx;
            const std::size_t kk = responses::window_index(K, dx, dy, c);
            const float* ho = Ht.data() + o * T;
            float p = 0;
            for (int t = 0; t < T; ++t) p += f[t] * ho[t];
            const float q = p * k.kernels[kk], v = R[i * per + kk];
            for (int t = 0; t < T; ++t) {
              nf[t] += v * ho[t];
              df[t] += q * ho[t];
            }
          }
        for (int t = 0; t < T; ++t) f[t] *= nf[t] / std::max(df[t], 1e-30f);
      }
      total += std::chrono::duration<double>(Clock::now() - t0).count();
      total_cpu += cpu_now() - c0;
    }
  }
  return fmt("%.6f %.6f %.1f 0 0 0", total / iterations, total_cpu / iterations, peak_mb());
}

}  // namespace

int main(int argc, char** argv) {
  const fs::path material = argc > 1 ? argv[1] : "examples/materials/marble.json";
  const int iterations = argc > 2 ? std::atoi(argv[2]) : 5;
  const fs::path dir = fs::temp_directory_path() / "tl-bench-nmf";
  const fs::path data = dir / "marble-paper.h5";
  fs::create_directories(dir);
  if (!fs::exists(data)) {
    std::printf("writing %s (rig-sim truth --preset paper)...\n", data.c_str());
    const std::string done = in_child([&] {
      sim::write_truth(sim::load_material(material, "paper"), data, {});
      return std::string("ok");
    });
    if (done != "ok") {
      std::fprintf(stderr, "bench: %s\n", done.c_str());
      return 1;
    }
  }
  const responses::Info info = responses::Reader(data).info();
  const int threads = omp_get_num_procs();
  const double product = factor::support_product_flops(info, 16);
  const double per_iteration = 18 * product;
  const double data_mb = double(info.bytes()) / 1e6;
  std::printf(
      "data            %dx%d points, K=%d, %.1f MB of responses; T=16, C=1, %d iterations\n",
      info.width, info.height, info.kernel_size, data_mb, iterations);
  std::printf(
      "flop count      2 N K^2 T = %.1f MFLOP per support product, 18 per iteration = "
      "%.2f GFLOP\n",
      product / 1e6, per_iteration / 1e9);
  std::printf("OpenBLAS        %s, core %s; %d cores; load average now %.1f\n",
              openblas_get_config(), openblas_get_corename(), threads, load_average());

  double s1 = 0, s1c = 0, sn = 0, snc = 0;
  std::sscanf(in_child([] { return sgemm_rate(1); }).c_str(), "%lf %lf", &s1, &s1c);
  std::sscanf(in_child([&] { return sgemm_rate(threads); }).c_str(), "%lf %lf", &sn, &snc);
  std::printf(
      "cblas_sgemm     n=2048: 1 thread %.1f GFLOP/s; %d threads %.1f GFLOP/s (wall), "
      "%.1f GFLOP/s per CPU-second\n",
      s1, threads, sn, snc);

  // Wall figures compare with sgemm on every core; CPU figures (flops per CPU-second of all
  // threads) with sgemm's per CPU-second, which stays meaningful when others share the cores.
  std::printf("\n%-28s %8s %8s %8s %8s %7s %7s %8s %6s\n", "configuration", "s/iter", "CPU s/it",
              "GFLOP/s", "GF/CPUs", "%sgemm", "%sgCPU", "peak MB", "/data");
  auto row = [&](const std::string& name, const Run& r) {
    const double wall = per_iteration / r.wall / 1e9, cpu = per_iteration / r.cpu / 1e9;
    std::printf("%-28s %8.3f %8.3f %8.1f %8.1f %6.0f%% %6.0f%% %8.0f %6.2f\n", name.c_str(), r.wall,
                r.cpu, wall, cpu, 100 * wall / sn, 100 * cpu / snc, r.peak, r.peak / data_mb);
  };
  Run best;
  int best_tile = 0;
  for (int tile : {4, 8, 12, 16, 24, 32}) {
    const Run r = parse(in_child([&] { return run_nmf(data, tile, iterations, 0); }));
    row("tiled, in memory, b=" + std::to_string(tile), r);
    if (!best_tile || r.cpu < best.cpu) best = r, best_tile = tile;
  }
  const Run plain = parse(in_child([&] { return run_straightforward(data, 1); }));
  row("straightforward (per point)", plain);

  const std::size_t budget = 100'000'000;
  const int stream_tile = 8;
  const Run mem8 = parse(in_child([&] { return run_nmf(data, stream_tile, iterations, 0); }));
  const Run streamed =
      parse(in_child([&] { return run_nmf(data, stream_tile, iterations, budget); }));
  row("streamed, 100 MB, b=8", streamed);
  std::printf(
      "\nbest tile b=%d: %.3f s/iteration, %.1f GFLOP/s = %.0f%% of sgemm's %.1f (wall); "
      "%.1f GFLOP per CPU-second = %.0f%% of sgemm's %.1f; %.1fx faster than the "
      "straightforward form (CPU)\n",
      best_tile, best.wall, per_iteration / best.wall / 1e9,
      100 * per_iteration / best.wall / 1e9 / sn, sn, per_iteration / best.cpu / 1e9,
      100 * per_iteration / best.cpu / 1e9 / snc, snc, plain.cpu / best.cpu);
  std::printf(
      "streamed (budget 100 MB, planned %.0f MB, peak %.0f MB, %s): %.3f s/iteration "
      "(CPU %.3f) vs %.3f (CPU %.3f) in memory at b=8: %.2fx wall, %.2fx CPU\n",
      streamed.planned, streamed.peak, streamed.streamed ? "streamed" : "NOT streamed",
      streamed.wall, streamed.cpu, mem8.wall, mem8.cpu, streamed.wall / mem8.wall,
      streamed.cpu / mem8.cpu);
  std::printf("relative error avg after %d iterations: %.4f (in memory), %.4f (streamed)\n",
              iterations, mem8.rel_avg, streamed.rel_avg);
}
