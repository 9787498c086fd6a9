#pragma once
// Progress reporting for long work.
//
// The library takes a Progress callback: called with the fraction done (0..1) and a short
// message; it returns false to ask the work to stop (the work then throws tl::Cancelled).
// An empty callback means nobody listens. scaled() maps a sub-step onto part of the range.

#include <chrono>
#include <functional>
#include <string>
#include <string_view>

#include "util/error.h"

namespace tl {

using Progress = std::function<bool(double fraction, std::string_view message)>;

class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled") {}
};

// Calls `p` if set; throws Cancelled when it asks to stop.
inline void report(const Progress& p, double fraction, std::string_view message = {}) {
  if (p && !p(fraction, message)) throw Cancelled();
}

// A callback that reports [0, 1] of a sub-step as [from, to] of `parent`.
inline Progress scaled(Progress parent, double from, double to) {
  if (!parent) return {};
  return [parent = std::move(parent), from, to](double f, std::string_view msg) {
    return parent(from + (to - from) * f, msg);
  };
}

// A bar with ETA on stderr. On a terminal it redraws one line (at most ten times a
// second); elsewhere it prints a line per 10% so logs show headway without flooding.
class ProgressBar {
 public:
  ProgressBar(std::string label, bool terminal);
  ~ProgressBar();
  bool operator()(double fraction, std::string_view message);
  void finish();

 private:
  using Clock = std::chrono::steady_clock;
  std::string label_;
  bool terminal_;
  Clock::time_point start_ = Clock::now();
  Clock::time_point last_draw_{};
  int last_decile_ = -1;
  bool drawn_ = false;
  bool finished_ = false;
};

}  // namespace tl
