#include "acquire/bracket.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "util/format.h"

namespace tl::acquire {
namespace {

// How far (in periods) an exposure may sit from a whole multiple: 33 us at 30 Hz, far below
// what any camera resolves, while catching 0.05 s (1.5 periods) or a typo.
constexpr double kPeriodTolerance = 1e-3;

// Periods (whole) of `seconds`, or -1 when it is not a whole multiple.
long whole_periods(double seconds, double hz) {
  const double p = seconds * hz;
  const double r = std::round(p);
  return r >= 1 && std::abs(p - r) <= kPeriodTolerance ? long(r) : -1;
}

std::vector<long> doubling(long shortest, long longest) {
  std::vector<long> out;
  for (long p = shortest; p < longest; p *= 2) out.push_back(p);
  out.push_back(longest);
  return out;
}

std::vector<long> log_spaced(long shortest, long longest, int count) {
  std::vector<long> out;
  for (int i = 0; i < count; ++i) {
    const double t = count == 1 ? 0.0 : double(i) / (count - 1);
    out.push_back(std::lround(shortest * std::pow(double(longest) / shortest, t)));
  }
  for (std::size_t i = 1; i < out.size(); ++i)
    if (out[i] <= out[i - 1])
      throw UsageError(std::to_string(count) + " exposures do not fit between " +
                           std::to_string(shortest) + " and " + std::to_string(longest) +
                           " projector periods as distinct whole periods",
                       "ask for fewer exposures or widen the range");
  return out;
}

double effective_hz(const BracketOptions& opt, double projector_hz) {
  const double hz = opt.refresh_hz > 0 ? opt.refresh_hz : projector_hz;
  if (!(hz > 0) || !std::isfinite(hz))
    throw UsageError(
        "no refresh rate to time exposures by (projector reports " + format_number(projector_hz) + " Hz)",
        "give the projector's refresh rate");
  return hz;
}

}  // namespace

bool BracketOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (refresh_hz < 0 || !std::isfinite(refresh_hz))
    return fail("the refresh rate must be positive (or 0 for the projector's), got " +
                format_number(refresh_hz));
  if (shortest_s < 0 || !std::isfinite(shortest_s))
    return fail("the shortest exposure must not be negative, got " + format_number(shortest_s));
  if (!(longest_s > 0) || !std::isfinite(longest_s))
    return fail("the longest exposure must be positive, got " + format_number(longest_s));
  if (shortest_s > longest_s)
    return fail("the shortest exposure " + format_number(shortest_s) + " s is longer than the longest " +
                format_number(longest_s) + " s");
  if (count < 0 || count > 64)
    return fail("the exposure count must be between 0 (doubling) and 64, got " +
                std::to_string(count));
  for (double e : exposures_s)
    if (!(e > 0) || !std::isfinite(e)) return fail("exposures must be positive, got " + format_number(e));
  if (!(settle_s >= 0) || !std::isfinite(settle_s))
    return fail("the settle time must not be negative, got " + format_number(settle_s));
  if (max_retries < 0 || max_retries > 1000)
    return fail("retries must be between 0 and 1000, got " + std::to_string(max_retries));
  if (!(exposure_tolerance >= 0) || !std::isfinite(exposure_tolerance))
    return fail("the exposure tolerance must not be negative");
  return true;
}

std::vector<double> plan_exposures(const BracketOptions& opt, double refresh_hz) {
  if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
  const double hz = effective_hz(opt, refresh_hz);
  const std::string period = "the projector period 1/" + format_number(hz) + " s";
  std::vector<double> out;
  if (!opt.exposures_s.empty()) {
    for (double e : opt.exposures_s) {
      const long p = whole_periods(e, hz);
      if (p < 0) {
        const long lo = std::max(1L, long(std::floor(e * hz))), hi = lo + 1;
        throw UsageError("exposure " + format_number(e) + " s is not a whole multiple of " + period + " (" +
                             format_number(e * hz) + " periods)",
                         "use " + format_number(lo / hz) + " s or " + format_number(hi / hz) + " s (" +
                             std::to_string(lo) + " or " + std::to_string(hi) + " periods)");
      }
      out.push_back(p / hz);
    }
    return out;
  }
  const long shortest = std::max(1L, long(std::ceil(opt.shortest_s * hz - kPeriodTolerance)));
  const long longest = long(std::floor(opt.longest_s * hz + kPeriodTolerance));
  if (longest < shortest)
    throw UsageError("no whole multiple of " + period + " lies between " + format_number(opt.shortest_s) +
                         " s and " + format_number(opt.longest_s) + " s",
                     "widen the exposure range to at least one period");
  const std::vector<long> periods =
      opt.count == 0 ? doubling(shortest, longest) : log_spaced(shortest, longest, opt.count);
  for (long p : periods) out.push_back(p / hz);
  return out;
}

