#include "demosaic/demosaic.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "util/error.h"
#include "util/rng.h"

namespace tl::demosaic {
namespace {

using camera::Cfa;

constexpr Cfa kLayouts[] = {Cfa::kRGGB, Cfa::kBGGR, Cfa::kGRBG, Cfa::kGBRG};
constexpr Method kMethods[] = {Method::kMalvar, Method::kBilinear};

// An interleaved RGB image.
struct Rgb {
  int w = 0;
  int h = 0;
  std::vector<float> px;
  Rgb(int width, int height) : w(width), h(height), px(std::size_t(width) * height * 3) {}
  float& at(int x, int y, int c) { return px[(std::size_t(y) * w + x) * 3 + c]; }
  float at(int x, int y, int c) const { return px[(std::size_t(y) * w + x) * 3 + c]; }
};

std::vector<float> mosaic_of(const Rgb& rgb, Cfa cfa) {
  std::vector<float> m(std::size_t(rgb.w) * rgb.h);
  mosaic(rgb.px.data(), rgb.w, rgb.h, cfa, m.data());
  return m;
}

Rgb run(const std::vector<float>& m, int w, int h, Cfa cfa, Method method) {
  Rgb out(w, h);
  demosaic(m.data(), w, h, cfa, out.px.data(), {method});
  return out;
}

// Pixels at least `margin` from every edge.
bool interior(const Rgb& img, int x, int y, int margin) {
  return x >= margin && y >= margin && x < img.w - margin && y < img.h - margin;
}

std::string where(Cfa cfa, Method m, int x, int y, int c) {
  return std::string(cfa_name(cfa)) + " " + method_name(m) + " at (" + std::to_string(x) + "," +
         std::to_string(y) + ") channel " + std::to_string(c);
}

// ---- A literal reference: the paper's filters as 5x5 matrices, mirrored by repeated folding.

// Malvar, He & Cutler 2004, Figure 2, times 8. "Row": the wanted colour is the left and right
// neighbours' (R at G in an R row); "column": the upper and lower neighbours'.
constexpr float kMalvarG[5][5] = {
    {0, 0, -1, 0, 0}, {0, 0, 2, 0, 0}, {-1, 2, 4, 2, -1}, {0, 0, 2, 0, 0}, {0, 0, -1, 0, 0}};
constexpr float kMalvarRow[5][5] = {{0, 0, 0.5f, 0, 0},
                                    {0, -1, 0, -1, 0},
                                    {-1, 4, 5, 4, -1},
                                    {0, -1, 0, -1, 0},
                                    {0, 0, 0.5f, 0, 0}};
constexpr float kMalvarColumn[5][5] = {{0, 0, -1, 0, 0},
                                       {0, -1, 4, -1, 0},
                                       {0.5f, 0, 5, 0, 0.5f},
                                       {0, -1, 4, -1, 0},
                                       {0, 0, -1, 0, 0}};
constexpr float kMalvarDiagonal[5][5] = {{0, 0, -1.5f, 0, 0},
                                         {0, 2, 0, 2, 0},
                                         {-1.5f, 0, 6, 0, -1.5f},
                                         {0, 2, 0, 2, 0},
                                         {0, 0, -1.5f, 0, 0}};
// Bilinear, times 8.
constexpr float kBilinearG[5][5] = {
    {0, 0, 0, 0, 0}, {0, 0, 2, 0, 0}, {0, 2, 0, 2, 0}, {0, 0, 2, 0, 0}, {0, 0, 0, 0, 0}};
constexpr float kBilinearRow[5][5] = {
    {0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}, {0, 4, 0, 4, 0}, {0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}};
constexpr float kBilinearColumn[5][5] = {
    {0, 0, 0, 0, 0}, {0, 0, 4, 0, 0}, {0, 0, 0, 0, 0}, {0, 0, 4, 0, 0}, {0, 0, 0, 0, 0}};
constexpr float kBilinearDiagonal[5][5] = {
    {0, 0, 0, 0, 0}, {0, 2, 0, 2, 0}, {0, 0, 0, 0, 0}, {0, 2, 0, 2, 0}, {0, 0, 0, 0, 0}};

int fold(int i, int n) {
  while (i < 0 || i >= n) {
    if (i < 0) i = -i;
    if (i >= n) i = 2 * (n - 1) - i;
  }
  return i;
}

Rgb reference(const std::vector<float>& m, int w, int h, Cfa cfa, Method method) {
  const bool malvar = method == Method::kMalvar;
  Rgb out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const int own = camera::cfa_channel(cfa, x, y);
      for (int c = 0; c < 3; ++c) {
        if (c == own) {
          out.at(x, y, c) = m[std::size_t(y) * w + x];
          continue;
        }
        const float(*k)[5];
        if (own == 1)
          k = camera::cfa_channel(cfa, x + 1, y) == c ? (malvar ? kMalvarRow : kBilinearRow)
                                                       : (malvar ? kMalvarColumn : kBilinearColumn);
        else
          k = c == 1 ? (malvar ? kMalvarG : kBilinearG)
                     : (malvar ? kMalvarDiagonal : kBilinearDiagonal);
        double sum = 0;
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx)
            sum += k[dy + 2][dx + 2] * m[std::size_t(fold(y + dy, h)) * w + fold(x + dx, w)];
        out.at(x, y, c) = float(sum / 8);
      }
    }
  return out;
}

