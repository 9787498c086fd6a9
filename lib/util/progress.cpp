#include "util/progress.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace tl {
namespace {

std::string format_seconds(double s) {
  char buf[32];
  if (s < 60)
    std::snprintf(buf, sizeof buf, "%.0fs", s);
  else if (s < 3600)
    std::snprintf(buf, sizeof buf, "%dm%02ds", int(s) / 60, int(s) % 60);
  else
    std::snprintf(buf, sizeof buf, "%dh%02dm", int(s) / 3600, int(s) / 60 % 60);
  return buf;
}

}  // namespace

ProgressBar::ProgressBar(std::string label, bool terminal)
    : label_(std::move(label)), terminal_(terminal) {}

ProgressBar::~ProgressBar() { finish(); }

bool ProgressBar::operator()(double fraction, std::string_view message) {
  fraction = std::clamp(fraction, 0.0, 1.0);
  const auto now = Clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  std::string eta = "--";
  if (fraction > 0.01) eta = format_seconds(elapsed * (1 - fraction) / fraction);
  const std::string msg(message);
  if (terminal_) {
    if (fraction < 1 && drawn_ && now - last_draw_ < std::chrono::milliseconds(100)) return true;
    const int width = 30, filled = static_cast<int>(std::lround(fraction * width));
    std::fprintf(stderr, "\r%s [%s%s] %3d%% ETA %s %s\033[K", label_.c_str(),
                 std::string(filled, '#').c_str(), std::string(width - filled, '.').c_str(),
                 static_cast<int>(fraction * 100), eta.c_str(), msg.c_str());
    std::fflush(stderr);
  } else {
    const int decile = static_cast<int>(fraction * 10);
    if (decile <= last_decile_) return true;
    last_decile_ = decile;
    std::fprintf(stderr, "%s: %3d%% (elapsed %s, ETA %s) %s\n", label_.c_str(), decile * 10,
                 format_seconds(elapsed).c_str(), eta.c_str(), msg.c_str());
  }
  drawn_ = true;
  last_draw_ = now;
  return true;
}

void ProgressBar::finish() {
  if (finished_) return;
  finished_ = true;
  if (terminal_ && drawn_) std::fputc('\n', stderr);
}

}  // namespace tl
