// Relighting throughput: a Peers model (model-nmf/1, in memory) of a 256 x 256 grid with
// K = 21 and 16 terms, lit by a full white image (every response evaluated) and by a sparse
// dot image (only the lit points' responses evaluated), with 1 and 2 threads; and the albedo
// map of the same model. Prints the best wall time of a few repetitions (the least disturbed
// run) and the model's responses evaluated per second.
//
//   make bench && build/bin/bench_relight
#include "render/relight.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>

#include "export/textures.h"
#include "factor/nmf_model.h"
#include "util/rng.h"

namespace {

using namespace tl;
using Clock = std::chrono::steady_clock;

constexpr int kGrid = 256, kKernel = 21, kTerms = 16, kRepetitions = 3;

factor::NmfModelData make_model() {
  factor::NmfModelData m;
  m.info.width = m.info.height = kGrid;
  m.info.kernel_size = kKernel;
  m.info.roi = {0, 0, kGrid, kGrid};
  m.info.pixel_pitch_mm = 0.25;
  m.terms = kTerms;
  m.clusters = 1;
  const std::size_t N = m.points();
  Rng rng(3);
  m.F.resize(3 * N * kTerms);
  m.H.resize(3 * N * kTerms);
  for (float& v : m.F) v = float(rng.uniform());
  for (float& v : m.H) v = float(rng.uniform());
  m.labels.assign(N, 0);
  m.kernels.resize(std::size_t(kKernel) * kKernel * 3);
  for (float& v : m.kernels) v = float(1e-3 + rng.uniform());
  m.error_history = {{1, 1, 1}};
  m.eps = 1e-4;
  return m;
}

double best_seconds(const std::function<void()>& run) {
  double best = 1e30;
  for (int i = 0; i < kRepetitions; ++i) {
    const auto t0 = Clock::now();
    run();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main() {
  const auto model = factor::make_nmf_model(make_model());
  exr::Image white(kGrid, kGrid, 3), dots(kGrid, kGrid, 3);
  std::fill(white.pixels.begin(), white.pixels.end(), 1.0f);
  int lit_rows = 0;
  for (int y = 0; y < kGrid; y += 32, ++lit_rows)
    for (int x = 0; x < kGrid; x += 32)
      for (int c = 0; c < 3; ++c) dots.at(x, y, c) = 1.0f;
  const double responses = double(kGrid) * kGrid;
  std::printf("grid %dx%d, K = %d, %d terms (model-nmf, in memory)\n", kGrid, kGrid, kKernel,
              kTerms);
  std::printf("%-22s %8s %10s %16s\n", "case", "threads", "seconds", "responses/s");
  for (int threads : {1, 2}) {
    omp_set_num_threads(threads);
    const double w = best_seconds([&] { render::relight(*model, white); });
    std::printf("%-22s %8d %10.3f %16.0f\n", "relight white", threads, w, responses / w);
    const double d = best_seconds([&] { render::relight(*model, dots); });
    std::printf("%-22s %8d %10.3f %16s  (%d of %d rows lit)\n", "relight dots", threads, d, "-",
                lit_rows, kGrid);
    const double a = best_seconds([&] { textures::albedo_map(*model); });
    std::printf("%-22s %8d %10.3f %16.0f\n", "albedo map", threads, a, responses / a);
  }
  return 0;
}