TEST(Demosaic, MatchesTheLiteralFiltersOfThePaperAtEverySizeAndLayout) {
  Rng rng(3);
  for (auto [w, h] : {std::pair{2, 2}, {3, 2}, {2, 3}, {3, 3}, {4, 4}, {5, 5}, {6, 7}, {7, 6},
                      {17, 13}, {64, 48}})
    for (Cfa cfa : kLayouts)
      for (Method method : kMethods) {
        std::vector<float> m(std::size_t(w) * h);
        for (float& v : m) v = float(rng.uniform());
        const Rgb fast = run(m, w, h, cfa, method);
        const Rgb ref = reference(m, w, h, cfa, method);
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c)
              ASSERT_NEAR(fast.at(x, y, c), ref.at(x, y, c), 2e-6)
                  << w << "x" << h << " " << where(cfa, method, x, y, c);
      }
}

// ---- Exactness.

TEST(Demosaic, ConstantColoursAreExactEverywhere) {
  // Dyadic values: every partial sum is exact in float, so equality is exact, borders
  // included (reflect-101 keeps the Bayer phase, so mirrored samples have the right colour).
  for (auto [w, h] : {std::pair{2, 2}, {3, 5}, {8, 6}, {31, 17}})
    for (Cfa cfa : kLayouts)
      for (Method method : kMethods) {
        Rgb rgb(w, h);
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) {
            rgb.at(x, y, 0) = 0.75f;
            rgb.at(x, y, 1) = 0.3125f;
            rgb.at(x, y, 2) = 1.5f;
          }
        const Rgb out = run(mosaic_of(rgb, cfa), w, h, cfa, method);
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x)
            for (int c = 0; c < 3; ++c)
              ASSERT_EQ(out.at(x, y, c), rgb.at(x, y, c)) << where(cfa, method, x, y, c);
      }
}

// Channel c is a + bx * x + by * y with its own a, bx, by.
Rgb affine(int w, int h, const float (&a)[3], const float (&bx)[3], const float (&by)[3]) {
  Rgb rgb(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) rgb.at(x, y, c) = a[c] + bx[c] * x + by[c] * y;
  return rgb;
}

