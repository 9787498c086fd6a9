#include "demosaic/demosaic.h"

#include <algorithm>
#include <bit>
#include <cstddef>
#include <cstdint>

#include "util/error.h"

// The interior loop vectorises with SSE2 except for its interleaved RGB stores, which GCC
// can only shuffle into place with AVX2; on x86-64, build an AVX2 copy beside the baseline
// one and pick at load time. The AVX2 copy enables no FMA, so both round alike and give the
// same bits.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define TL_DEMOSAIC_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define TL_DEMOSAIC_CLONES
#endif

namespace tl::demosaic {
namespace {

using camera::Cfa;

// `mask` ? a : b for an all-ones or all-zeros mask, on the bits. Written so because a float
// ?: lets the compiler move each side's arithmetic into a branch, which it then may not
// vectorise (float operations may trap); here every estimate is computed and one is kept.
inline float select(std::uint32_t mask, float a, float b) {
  return std::bit_cast<float>((std::bit_cast<std::uint32_t>(a) & mask) |
                              (std::bit_cast<std::uint32_t>(b) & ~mask));
}

// The filters of Malvar, He & Cutler 2004, Figure 2 (all coefficients / 8). `p` is the
// centre; a G filter is applied at R and B pixels, the chroma filters give the colour of the
// named neighbours:
//
//   G at R or B           R at G, R row (H)       R at G, R column (V)    R at B, B at R (D)
//    .  .  -1  .  .        .   . 1/2  .   .        .  .  -1  .  .         .   . -3/2  .   .
//    .  .   2  .  .        .  -1  .  -1   .        . -1   4 -1  .         .   2   .   2   .
//   -1  2   4  2 -1       -1   4  5   4  -1       1/2 .   5  . 1/2      -3/2  .   6   . -3/2
//    .  .   2  .  .        .  -1  .  -1   .        . -1   4 -1  .         .   2   .   2   .
//    .  .  -1  .  .        .   . 1/2  .   .        .  .  -1  .  .         .   . -3/2  .   .
//
// (B at G uses H in a B row and V in a B column.) Each is the bilinear estimate plus a gain
// times a discrete Laplacian of the centre's colour (gains 1/2, 5/8, 3/4). Written with the
// neighbour sums
//   p  centre                 h1 = (x-1) + (x+1)       v1 = (y-1) + (y+1)
//   d1 = the four diagonals   h2 = (x-2) + (x+2)       v2 = (y-2) + (y+2)
// every filter is a few multiply-adds on six shared values, and the same function serves the
// interior and the border, so both give identical results. (Plain floats rather than structs:
// the vectoriser turns a struct local of an `omp simd` loop into a per-lane array in memory.)
//
// Writes one pixel's RGB. kChroma is the colour of the row's chroma pixels (0 = R, 2 = B):
// a green pixel sees it left and right (h), the other chroma above and below (v); a chroma
// pixel sees green (g) at its sides and the other chroma on its diagonals (d).
template <Method M, int kChroma>
inline void pixel(float* out, bool is_chroma, float p, float h1, float v1, float h2, float v2,
                  float d1) {
  float g, h, v, d;
  if constexpr (M == Method::kMalvar) {
    g = 0.5f * p + 0.25f * (h1 + v1) - 0.125f * (h2 + v2);
    h = 0.625f * p + 0.5f * h1 - 0.125f * (h2 + d1) + 0.0625f * v2;
    v = 0.625f * p + 0.5f * v1 - 0.125f * (v2 + d1) + 0.0625f * h2;
    d = 0.75f * p + 0.25f * d1 - 0.1875f * (h2 + v2);
  } else {
    g = 0.25f * (h1 + v1);
    h = 0.5f * h1;
    v = 0.5f * v1;
    d = 0.25f * d1;
  }
  const std::uint32_t chroma = 0u - std::uint32_t(is_chroma);
  out[kChroma] = select(chroma, p, h);
  out[1] = select(chroma, g, p);
  out[2 - kChroma] = select(chroma, d, v);
}

// Mirror without repeating the edge: -1 -> 1, n -> n - 2. The period 2(n - 1) is even, so a
// mirrored sample has the colour of the pixel it stands for. Repeats for n < 3. n >= 2.
inline int reflect101(int i, int n) {
  const int period = 2 * (n - 1);
  i %= period;
  if (i < 0) i += period;
  return i < n ? i : period - i;
}

// The five mosaic rows a 5x5 window centred on row y reads, mirrored at the top and bottom.
struct Window {
  const float* m2;
  const float* m1;
  const float* c;
  const float* p1;
  const float* p2;
};

Window window(const float* mosaic, int width, int height, int y) {
  auto row = [&](int dy) { return mosaic + std::size_t(reflect101(y + dy, height)) * width; };
  return {row(-2), row(-1), row(0), row(1), row(2)};
}

// The row's layout: which colour its chroma pixels have (0 = R, 2 = B) and whether they sit
// at odd x. Green pixels then see that colour left and right, the other chroma above/below.
struct RowPhase {
  int chroma;
  int chroma_odd;
};

RowPhase row_phase(Cfa cfa, int y) {
  const int c0 = camera::cfa_channel(cfa, 0, y);
  return c0 == 1 ? RowPhase{camera::cfa_channel(cfa, 1, y), 1} : RowPhase{c0, 0};
}

// Columns whose 5x5 window leaves the image: every tap mirrored.
template <Method M, int kChroma>
void row_border(const Window& w, int width, int x, int chroma_odd, float* out) {
  auto at = [&](const float* row, int dx) { return row[reflect101(x + dx, width)]; };
  pixel<M, kChroma>(out + std::size_t(x) * 3, (x & 1) == chroma_odd, at(w.c, 0),
                    at(w.c, -1) + at(w.c, 1), at(w.m1, 0) + at(w.p1, 0), at(w.c, -2) + at(w.c, 2),
                    at(w.m2, 0) + at(w.p2, 0),
                    (at(w.m1, -1) + at(w.m1, 1)) + (at(w.p1, -1) + at(w.p1, 1)));
}

// Columns [2, width - 2): no mirroring, no branch per pixel besides the 2x2 phase (a select),
// unit-stride reads, so the compiler vectorises it.
template <Method M, int kChroma>
TL_DEMOSAIC_CLONES void row_interior(const Window& w, int width, int chroma_odd, float* out) {
  const float* __restrict m2 = w.m2;
  const float* __restrict m1 = w.m1;
  const float* __restrict c = w.c;
  const float* __restrict p1 = w.p1;
  const float* __restrict p2 = w.p2;
  float* __restrict o = out;
#pragma omp simd
  for (int x = 2; x < width - 2; ++x) {
    pixel<M, kChroma>(o + std::size_t(x) * 3, (x & 1) == chroma_odd, c[x], c[x - 1] + c[x + 1],
                      m1[x] + p1[x], c[x - 2] + c[x + 2], m2[x] + p2[x],
                      (m1[x - 1] + m1[x + 1]) + (p1[x - 1] + p1[x + 1]));
  }
}

template <Method M, int kChroma>
void demosaic_row(const Window& w, int width, int chroma_odd, float* out) {
  const int left = std::min(2, width);
  for (int x = 0; x < left; ++x) row_border<M, kChroma>(w, width, x, chroma_odd, out);
  if (width > 4) row_interior<M, kChroma>(w, width, chroma_odd, out);
  for (int x = std::max(left, width - 2); x < width; ++x)
    row_border<M, kChroma>(w, width, x, chroma_odd, out);
}

template <Method M>
void demosaic_rows(const float* mosaic, int width, int height, Cfa cfa, float* rgb, int begin,
                   int end) {
#pragma omp parallel for schedule(static)
  for (int y = begin; y < end; ++y) {
    const Window w = window(mosaic, width, height, y);
    const RowPhase phase = row_phase(cfa, y);
    float* out = rgb + std::size_t(y) * width * 3;
    if (phase.chroma == 0)
      demosaic_row<M, 0>(w, width, phase.chroma_odd, out);
    else
      demosaic_row<M, 2>(w, width, phase.chroma_odd, out);
  }
}

std::string size_text(int w, int h) { return std::to_string(w) + "x" + std::to_string(h); }

}  // namespace

const char* method_name(Method m) {
  switch (m) {
    case Method::kMalvar: return "malvar";
    case Method::kBilinear: return "bilinear";
  }
  return "?";
}

Method parse_method(const std::string& name) {
  for (Method m : {Method::kMalvar, Method::kBilinear})
    if (name == method_name(m)) return m;
  throw Error("unknown demosaicing method " + quote(name), "use malvar or bilinear");
}

void demosaic(const float* mosaic, int width, int height, Cfa cfa, float* rgb, const Options& opt,
              const Progress& progress) {
  if (width < 2 || height < 2)
    throw Error("cannot demosaic a " + size_text(width, height) + " mosaic",
                "a Bayer mosaic needs at least 2x2 pixels (one of each colour)");
  if (cfa == Cfa::kMono)
    throw Error("cannot demosaic a mono image: it has one colour",
                "use it as it is, or give the layout of its colour filter array");
  // Without a listener the whole frame is one parallel loop; with one, a few blocks of rows,
  // so that it hears of progress and can cancel between them.
  const int blocks = progress ? std::min(height, 16) : 1;
  for (int b = 0; b < blocks; ++b) {
    const int begin = int(std::int64_t(height) * b / blocks);
    const int end = int(std::int64_t(height) * (b + 1) / blocks);
    if (opt.method == Method::kMalvar)
      demosaic_rows<Method::kMalvar>(mosaic, width, height, cfa, rgb, begin, end);
    else
      demosaic_rows<Method::kBilinear>(mosaic, width, height, cfa, rgb, begin, end);
    report(progress, double(b + 1) / blocks, "demosaicing");
  }
}

void mosaic(const float* rgb, int width, int height, Cfa cfa, float* mosaic) {
  if (width < 1 || height < 1)
    throw Error("cannot mosaic a " + size_text(width, height) + " image",
                "give it a positive width and height");
  if (cfa == Cfa::kMono)
    throw Error("cannot mosaic through a mono layout", "use RGGB, BGGR, GRBG or GBRG");
#pragma omp parallel for schedule(static)
  for (int y = 0; y < height; ++y) {
    const int even = camera::cfa_channel(cfa, 0, y);
    const int odd = camera::cfa_channel(cfa, 1, y);
    const float* in = rgb + std::size_t(y) * width * 3;
    float* out = mosaic + std::size_t(y) * width;
    for (int x = 0; x < width; ++x) out[x] = in[std::size_t(x) * 3 + ((x & 1) ? odd : even)];
  }
}

Cfa mosaic_layout(const exr::Image& mosaic, const std::string& name) {
  const std::string what = quote(name);
  if (mosaic.channels != 1)
    throw Error(what + " has " + std::to_string(mosaic.channels) +
                    (mosaic.channels == 3 ? " channels (R, G, B)" : " channels") +
                    ": it is not a Bayer mosaic",
                "demosaic takes a one-channel (Y) mosaic with a 'cfa' attribute, as hdr-merge "
                "writes; an RGB image needs no demosaicing");
  const auto it = mosaic.attributes.find("cfa");
  if (it == mosaic.attributes.end())
    throw Error(what + " has no 'cfa' attribute",
                "demosaic needs the colour filter layout of the mosaic; give the EXR a string "
                "attribute cfa = RGGB, BGGR, GRBG or GBRG (the colours of its top-left 2x2 "
                "block, row by row)");
  Cfa cfa;
  try {
    cfa = camera::parse_cfa(it->second);
  } catch (const Error&) {
    throw Error(what + " has an unknown 'cfa' attribute " + quote(it->second),
                "it must be RGGB, BGGR, GRBG or GBRG (the colours of the top-left 2x2 block, "
                "row by row)");
  }
  if (cfa == Cfa::kMono)
    throw Error(what + " is a mono image (cfa 'mono'): it has no colours to demosaic",
                "use it as it is");
  if (mosaic.width < 2 || mosaic.height < 2)
    throw Error(what + " is " + size_text(mosaic.width, mosaic.height),
                "a Bayer mosaic needs at least 2x2 pixels (one of each colour)");
  if (mosaic.pixels.size() != std::size_t(mosaic.width) * mosaic.height)
    throw Error(what + " holds " + std::to_string(mosaic.pixels.size()) + " values for " +
                    size_text(mosaic.width, mosaic.height) + " pixels",
                "give it width * height values");
  return cfa;
}

exr::Image demosaic_image(const exr::Image& mosaic, const std::string& name, const Options& opt,
                          const Progress& progress) {
  const Cfa cfa = mosaic_layout(mosaic, name);
  exr::Image rgb(mosaic.width, mosaic.height, 3);
  demosaic(mosaic.pixels.data(), mosaic.width, mosaic.height, cfa, rgb.pixels.data(), opt,
           progress);
  rgb.attributes = mosaic.attributes;
  rgb.attributes.erase("cfa");
  rgb.attributes["demosaic"] = method_name(opt.method);
  rgb.attributes["source_cfa"] = camera::cfa_name(cfa);
  return rgb;
}

}  // namespace tl::demosaic
