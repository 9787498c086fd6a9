#pragma once
// Synthetic raw brackets with a known linear sensor model, for tests and benchmarks.
//
//   v(x, y, t) = round(pedestal + r(x, y) t + noise), clipped to [0, 2^bit_depth - 1]
//   r(x, y)    = rate(x, y) * colour_gain[cfa colour] * (1 - vignette * rho^2)
//   noise      ~ N(0, read_noise^2 + shot * r t)      (shot: DN per photo-electron; the
//                                                      Gaussian limit of Poisson shot noise)
// rho is the distance from the image centre over the distance of a corner (0..1). Noise comes
// from tl::Rng, one stream per frame, so the same options give the same bracket everywhere.

#include <array>
#include <cmath>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "acquire/raw.h"
#include "io/atomic.h"
#include "io/h5.h"
#include "util/error.h"
#include "util/rng.h"

namespace tl::synth {

struct SynthOptions {
  int width = 64, height = 48;
  camera::Cfa cfa = camera::Cfa::kRGGB;
  int bit_depth = 10;
  std::vector<double> exposures = {1 / 30.0,  2 / 30.0,  4 / 30.0, 8 / 30.0,
                                   16 / 30.0, 32 / 30.0, 60 / 30.0};
  std::function<double(int x, int y)> rate = [](int, int) { return 100.0; };  // DN/s
  std::array<double, 3> colour_gain{1, 1, 1};
  double vignette = 0;  // 0: none; 0.5: corners get half the light
  double pedestal = 32;
  double read_noise = 0;
  double shot = 0;
  std::uint64_t seed = 1;
  std::string model = "synthetic", serial = "0", pattern = "black";
};

// The rate the sensor sees at (x, y) (DN/s): rate with colour gain and vignetting.
inline double true_rate(const SynthOptions& o, int x, int y) {
  const double cx = 0.5 * (o.width - 1), cy = 0.5 * (o.height - 1);
  const double corner = cx * cx + cy * cy;
  const double rho2 = corner > 0 ? ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / corner : 0;
  return o.rate(x, y) * o.colour_gain[camera::cfa_channel(o.cfa, x, y)] * (1 - o.vignette * rho2);
}

inline acquire::RawBracket synth_bracket(const SynthOptions& o) {
  acquire::RawBracket b;
  b.cfa = o.cfa;
  b.bit_depth = o.bit_depth;
  b.camera_model = o.model;
  b.camera_serial = o.serial;
  b.pattern = o.pattern;
  const double top = (1 << o.bit_depth) - 1;
  std::vector<double> rate(std::size_t(o.width) * o.height);
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) rate[std::size_t(y) * o.width + x] = true_rate(o, x, y);
  for (std::size_t e = 0; e < o.exposures.size(); ++e) {
    Rng rng(o.seed, e);
    acquire::Frame f;
    f.width = o.width;
    f.height = o.height;
    f.exposure_s = o.exposures[e];
    f.timestamp_s = double(e);
    f.frame_id = e;
    f.pixels.resize(rate.size());
    for (std::size_t i = 0; i < rate.size(); ++i) {
      const double signal = rate[i] * f.exposure_s;
      double v = o.pedestal + signal;
      const double var = o.read_noise * o.read_noise + o.shot * std::max(signal, 0.0);
      if (var > 0) v += std::sqrt(var) * rng.normal();
      v = std::round(v);
      f.pixels[i] = static_cast<std::uint16_t>(v < 0 ? 0 : v > top ? top : v);
    }
    b.frames.push_back(std::move(f));
  }
  return b;
}

// The raw/1 layout written without write_raw's checks, for files it refuses to make: any `cfa`
// text, and (short_exposures) an /exposure_s one entry shorter than /frames.
inline void write_raw_unchecked(const std::filesystem::path& path, const acquire::RawBracket& b,
                                const std::string& cfa, bool short_exposures = false) {
  io::AtomicFile out(path);
  {
    h5::File f = h5::File::create(out.temp_path());
    f.set("schema", "raw/1");
    f.set("cfa", cfa);
    f.set("bit_depth", b.bit_depth);
    f.set("camera_model", b.camera_model);
    f.set("camera_serial", b.camera_serial);
    f.set("pattern", b.pattern);
    f.set("retries", 0);
    const std::size_t e = b.frames.size(), h = b.height(), w = b.width();
    h5::Dataset frames = f.create_dataset("/frames", h5::DType::kUInt16, {e, h, w});
    std::vector<double> exposure, stamp;
    for (std::size_t i = 0; i < e; ++i) {
      frames.write_rows<std::uint16_t>(i, 1, b.frames[i].pixels);
      exposure.push_back(b.frames[i].exposure_s);
      stamp.push_back(b.frames[i].timestamp_s);
    }
    if (short_exposures) {
      exposure.pop_back();
      stamp.pop_back();
    }
    f.create_dataset("/exposure_s", h5::DType::kFloat64, {exposure.size()})
        .write_all<double>(exposure);
    f.create_dataset("/timestamp_s", h5::DType::kFloat64, {stamp.size()}).write_all<double>(stamp);
    f.close();
  }
  out.commit();
}

// Named rate maps for the fixture program (DN/s at most `max`):
//   flat     max everywhere
//   ramp     linear in x, from max / width to max
//   decades  exponential in x over 4 decades, from max / 10^4 to max
//   checker  8x8-pixel squares of max and max / 4
//   black    faint background light, max * (0.5 + 0.5 y / height)
inline std::function<double(int, int)> rate_map(const std::string& kind, double max, int width,
                                                int height) {
  if (kind == "flat") return [max](int, int) { return max; };
  if (kind == "ramp") return [max, width](int x, int) { return max * (x + 1.0) / width; };
  if (kind == "decades")
    return [max, width](int x, int) {
      return max * std::pow(10.0, -4.0 * (width - 1 - x) / std::max(1, width - 1));
    };
  if (kind == "checker")
    return [max](int x, int y) { return ((x / 8 + y / 8) % 2) ? max / 4 : max; };
  if (kind == "black")
    return [max, height](int, int y) { return max * (0.5 + 0.5 * y / double(height)); };
  throw Error("unknown rate map " + quote(kind), "use flat, ramp, decades, checker or black");
}

}  // namespace tl::synth
