#pragma once
// Colour filter array layouts: which colour each sensor pixel measures. Shared by the
// devices that deliver mosaics, the HDR merge, the demosaic and the response extraction,
// which fits each colour to the pixels that measured it.

#include <string>

namespace tl::camera {

// Named by the colours of the top-left 2x2 block read row by row (the camera vendors'
// naming; OpenCV's Bayer codes name the second row instead).
enum class Cfa { kRGGB, kBGGR, kGRBG, kGBRG, kMono };

const char* cfa_name(Cfa c);  // "RGGB", ..., "mono"
// Throws tl::Error for anything else, naming the text.
Cfa parse_cfa(const std::string& name);
// Colour (0 = R, 1 = G, 2 = B) of the pixel at (x, y); kMono gives 1.
int cfa_channel(Cfa c, int x, int y);

}  // namespace tl::camera