// What holds: every filter's weights on the wanted colour sum to 1 and its gradient-correction
// weights on the centre's colour sum to 0, and every filter is point-symmetric
// (k(-dx, -dy) = k(dx, dy)). So an affine channel contributes exactly its value at the centre,
// and the correction of an affine channel is exactly 0: both methods reconstruct images whose
// channels are affine (each with its own slopes) exactly wherever the window needs no
// mirroring. Mirroring folds a ramp that crosses the edge into a V, so there it is not exact.
TEST(Demosaic, AffineChannelsAreExactInTheInterior) {
  const int w = 40, h = 30;
  struct Ramp {
    const char* name;
    float bx[3];
    float by[3];
  };
  const Ramp ramps[] = {{"x", {0.25f, 0.5f, -0.125f}, {0, 0, 0}},
                        {"y", {0, 0, 0}, {0.375f, -0.25f, 0.125f}},
                        {"diagonal", {0.25f, 0.125f, 0.5f}, {0.25f, -0.375f, 0.0625f}}};
  const float a[3] = {3.0f, 7.5f, 12.25f};
  for (const Ramp& r : ramps)
    for (Cfa cfa : kLayouts)
      for (Method method : kMethods) {
        const Rgb rgb = affine(w, h, a, r.bx, r.by);
        const Rgb out = run(mosaic_of(rgb, cfa), w, h, cfa, method);
        const int margin = method == Method::kMalvar ? 2 : 1;
        for (int y = 0; y < h; ++y)
          for (int x = 0; x < w; ++x) {
            if (!interior(out, x, y, margin)) continue;
            for (int c = 0; c < 3; ++c)
              ASSERT_EQ(out.at(x, y, c), rgb.at(x, y, c))
                  << r.name << " ramp " << where(cfa, method, x, y, c);
          }
      }
}

TEST(Demosaic, AffineChannelsWithArbitrarySlopesAreExactUpToRounding) {
  Rng rng(11);
  const int w = 33, h = 27;
  for (Cfa cfa : kLayouts)
    for (Method method : kMethods) {
      float a[3], bx[3], by[3];
      for (int c = 0; c < 3; ++c) {
        a[c] = float(rng.uniform());
        bx[c] = float(0.05 * rng.normal());
        by[c] = float(0.05 * rng.normal());
      }
      const Rgb rgb = affine(w, h, a, bx, by);
      const Rgb out = run(mosaic_of(rgb, cfa), w, h, cfa, method);
      for (int y = 2; y < h - 2; ++y)
        for (int x = 2; x < w - 2; ++x)
          for (int c = 0; c < 3; ++c)
            ASSERT_NEAR(out.at(x, y, c), rgb.at(x, y, c), 1e-5) << where(cfa, method, x, y, c);
    }
}

TEST(Demosaic, ARampAlongAnEdgeIsExactOnItButNotOneAcrossIt) {
  const int w = 20, h = 16;
  const float a[3] = {1, 2, 3}, bx[3] = {0.5f, 0.25f, 0.75f}, zero[3] = {0, 0, 0};
  const Rgb rgb = affine(w, h, a, bx, zero);  // a ramp in x: mirroring in y leaves it as it is
  for (Cfa cfa : kLayouts) {
    const Rgb out = run(mosaic_of(rgb, cfa), w, h, cfa, Method::kMalvar);
    double across = 0;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c) {
          if (x >= 2 && x < w - 2)
            ASSERT_EQ(out.at(x, y, c), rgb.at(x, y, c)) << where(cfa, Method::kMalvar, x, y, c);
          else
            across = std::max(across, double(std::abs(out.at(x, y, c) - rgb.at(x, y, c))));
        }
    EXPECT_GT(across, 0.01) << cfa_name(cfa) << ": the left and right columns fold the ramp";
  }
}

TEST(Demosaic, EveryLayoutReturnsTheCfaSamplesUnchanged) {
  Rng rng(5);
  const int w = 23, h = 18;
  Rgb rgb(w, h);
  for (float& v : rgb.px) v = float(rng.uniform() * 4 - 1);
  for (Cfa cfa : kLayouts)
    for (Method method : kMethods) {
      const std::vector<float> m = mosaic_of(rgb, cfa);
      const Rgb out = run(m, w, h, cfa, method);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const int c = camera::cfa_channel(cfa, x, y);
          ASSERT_EQ(out.at(x, y, c), rgb.at(x, y, c)) << where(cfa, method, x, y, c);
          ASSERT_EQ(out.at(x, y, c), m[std::size_t(y) * w + x]);
        }
    }
}

// ---- Quality on natural-image-like content.

