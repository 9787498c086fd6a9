// Throughput of the HDR merge and of black-level accumulation at the paper's camera size:
// 1392x1040, 10 bits, 8 exposures (multiples of the projector's 1/30 s, up to 2 s).
//   build/bin/bench_hdr_merge [repetitions]      (make bench builds it)
// Prints frames/s of merge_bracket (in memory, all threads and one), of the whole hdr-merge
// job (read raw/1, merge, write the EXR), and brackets/s of black-level accumulation.
#include <omp.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>

#include "acquire/raw.h"
#include "hdr/black.h"
#include "hdr/merge.h"
#include "hdr/mosaic.h"
#include "support/raw_synth.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

using Clock = std::chrono::steady_clock;

// Seconds per call of f, best of `reps` (the least disturbed by other load).
double best_seconds(int reps, const std::function<void()>& f) {
  double best = 1e30;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    f();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main(int argc, char** argv) {
  const int reps = argc > 1 ? std::max(1, std::atoi(argv[1])) : 10;
  synth::SynthOptions o;
  o.width = 1392;
  o.height = 1040;
  o.exposures = {1 / 30.0,  2 / 30.0,  4 / 30.0,  8 / 30.0,
                 16 / 30.0, 30 / 30.0, 45 / 30.0, 60 / 30.0};
  o.read_noise = 1;
  o.shot = 0.25;
  o.rate = synth::rate_map("decades", 30000, o.width, o.height);
  const acquire::RawBracket bracket = synth::synth_bracket(o);
  const int frames = static_cast<int>(o.exposures.size());
  const int threads = omp_get_max_threads();
  std::printf("bracket: %dx%d, %d exposures, 10 bits; %d threads available\n", o.width, o.height,
              frames, threads);

  hdr::HdrImage img;
  hdr::MergeStats st;
  for (int t : {threads, 1}) {
    omp_set_num_threads(t);
    const double s = best_seconds(reps, [&] { st = hdr::merge_bracket(bracket, {}, img); });
    std::printf(
        "merge_bracket, %d thread%s: %7.1f ms per bracket, %7.1f frames/s, %6.1f Mpixel/s\n", t,
        t == 1 ? " " : "s", 1e3 * s, frames / s, o.width * o.height / s / 1e6);
  }
  omp_set_num_threads(threads);
  std::printf("  (fitted %zu, single %zu, dark %zu, saturated %zu, pedestal %.3f DN from %zu px)\n",
              st.fitted, st.single_sample, st.dark, st.saturated, st.pedestal, st.pedestal_pixels);

  const fs::path dir = fs::temp_directory_path() / ("tl-bench-hdr-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  acquire::write_raw(dir / "P.h5", bracket);
  const double job = best_seconds(std::max(1, reps / 2), [&] {
    const acquire::RawBracket b = acquire::read_raw(dir / "P.h5");
    hdr::HdrImage out;
    hdr::merge_bracket(b, {}, out);
    hdr::MosaicInfo info;
    info.sensor = hdr::sensor_of(b);
    hdr::write_mosaic(dir / "P.exr", out, info);
  });
  const double read = best_seconds(std::max(1, reps / 2), [&] { acquire::read_raw(dir / "P.h5"); });
  std::printf(
      "hdr-merge job (read raw/1 + merge + write EXR): %7.1f ms, %6.1f frames/s "
      "(reading alone %.1f ms)\n",
      1e3 * job, frames / job, 1e3 * read);

  // black-level: one bracket at a time, merged and folded into the running sums.
  synth::SynthOptions black = o;
  black.rate = synth::rate_map("black", 5, o.width, o.height);
  black.pattern = "black";
  const acquire::RawBracket dark = synth::synth_bracket(black);
  hdr::BlackAccumulator acc;
  const int n = std::max(2, reps);
  const double per = best_seconds(1,
                                  [&] {
                                    for (int i = 0; i < n; ++i) {
                                      hdr::merge_bracket(dark, {}, img);
                                      acc.add(img);
                                    }
                                  }) /
                     n;
  std::printf("black-level accumulation (merge + Welford update): %6.1f ms, %5.1f brackets/s\n",
              1e3 * per, 1 / per);
  acquire::write_raw(dir / "B0.h5", dark);
  fs::copy_file(dir / "B0.h5", dir / "B1.h5");
  const double files =
      best_seconds(
          1,
          [&] {
            hdr::measure_black({dir / "B0.h5", dir / "B1.h5", dir / "B0.h5", dir / "B1.h5"}, {});
          }) /
      4;
  std::printf("black-level from files (read + merge + update):    %6.1f ms, %5.1f brackets/s\n",
              1e3 * files, 1 / files);
  fs::remove_all(dir);
  return 0;
}
