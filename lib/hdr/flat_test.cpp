#include "hdr/flat.h"

#include <gtest/gtest.h>

#include <cmath>

#include "support/raw_synth.h"
#include "util/error.h"

namespace tl::hdr {
namespace {

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.message();
  }
  return "(no error)";
}

// The radiance pattern the flat must reveal: a checkerboard of 1 and 0.25 with a gradient.
double radiance(int x, int y) {
  return (((x / 8 + y / 8) % 2) ? 0.25 : 1.0) * (1 + x / 100.0);
}

// Means over the pixels of each colour of the vignetting and colour gain together.
std::array<double, 3> colour_means(const synth::SynthOptions& o) {
  std::array<double, 3> sum{}, n{};
  for (int y = 0; y < o.height; ++y)
    for (int x = 0; x < o.width; ++x) {
      const int c = camera::cfa_channel(o.cfa, x, y);
      sum[c] += synth::true_rate(o, x, y) / o.rate(x, y);
      n[c] += 1;
    }
  for (int c = 0; c < 3; ++c) sum[c] /= n[c];
  return sum;
}

synth::SynthOptions vignetted(double scale) {
  synth::SynthOptions o;
  o.width = 96;
  o.height = 64;
  o.cfa = camera::Cfa::kGRBG;
  o.vignette = 0.6;
  o.colour_gain = {1.0, 0.8, 0.55};
  o.rate = [scale](int x, int y) { return scale * radiance(x, y); };
  return o;
}

TEST(FlatField, DivisionRecoversTheRadiancePatternUnderVignetting) {
  // Exact images (no sensor): scene = L * gain_c * V, flat = W * gain_c * V.
  const synth::SynthOptions scene = vignetted(1000);
  synth::SynthOptions white = scene;
  white.rate = [](int, int) { return 700.0; };
  HdrImage img, flat;
  for (HdrImage* h : {&img, &flat}) {
    h->width = scene.width;
    h->height = scene.height;
    h->cfa = scene.cfa;
    h->pixels.resize(h->size());
  }
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      img.pixels[y * scene.width + x] = float(synth::true_rate(scene, x, y));
      flat.pixels[y * scene.width + x] = float(synth::true_rate(white, x, y));
    }
  const FlatStats st = apply_flat(img, flat);
  EXPECT_EQ(st.masked, 0u);
  // out = L * gain_c * mean_c(V): the vignetting is gone, each colour keeps its mean level.
  const std::array<double, 3> k = colour_means(scene);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(st.colour_mean[c], 700 * k[c], 1e-6 * 700);
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      const int c = camera::cfa_channel(scene.cfa, x, y);
      ASSERT_NEAR(img.pixels[y * scene.width + x] / (1000 * radiance(x, y) * k[c]), 1, 1e-5)
          << x << "," << y;
    }
}

TEST(FlatField, DivisionRecoversTheRadianceThroughTheMerge) {
  synth::SynthOptions scene = vignetted(3000);
  scene.read_noise = 0.5;
  synth::SynthOptions white = scene;
  white.rate = [](int, int) { return 3000.0; };
  white.seed = 2;
  HdrImage img, flat;
  merge_bracket(synth::synth_bracket(scene), {}, img);
  merge_bracket(synth::synth_bracket(white), {}, flat);
  apply_flat(img, flat);
  const std::array<double, 3> k = colour_means(scene);
  double worst = 0;
  for (int y = 0; y < scene.height; ++y)
    for (int x = 0; x < scene.width; ++x) {
      const int c = camera::cfa_channel(scene.cfa, x, y);
      const double ratio = img.pixels[y * scene.width + x] / (3000 * radiance(x, y) * k[c]);
      worst = std::max(worst, std::abs(ratio - 1));
    }
  // Rounding and read noise on raw values of hundreds of DN: within 2%.
  EXPECT_LT(worst, 0.02);
}

TEST(FlatField, DarkFlatPixelsBecomeZeroAndAreCounted) {
  HdrImage img, flat;
  for (HdrImage* h : {&img, &flat}) {
    h->width = 4;
    h->height = 4;
    h->cfa = camera::Cfa::kMono;
    h->pixels.assign(16, 100);
  }
  flat.pixels[5] = 1;              // 1% of the mean
  flat.pixels[6] = std::nanf("");  // not finite
  const FlatStats st = apply_flat(img, flat);
  EXPECT_EQ(st.masked, 2u);
  EXPECT_EQ(img.pixels[5], 0);
  EXPECT_EQ(img.pixels[6], 0);
  // The mean of the finite flat values is (14 * 100 + 1) / 15.
  EXPECT_NEAR(img.pixels[0], 100 * (1401.0 / 15) / 100, 1e-3);
}

TEST(FlatField, RejectsAnotherCameraOrAnEmptyColour) {
  HdrImage img, flat;
  for (HdrImage* h : {&img, &flat}) {
    h->width = 4;
    h->height = 4;
    h->cfa = camera::Cfa::kRGGB;
    h->pixels.assign(16, 100);
  }
  flat.cfa = camera::Cfa::kBGGR;
  EXPECT_NE(message_of([&] { apply_flat(img, flat); }).find("the flat field is 4x4 BGGR"),
            std::string::npos);
  flat.cfa = camera::Cfa::kRGGB;
  for (int y = 0; y < 4; y += 2)
    for (int x = 0; x < 4; x += 2) flat.pixels[y * 4 + x] = 0;  // every red pixel
  EXPECT_NE(message_of([&] { apply_flat(img, flat); }).find("no positive mean in red"),
            std::string::npos);
  FlatOptions opt;
  opt.min_relative = 0;
  EXPECT_THROW(apply_flat(img, flat, opt), Error);
}

}  // namespace
}  // namespace tl::hdr