// A synthetic photograph, since no natural image set is available offline: the dead-leaves
// model (Matheron; Lee, Mumford & Huang 2001), occluding discs with radii drawn from a
// density ~ 1/r^3, which gives the scale invariance and ~1/f amplitude spectrum of natural
// images. Disc colours share their luminance across channels with a small random tint, so
// that the channels' high frequencies are strongly correlated as in natural images (Gunturk
// et al. 2002 report high-band correlations near 1; test below: >= 0.95), which is what
// Malvar's correction relies on; each disc has a gentle shading gradient, and one in five a
// stripe texture (fabric, fences: the high frequencies where interpolators differ). Painted
// at 4x4 supersampling, box-filtered (the pixel aperture) and blurred by a Gaussian of
// sigma 0.7 px (the lens), chosen so that bilinear scores ~29 dB, the difficulty of the
// Kodak set on which the paper's gains were measured.
// Separable Gaussian, edges clamped.
Rgb gaussian_blur(const Rgb& in, double sigma) {
  const int r = int(std::ceil(3 * sigma));
  std::vector<double> k(2 * r + 1);
  double total = 0;
  for (int i = -r; i <= r; ++i) total += k[i + r] = std::exp(-i * i / (2 * sigma * sigma));
  for (double& v : k) v /= total;
  Rgb tmp(in.w, in.h), out(in.w, in.h);
  for (int y = 0; y < in.h; ++y)
    for (int x = 0; x < in.w; ++x)
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (int i = -r; i <= r; ++i) sum += k[i + r] * in.at(std::clamp(x + i, 0, in.w - 1), y, c);
        tmp.at(x, y, c) = float(sum);
      }
  for (int y = 0; y < in.h; ++y)
    for (int x = 0; x < in.w; ++x)
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (int i = -r; i <= r; ++i)
          sum += k[i + r] * tmp.at(x, std::clamp(y + i, 0, in.h - 1), c);
        out.at(x, y, c) = float(sum);
      }
  return out;
}

Rgb natural_image(int w, int h, std::uint64_t seed) {
  constexpr int kS = 4;
  const int sw = w * kS, sh = h * kS;
  std::vector<float> canvas(std::size_t(sw) * sh * 3);
  for (int y = 0; y < sh; ++y)
    for (int x = 0; x < sw; ++x)
      for (int c = 0; c < 3; ++c)
        canvas[(std::size_t(y) * sw + x) * 3 + c] = 0.3f + 0.2f * float(x) / sw + 0.05f * c;
  Rng rng(seed);
  const double rmin = 1.0, rmax = w / 3.0;
  const double a2 = 1 / (rmin * rmin), b2 = 1 / (rmax * rmax);
  const int discs = int(0.3 * w * h);
  for (int i = 0; i < discs; ++i) {
    const double r = kS / std::sqrt(a2 - rng.uniform() * (a2 - b2));  // inverse CDF of 1/r^3
    const double cx = rng.uniform() * sw, cy = rng.uniform() * sh;
    const double lum = 0.05 + 0.9 * rng.uniform();
    double tint[3];
    for (double& t : tint) t = std::clamp(1 + 0.1 * rng.normal(), 0.5, 1.5);
    const double gx = 0.3 * rng.normal() / r, gy = 0.3 * rng.normal() / r;
    const bool striped = rng.uniform() < 0.2;
    const double period = kS * (2.5 + 8 * rng.uniform()), angle = rng.uniform() * M_PI;
    const double fx = std::cos(angle) * 2 * M_PI / period, fy = std::sin(angle) * 2 * M_PI / period;
    const int x0 = std::max(0, int(cx - r)), x1 = std::min(sw - 1, int(cx + r));
    const int y0 = std::max(0, int(cy - r)), y1 = std::min(sh - 1, int(cy + r));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
        if (dx * dx + dy * dy > r * r) continue;
        double l = lum * (1 + gx * dx + gy * dy);
        if (striped) l *= 1 + 0.35 * std::sin(fx * x + fy * y);
        for (int c = 0; c < 3; ++c)
          canvas[(std::size_t(y) * sw + x) * 3 + c] = float(std::clamp(l * tint[c], 0.0, 1.0));
      }
  }
  Rgb img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        double sum = 0;
        for (int j = 0; j < kS; ++j)
          for (int i = 0; i < kS; ++i)
            sum += canvas[((std::size_t(y) * kS + j) * sw + x * kS + i) * 3 + c];
        img.at(x, y, c) = float(sum / (kS * kS));
      }
  return gaussian_blur(img, 0.7);
}

