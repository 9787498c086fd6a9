#pragma once
// The machine's load and this process's use of it, the figures a time is read beside when
// others may share the cores:
//   load_average()    the 1-minute load average (runnable and waiting tasks); 0 where the
//                     system does not report it
//   process_seconds() wall seconds since the program started (its static initialisation)
//   cpu_seconds()     user + system CPU seconds of the process, every thread
//   peak_rss_mb()     the process's peak resident memory, MB (2^20 bytes)

#include <sys/resource.h>

#include <chrono>
#include <cstdlib>

namespace tl {

inline double load_average() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : 0.0;
}

namespace detail {
inline const std::chrono::steady_clock::time_point kProcessStart = std::chrono::steady_clock::now();
}

inline double process_seconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - detail::kProcessStart).count();
}

inline double cpu_seconds() {
  rusage ru{};
  if (getrusage(RUSAGE_SELF, &ru) != 0) return 0;
  auto s = [](const timeval& t) { return double(t.tv_sec) + 1e-6 * double(t.tv_usec); };
  return s(ru.ru_utime) + s(ru.ru_stime);
}

inline double peak_rss_mb() {
  rusage ru{};
  if (getrusage(RUSAGE_SELF, &ru) != 0) return 0;
  return double(ru.ru_maxrss) / 1024.0;  // Linux: kilobytes
}

}  // namespace tl
