#pragma once
// Small value types shared by the stages.

#include <string>

namespace tl {

// A size in pixels: width x height.
struct Size {
  int w = 0;
  int h = 0;
  bool operator==(const Size&) const = default;
};

// A pixel rectangle: x, y of the top-left pixel, width, height.
struct Rect {
  int x = 0;
  int y = 0;
  int w = 0;
  int h = 0;
  bool operator==(const Rect&) const = default;
  bool empty() const { return w <= 0 || h <= 0; }
  bool contains(int px, int py) const { return px >= x && px < x + w && py >= y && py < y + h; }
  // True when this rectangle lies inside [0, size.w) x [0, size.h).
  bool inside(Size s) const { return x >= 0 && y >= 0 && x + w <= s.w && y + h <= s.h; }
};

inline std::string to_string(Size s) { return std::to_string(s.w) + "x" + std::to_string(s.h); }
inline std::string to_string(Rect r) {
  return std::to_string(r.x) + "," + std::to_string(r.y) + "," + std::to_string(r.w) + "," +
         std::to_string(r.h);
}

}  // namespace tl