// High-pass (Laplacian) correlation of channels a and b: ~1 for natural images.
double high_pass_correlation(const Rgb& img, int a, int b) {
  double ab = 0, aa = 0, bb = 0;
  for (int y = 1; y < img.h - 1; ++y)
    for (int x = 1; x < img.w - 1; ++x) {
      auto laplacian = [&](int c) {
        return 4.0 * img.at(x, y, c) - img.at(x - 1, y, c) - img.at(x + 1, y, c) -
               img.at(x, y - 1, c) - img.at(x, y + 1, c);
      };
      const double u = laplacian(a), v = laplacian(b);
      ab += u * v, aa += u * u, bb += v * v;
    }
  return ab / std::sqrt(aa * bb);
}

// PSNR (peak 1) over the pixels at least 2 from every edge, all three channels.
double psnr(const Rgb& a, const Rgb& b) {
  double se = 0;
  std::size_t n = 0;
  for (int y = 2; y < a.h - 2; ++y)
    for (int x = 2; x < a.w - 2; ++x)
      for (int c = 0; c < 3; ++c, ++n) se += std::pow(double(a.at(x, y, c)) - b.at(x, y, c), 2);
  return 10 * std::log10(double(n) / se);
}

TEST(Demosaic, MalvarBeatsBilinearByFourDecibelsOnNaturalImageStatistics) {
  // Measured (seeds 1-3, 256x256, every layout; printed below): Malvar 35.5-36.3 dB,
  // bilinear 28.7-29.4 dB, gain 6.7-6.9 dB. The paper reports ~5.5 dB on the Kodak set; the
  // gain grows with the channels' correlation: with tints of 0.2 instead of 0.1 the high-band
  // correlation falls to ~0.89 and the gain to ~4.2 dB.
  for (std::uint64_t seed : {1, 2, 3}) {
    const Rgb truth = natural_image(256, 256, seed);
    const double rg = high_pass_correlation(truth, 0, 1), bg = high_pass_correlation(truth, 2, 1);
    std::printf("  seed %d: high-band correlation R-G %.3f, B-G %.3f\n", int(seed), rg, bg);
    EXPECT_GE(rg, 0.95);
    EXPECT_GE(bg, 0.95);
    for (Cfa cfa : kLayouts) {
      const std::vector<float> m = mosaic_of(truth, cfa);
      const double malvar = psnr(run(m, truth.w, truth.h, cfa, Method::kMalvar), truth);
      const double bilinear = psnr(run(m, truth.w, truth.h, cfa, Method::kBilinear), truth);
      std::printf("  seed %d %s: PSNR malvar %.2f dB, bilinear %.2f dB, gain %.2f dB\n",
                  int(seed), cfa_name(cfa), malvar, bilinear, malvar - bilinear);
      EXPECT_GE(malvar - bilinear, 4.0) << "seed " << seed << " " << cfa_name(cfa);
    }
  }
}

// ---- OpenCV, to pin the layout naming down.

// OpenCV names its Bayer codes by the 2nd and 3rd pixels of the SECOND row, not by the
// top-left block: found empirically below, and stated by its documentation. Ours (the camera
// vendors' naming, the top-left 2x2 block row by row) maps as
//   RGGB -> COLOR_BayerBG2RGB    BGGR -> COLOR_BayerRG2RGB
//   GRBG -> COLOR_BayerGB2RGB    GBRG -> COLOR_BayerGR2RGB
// i.e. OpenCV's name is ours read from pixel (1, 1). The same holds for the _EA codes.
struct OpenCvCode {
  const char* name;
  int bilinear;
  int edge_aware;
};
constexpr OpenCvCode kOpenCv[] = {
    {"BayerBG", cv::COLOR_BayerBG2RGB, cv::COLOR_BayerBG2RGB_EA},
    {"BayerGB", cv::COLOR_BayerGB2RGB, cv::COLOR_BayerGB2RGB_EA},
    {"BayerRG", cv::COLOR_BayerRG2RGB, cv::COLOR_BayerRG2RGB_EA},
    {"BayerGR", cv::COLOR_BayerGR2RGB, cv::COLOR_BayerGR2RGB_EA},
};

std::string opencv_name(Cfa cfa) {
  switch (cfa) {
    case Cfa::kRGGB: return "BayerBG";
    case Cfa::kBGGR: return "BayerRG";
    case Cfa::kGRBG: return "BayerGB";
    case Cfa::kGBRG: return "BayerGR";
    case Cfa::kMono: break;
  }
  return "?";
}

