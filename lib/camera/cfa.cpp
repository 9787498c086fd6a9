#include "camera/cfa.h"

#include "util/error.h"

namespace tl::camera {

const char* cfa_name(Cfa c) {
  switch (c) {
    case Cfa::kRGGB:
      return "RGGB";
    case Cfa::kBGGR:
      return "BGGR";
    case Cfa::kGRBG:
      return "GRBG";
    case Cfa::kGBRG:
      return "GBRG";
    case Cfa::kMono:
      return "mono";
  }
  return "?";
}

Cfa parse_cfa(const std::string& name) {
  for (Cfa c : {Cfa::kRGGB, Cfa::kBGGR, Cfa::kGRBG, Cfa::kGBRG, Cfa::kMono})
    if (name == cfa_name(c)) return c;
  throw Error("unknown colour filter layout " + quote(name),
              "use one of RGGB, BGGR, GRBG, GBRG or mono");
}

int cfa_channel(Cfa c, int x, int y) {
  if (c == Cfa::kMono) return 1;
  // Index of the pixel in its 2x2 block, read row by row.
  static constexpr int kLayout[4][4] = {
      {0, 1, 1, 2},  // RGGB
      {2, 1, 1, 0},  // BGGR
      {1, 0, 2, 1},  // GRBG
      {1, 2, 0, 1},  // GBRG
  };
  return kLayout[static_cast<int>(c)][(y & 1) * 2 + (x & 1)];
}

}  // namespace tl::camera