double white_reference_rate(const std::vector<float>& white_rate, const std::string& source) {
  std::vector<float> v;
  v.reserve(white_rate.size());
  for (float x : white_rate)
    if (std::isfinite(x) && x > 0) v.push_back(x);
  if (v.empty())
    throw Error(source + " has no lit pixel",
                "give the white pattern's black-subtracted capture (calib/flat.exr)");
  const auto at = [&](double q) {
    auto it = v.begin() + std::ptrdiff_t(q * double(v.size() - 1));
    std::nth_element(v.begin(), it, v.end());
    return *it;
  };
  const float half = 0.5f * at(0.995);
  v.erase(std::remove_if(v.begin(), v.end(), [half](float x) { return x < half; }), v.end());
  return at(0.5);
}

ExposurePlan plan_longest(double white_rate, double lit_fraction, int bit_depth, double fill,
                          const BracketOptions& opt, double refresh_hz) {
  if (!(fill > 0 && fill <= 1))
    throw UsageError("the fill must be in (0, 1], got " + format_number(fill),
                     "0.5 puts the brightest pattern's mean pixel at half the full scale");
  if (std::string why; !opt.IsValid(&why)) throw UsageError(why);
  const std::string redo = "plan from the white pattern's black-subtracted capture";
  if (!(white_rate > 0) || !std::isfinite(white_rate))
    throw Error("the white's rate must be positive, got " + format_number(white_rate), redo);
  if (!(lit_fraction > 0 && lit_fraction <= 1))
    throw Error("the lit fraction must be in (0, 1], got " + format_number(lit_fraction),
                "plan for a pattern that lights part of the ROI");
  if (bit_depth < 1 || bit_depth > 16)
    throw Error("the bit depth must be 1 to 16, got " + std::to_string(bit_depth),
                "check the camera's pixel format");
  // hdr-merge fits a slope: two exposures at the least, the shortest as plan_exposures()
  // rounds it and one period more.
  const double hz = effective_hz(opt, refresh_hz);
  const double shortest =
      double(std::max(1L, long(std::ceil(opt.shortest_s * hz - kPeriodTolerance))) + 1) / hz;
  ExposurePlan p;
  p.white_rate = white_rate;
  p.lit_fraction = lit_fraction;
  p.full_scale = double((1 << bit_depth) - 1);
  const double want = fill * p.full_scale / (lit_fraction * white_rate);
  p.capped = want > opt.longest_s;
  p.longest_s = std::max(std::min(want, opt.longest_s), shortest);
  return p;
}

RawBracket capture_bracket(Camera& camera, Projector& projector, const cv::Mat& pattern,
                           const std::string& pattern_id, const BracketOptions& opt,
                           const Progress& progress) {
  const double projector_hz = projector.refresh_hz();
  const std::vector<double> exposures = plan_exposures(opt, projector_hz);
  if (opt.refresh_hz > 0 && projector_hz > 0) {
    // Multiples of the bracket's period must also be multiples of the projector's.
    const double ratio = projector_hz / opt.refresh_hz;
    if (std::abs(ratio - std::round(ratio)) > kPeriodTolerance || std::round(ratio) < 1)
      throw UsageError("exposures timed by " + format_number(opt.refresh_hz) +
                           " Hz are not whole multiples of the projector's " + format_number(projector_hz) +
                           " Hz period",
                       "use the projector's refresh rate or an integer fraction of it");
  }

  RawBracket b;
  b.cfa = camera.cfa();
  b.bit_depth = camera.bit_depth();
  b.camera_model = camera.model();
  b.camera_serial = camera.serial();
  b.pattern = pattern_id;

  projector.show(pattern);
  std::this_thread::sleep_for(std::chrono::duration<double>(opt.settle_s));

  for (std::size_t i = 0; i < exposures.size(); ++i) {
    const double want = exposures[i];
    camera.set_exposure(want);
    const double got = camera.exposure();
    if (!(std::abs(got - want) <= opt.exposure_tolerance * want))
      throw Error("camera " + b.camera_model + " uses exposure " + format_number(got) + " s when asked for " +
                      format_number(want) + " s",
                  "keep the bracket inside the camera's exposure range");
    for (int incomplete = 0;;) {
      try {
        b.frames.push_back(camera.grab());
        break;
      } catch (const IncompleteFrame& e) {
        if (++incomplete > opt.max_retries)
          throw Error("frame at exposure " + format_number(want) + " s arrived incomplete " +
                          std::to_string(incomplete) + " times (last: " + e.what() + ")",
                      "check the network/cable or raise --retries");
        ++b.retries;
      }
    }
    report(progress, double(i + 1) / exposures.size(), "exposure " + format_number(want) + " s");
  }
  if (std::string why; !b.IsValid(&why))
    throw Error("camera " + b.camera_model + " delivered an unusable bracket: " + why,
                "check the camera's pixel format and ROI");
  return b;
}

double bracket_seconds(const RawBracket& b, double settle_s) {
  if (b.frames.empty()) return settle_s;
  const Frame& first = b.frames.front();
  const Frame& last = b.frames.back();
  double readout = 0;
  if (b.frames.size() > 1) {
    double exposed = 0;
    for (std::size_t i = 0; i + 1 < b.frames.size(); ++i) exposed += b.frames[i].exposure_s;
    readout = std::max(0.0, (last.timestamp_s - first.timestamp_s - exposed) /
                                double(b.frames.size() - 1));
  }
  return settle_s + (last.timestamp_s - first.timestamp_s) + last.exposure_s + readout;
}

}  // namespace tl::acquire