Rgb from_opencv(const cv::Mat& m, double scale) {
  Rgb out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = float(m.at<cv::Vec3w>(y, x)[c] / scale);
  return out;
}

// Smooth and saturated, with three unlike channels: every demosaicer reconstructs it well with
// the right layout, and a wrong one (even only R and B swapped) shows at once.
Rgb colour_field(int w, int h) {
  Rgb img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      img.at(x, y, 0) = float(0.1 + 0.8 * x / w);
      img.at(x, y, 1) = float(0.5 + 0.3 * std::sin(0.15 * x + 0.1 * y));
      img.at(x, y, 2) = float(0.9 - 0.8 * y / h);
    }
  return img;
}

TEST(Demosaic, OpenCvBayerCodesNameTheSecondRow) {
  // OpenCV takes 8/16-bit input: the truth is quantised to 16 bits first, so that ours and
  // OpenCV see the same samples.
  constexpr double kScale = 60000;
  Rgb truth = colour_field(96, 64);
  for (float& v : truth.px) v = float(std::round(v * kScale) / kScale);
  for (Cfa cfa : kLayouts) {
    const std::vector<float> m = mosaic_of(truth, cfa);
    cv::Mat m16(truth.h, truth.w, CV_16UC1);
    for (int y = 0; y < truth.h; ++y)
      for (int x = 0; x < truth.w; ++x)
        m16.at<std::uint16_t>(y, x) =
            std::uint16_t(std::lround(m[std::size_t(y) * truth.w + x] * kScale));
    const Rgb ours = run(m, truth.w, truth.h, cfa, Method::kBilinear);
    std::string same_as_ours, best_edge_aware;
    double best_psnr = 0, second_psnr = 0;
    for (const OpenCvCode& code : kOpenCv) {
      cv::Mat out;
      cv::cvtColor(m16, out, code.bilinear);
      // OpenCV's bilinear is the same filter: equal up to its rounding to whole 16-bit units.
      double worst = 0;
      const Rgb theirs = from_opencv(out, kScale);
      for (int y = 2; y < truth.h - 2; ++y)
        for (int x = 2; x < truth.w - 2; ++x)
          for (int c = 0; c < 3; ++c)
            worst = std::max(worst, std::abs(double(theirs.at(x, y, c)) - ours.at(x, y, c)));
      if (worst <= 1.0 / kScale) {
        EXPECT_TRUE(same_as_ours.empty()) << "two OpenCV codes match " << cfa_name(cfa);
        same_as_ours = code.name;
      }
      cv::demosaicing(m16, out, code.edge_aware);
      const double p = psnr(from_opencv(out, kScale), truth);
      if (p > best_psnr) {
        second_psnr = best_psnr;
        best_psnr = p, best_edge_aware = code.name;
      } else {
        second_psnr = std::max(second_psnr, p);
      }
    }
    EXPECT_EQ(same_as_ours, opencv_name(cfa)) << cfa_name(cfa);
    // The edge-aware method is another algorithm: only the right layout reconstructs well.
    EXPECT_EQ(best_edge_aware, opencv_name(cfa)) << cfa_name(cfa);
    EXPECT_GT(best_psnr, second_psnr + 20) << cfa_name(cfa);
    std::printf("  %s = OpenCV %s; its EA mode: %.1f dB, next best code %.1f dB\n",
                cfa_name(cfa), best_edge_aware.c_str(), best_psnr, second_psnr);
  }
}

// ---- Contracts.

TEST(Demosaic, TheResultDoesNotDependOnTheThreadCount) {
  const Rgb truth = natural_image(130, 70, 4);
  const std::vector<float> m = mosaic_of(truth, Cfa::kGRBG);
  const int before = omp_get_max_threads();
  omp_set_num_threads(1);
  const Rgb one = run(m, truth.w, truth.h, Cfa::kGRBG, Method::kMalvar);
  omp_set_num_threads(2);
  const Rgb two = run(m, truth.w, truth.h, Cfa::kGRBG, Method::kMalvar);
  omp_set_num_threads(before);
  EXPECT_EQ(std::memcmp(one.px.data(), two.px.data(), one.px.size() * sizeof(float)), 0);
}

