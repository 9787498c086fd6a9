// Benchmark: seconds and peak memory to write the paper-size marble ground truth
// (128 x 128 points, K = 39, 3 channels: 299 MB of responses), and the share of that spent
// computing Rd versus compressing and writing it.
//   build/bin/bench_truth [examples/materials/marble.json]      (make bench builds it)
#include <sys/resource.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>

#include "sim/truth.h"

namespace fs = std::filesystem;

int main(int argc, char** argv) {
  const fs::path material = argc > 1 ? argv[1] : "examples/materials/marble.json";
  const tl::sim::Material m = tl::sim::load_material(material, "paper");
  const fs::path dir = fs::temp_directory_path() / ("tl-bench-truth-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  using clock = std::chrono::steady_clock;

  auto t0 = clock::now();
  const tl::sim::Truth truth(m);
  std::vector<float> rows(std::size_t(m.width) * m.kernel_size * m.kernel_size * 3 * 4);
  for (int y = 0; y < m.height; y += 4) truth.rows(y, 4, rows);
  const double compute = std::chrono::duration<double>(clock::now() - t0).count();

  t0 = clock::now();
  tl::sim::write_truth(m, dir / "truth.h5", {});
  const double total = std::chrono::duration<double>(clock::now() - t0).count();

  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  std::printf("material            %s (paper preset: %dx%d, K=%d)\n", m.name.c_str(), m.width,
              m.height, m.kernel_size);
  std::printf("responses           %.1f MB raw, %.1f MB on disk\n",
              m.width * m.height * double(m.kernel_size * m.kernel_size * 3 * 4) / 1e6,
              fs::file_size(dir / "truth.h5") / 1e6);
  std::printf("compute Rd only     %.2f s\n", compute);
  std::printf("write truth (total) %.2f s\n", total);
  std::printf("peak RSS            %.1f MB\n", ru.ru_maxrss / 1024.0);
  fs::remove_all(dir);
}
