// Demosaicing throughput on a camera frame: Malvar-He-Cutler and bilinear on the float
// mosaic, next to OpenCV's Bayer -> RGB (bilinear, and edge-aware "EA") on the 16-bit version
// of the same data, all measured in one run, with 1 and 2 threads.
//
// Prints MPix/s of the best of many repetitions: the least disturbed run is the best estimate
// of what the code can do; the mean mostly measures the machine's other load. Each case runs
// its repetitions in a row (at least kRepetitions and kSeconds), so that idle OpenMP or TBB
// workers of another case do not compete with it, and the whole set is measured kRounds
// times, so that a neighbour holding a core for a while spoils one round, not the figure.
//
//   make bench && build/bin/bench_demosaic
#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <opencv2/core.hpp>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "camera/cfa.h"
#include "demosaic/demosaic.h"
#include "util/rng.h"

namespace {

using namespace tl;

constexpr int kWidth = 1392;
constexpr int kHeight = 1040;  // the Peers et al. 2006 camera's frame
constexpr int kRepetitions = 20;
constexpr double kSeconds = 0.5;
constexpr int kRounds = 4;

// Content does not change the speed of linear filters; smooth noise keeps values realistic.
std::vector<float> make_mosaic() {
  Rng rng(7);
  std::vector<float> m(std::size_t(kWidth) * kHeight);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x)
      m[std::size_t(y) * kWidth + x] =
          float(0.4 + 0.3 * std::sin(0.013 * x) * std::cos(0.021 * y) + 0.05 * rng.uniform());
  return m;
}

// Best wall time of `run`, after one warm-up call.
double best_seconds(const std::function<void()>& run) {
  using Clock = std::chrono::steady_clock;
  run();
  double best = 1e30;
  const auto start = Clock::now();
  for (int i = 0; i < kRepetitions ||
                  std::chrono::duration<double>(Clock::now() - start).count() < kSeconds;
       ++i) {
    const auto t0 = Clock::now();
    run();
    best = std::min(best, std::chrono::duration<double>(Clock::now() - t0).count());
  }
  return best;
}

}  // namespace

int main() {
  const std::vector<float> mosaic = make_mosaic();
  std::vector<float> rgb(mosaic.size() * 3);
  cv::Mat mosaic16(kHeight, kWidth, CV_16UC1);
  for (int y = 0; y < kHeight; ++y)
    for (int x = 0; x < kWidth; ++x)
      mosaic16.at<std::uint16_t>(y, x) =
          cv::saturate_cast<std::uint16_t>(mosaic[std::size_t(y) * kWidth + x] * 65535.0f);
  cv::Mat rgb16;

  const double mpix = double(kWidth) * kHeight / 1e6;
  std::printf("demosaic %dx%d (%.2f MPix), best of %d rounds of >= %d runs and %.1f s, MPix/s\n",
              kWidth, kHeight, mpix, kRounds, kRepetitions, kSeconds);
  std::printf("%-34s %10s %10s\n", "method", "1 thread", "2 threads");
  // RGGB sensor = OpenCV's BayerBG (OpenCV names the second row's 2nd and 3rd pixels).
  struct Case {
    const char* name;
    std::function<void()> run;
  };
  const std::vector<Case> cases = {
      {"malvar (float)",
       [&] {
         demosaic::demosaic(mosaic.data(), kWidth, kHeight, camera::Cfa::kRGGB, rgb.data(),
                            {demosaic::Method::kMalvar});
       }},
      {"bilinear (float)",
       [&] {
         demosaic::demosaic(mosaic.data(), kWidth, kHeight, camera::Cfa::kRGGB, rgb.data(),
                            {demosaic::Method::kBilinear});
       }},
      {"opencv BayerBG2RGB (uint16)",
       [&] { cv::cvtColor(mosaic16, rgb16, cv::COLOR_BayerBG2RGB); }},
      {"opencv BayerBG2RGB_EA (uint16)",
       [&] { cv::cvtColor(mosaic16, rgb16, cv::COLOR_BayerBG2RGB_EA); }},
  };
  std::vector<std::array<double, 2>> best(cases.size(), {1e30, 1e30});
  for (int round = 0; round < kRounds; ++round)
    for (std::size_t i = 0; i < cases.size(); ++i)
      for (int threads : {1, 2}) {
        omp_set_num_threads(threads);
        cv::setNumThreads(threads);
        best[i][threads - 1] = std::min(best[i][threads - 1], best_seconds(cases[i].run));
      }
  for (std::size_t i = 0; i < cases.size(); ++i)
    std::printf("%-34s %10.1f %10.1f\n", cases[i].name, mpix / best[i][0], mpix / best[i][1]);
  return 0;
}
