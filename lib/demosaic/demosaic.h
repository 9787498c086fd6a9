#pragma once
// Demosaicing: a Bayer mosaic (one colour sample per pixel) to full RGB.
//
// The default is Malvar, He & Cutler 2004, "High-quality linear interpolation for demosaicing
// of Bayer-patterned color images" (ICASSP): bilinear interpolation plus a gradient
// correction from the pixel's own colour, as fixed 5x5 linear filters. Linear, so it keeps
// the HDR mosaic's radiometry (no clipping, no value-dependent decisions) and is fast enough
// for the hundreds of 1392x1040 frames of an acquisition. Bilinear is kept as the baseline.
//
// Layout: mosaic and output are row-major, top row first, `width * height` values for the
// mosaic and `width * height * 3` interleaved (RGBRGB...) for the output. The CFA layout
// names the top-left 2x2 block row by row (camera::Cfa). Borders are mirrored without
// repeating the edge pixel (reflect-101: x = -1 reads x = 1, x = width reads width - 2);
// mirroring by an even period keeps the Bayer phase, so the mirrored samples are samples of
// the right colour and a uniform colour is reconstructed exactly up to the edges.
//
// What is exact (both methods; "interior" = at least 2 pixels from every edge for Malvar,
// 1 for bilinear): every CFA sample comes back unchanged at its own pixel; an image whose
// channels are each constant is reconstructed exactly everywhere; an image whose channels are
// each affine in x and y (independent slopes per channel) is reconstructed exactly in the
// interior (up to float rounding), and at an edge parallel to its gradient too.

#include <string>

#include "camera/cfa.h"
#include "io/exr.h"
#include "util/progress.h"

namespace tl::demosaic {

enum class Method {
  kMalvar,    // Malvar-He-Cutler 2004, 5x5 gradient-corrected linear filters
  kBilinear,  // average of the nearest samples of each colour (the 3x3 baseline)
};

const char* method_name(Method m);  // "malvar", "bilinear"
// Throws tl::Error for any other name, naming it.
Method parse_method(const std::string& name);

struct Options {
  Method method = Method::kMalvar;
};

// Demosaics one mosaic.
//   [in]  mosaic    width * height samples, row-major; any finite or non-finite floats
//                   (non-finite values spread to the pixels whose filters read them)
//   [in]  width, height  at least 2 each; even or odd
//   [in]  cfa       layout of the top-left 2x2 block; not Cfa::kMono
//   [out] rgb       width * height * 3 floats, interleaved RGB; must not overlap `mosaic`
//   [in]  progress  told the fraction of rows done; returning false throws tl::Cancelled
// Rows are shared among the OpenMP threads; the result does not depend on their number.
// Throws tl::Error for a size below 2x2 or a mono layout.
void demosaic(const float* mosaic, int width, int height, camera::Cfa cfa, float* rgb,
              const Options& opt = {}, const Progress& progress = {});

// The inverse direction, as a camera's colour filter array does it: keeps at each pixel the
// one colour `cfa` puts there. (The virtual rig's sensor, and test fixtures.)
//   [in]  rgb     width * height * 3 floats, interleaved RGB
//   [out] mosaic  width * height floats, row-major; must not overlap `rgb`
// Throws tl::Error for a mono layout or a size below 1x1.
void mosaic(const float* rgb, int width, int height, camera::Cfa cfa, float* mosaic);

// Demosaics an EXR mosaic: one channel (Y) with a string attribute "cfa" (RGGB, BGGR, GRBG,
// GBRG). The result is RGB with the mosaic's other attributes, "cfa" dropped (it no longer
// describes the pixels), "demosaic" set to the method's name and "source_cfa" to the layout
// (so that later steps know which pixels each colour measured). `name` names the image in
// errors (its file). Throws tl::Error, saying what to do, for a missing or unknown "cfa",
// a mono layout, an image that is not one-channel, or one smaller than 2x2.
exr::Image demosaic_image(const exr::Image& mosaic, const std::string& name,
                          const Options& opt = {}, const Progress& progress = {});

// The layout recorded in an EXR mosaic's "cfa" attribute, with the same checks (and errors)
// as demosaic_image.
camera::Cfa mosaic_layout(const exr::Image& mosaic, const std::string& name);

}  // namespace tl::demosaic