TEST(Demosaic, ReportsProgressAndStopsWhenAsked) {
  const int w = 40, h = 40;
  std::vector<float> m(std::size_t(w) * h, 0.5f);
  std::vector<float> rgb(m.size() * 3);
  std::vector<double> seen;
  demosaic(m.data(), w, h, Cfa::kRGGB, rgb.data(), {},
           [&](double f, std::string_view) { return seen.push_back(f), true; });
  ASSERT_FALSE(seen.empty());
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_DOUBLE_EQ(seen.back(), 1.0);
  int calls = 0;
  EXPECT_THROW(demosaic(m.data(), w, h, Cfa::kRGGB, rgb.data(), {},
                        [&](double, std::string_view) { return ++calls < 3; }),
               Cancelled);
  EXPECT_EQ(calls, 3);
}

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.message();
  }
  return "no error";
}

TEST(Demosaic, RefusesWhatIsNotABayerMosaic) {
  std::vector<float> m(10), rgb(30);
  EXPECT_NE(error_of([&] { demosaic(m.data(), 1, 10, Cfa::kRGGB, rgb.data()); })
                .find("cannot demosaic a 1x10 mosaic; a Bayer mosaic needs at least 2x2"),
            std::string::npos);
  EXPECT_NE(error_of([&] { demosaic(m.data(), 2, 5, Cfa::kMono, rgb.data()); }).find("mono"),
            std::string::npos);
  EXPECT_EQ(parse_method("bilinear"), Method::kBilinear);
  EXPECT_EQ(std::string(method_name(parse_method("malvar"))), "malvar");
  EXPECT_NE(error_of([] { parse_method("vng"); }).find("unknown demosaicing method 'vng'"),
            std::string::npos);
}

TEST(DemosaicImage, KeepsAttributesButCfaNamesTheMethodAndTheSourceLayout) {
  const Rgb truth = natural_image(20, 14, 2);
  exr::Image in(truth.w, truth.h, 1);
  in.pixels = mosaic_of(truth, Cfa::kGBRG);
  in.attributes = {{"cfa", "GBRG"}, {"camera", "virtual rig"}};
  const exr::Image out = demosaic_image(in, "m.exr", {Method::kBilinear});
  EXPECT_EQ(out.channels, 3);
  EXPECT_EQ(out.width, truth.w);
  EXPECT_EQ(out.height, truth.h);
  EXPECT_EQ(out.attributes, (std::map<std::string, std::string>{{"camera", "virtual rig"},
                                                                 {"demosaic", "bilinear"},
                                                                 {"source_cfa", "GBRG"}}));
  EXPECT_EQ(out.pixels, run(in.pixels, truth.w, truth.h, Cfa::kGBRG, Method::kBilinear).px);
}

TEST(DemosaicImage, ErrorsSayWhatIsWrongAndWhatToDo) {
  exr::Image in(8, 6, 1);
  EXPECT_NE(error_of([&] { demosaic_image(in, "m.exr"); })
                .find("'m.exr' has no 'cfa' attribute; demosaic needs the colour filter layout"),
            std::string::npos);
  in.attributes["cfa"] = "RGBG";
  EXPECT_NE(error_of([&] { demosaic_image(in, "m.exr"); })
                .find("'m.exr' has an unknown 'cfa' attribute 'RGBG'; it must be RGGB, BGGR"),
            std::string::npos);
  in.attributes["cfa"] = "mono";
  EXPECT_NE(error_of([&] { demosaic_image(in, "m.exr"); }).find("mono image"), std::string::npos);
  exr::Image rgb(8, 6, 3);
  rgb.attributes["cfa"] = "RGGB";
  EXPECT_NE(error_of([&] { demosaic_image(rgb, "c.exr"); })
                .find("'c.exr' has 3 channels (R, G, B): it is not a Bayer mosaic"),
            std::string::npos);
  exr::Image thin(1, 6, 1);
  thin.attributes["cfa"] = "RGGB";
  EXPECT_NE(error_of([&] { demosaic_image(thin, "t.exr"); }).find("'t.exr' is 1x6"),
            std::string::npos);
}

}  // namespace
}  // namespace tl::demosaic
