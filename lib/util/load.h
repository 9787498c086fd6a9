#pragma once
// The machine's load: the 1-minute load average (runnable and waiting tasks), the figure a
// time is read beside when others may share the cores. 0 where the system does not report it.

#include <cstdlib>

namespace tl {

inline double load_average() {
  double load[1] = {0};
  return getloadavg(load, 1) == 1 ? load[0] : 0.0;
}

}  // namespace tl
