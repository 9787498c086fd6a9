// tl-test-fixture: writes and inspects the files the CLI suites need before the tool that
// makes them exists (a Bayer EXR before hdr-merge), through the same library the tools use.
// Test support only: built with the tests into build/test-bin, not installed, not a tool.
//
//   tl-test-fixture exr-rgb    -o F --width W --height H        the test scene, RGB
//   tl-test-fixture exr-mosaic -o F --width W --height H --cfa L [--cfa-attribute TEXT|--no-cfa]
//       the scene sampled through layout L; the "cfa" attribute says L unless told otherwise
//   tl-test-fixture exr-info F                                  "WxHxC", then "name=value" lines
//   tl-test-fixture exr-compare A B [--margin N]                max |A - B| over the pixels
//                                                               at least N from every edge
//
// The scene has affine channels with unlike slopes: a demosaicer with the right layout
// reconstructs it exactly away from the borders, and a wrong layout shows at once.
#include <CLI/CLI.hpp>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include "acquire/device.h"
#include "demosaic/demosaic.h"
#include "io/exr.h"
#include "util/error.h"

using namespace tl;

namespace {

exr::Image scene(int w, int h) {
  exr::Image img(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      img.at(x, y, 0) = 0.1f + 0.8f * float(x) / float(w);
      img.at(x, y, 1) = 0.2f + 0.5f * float(y) / float(h) + 0.2f * float(x) / float(w);
      img.at(x, y, 2) = 0.9f - 0.6f * float(x + y) / float(w + h);
    }
  return img;
}

double max_difference(const exr::Image& a, const exr::Image& b, int margin) {
  if (a.width != b.width || a.height != b.height || a.channels != b.channels)
    throw Error("the images differ in size or channels");
  double worst = 0;
  for (int y = margin; y < a.height - margin; ++y)
    for (int x = margin; x < a.width - margin; ++x)
      for (int c = 0; c < a.channels; ++c)
        worst = std::max(worst, std::abs(double(a.at(x, y, c)) - b.at(x, y, c)));
  return worst;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Test fixtures for the translucent CLI suites", "tl-test-fixture");
  app.require_subcommand(1);
  std::string output, cfa = "RGGB", cfa_attribute, a, b;
  int width = 64, height = 48, margin = 2;
  bool no_cfa = false;

  auto* rgb = app.add_subcommand("exr-rgb", "Write the test scene as an RGB EXR");
  auto* mosaic = app.add_subcommand("exr-mosaic", "Write the test scene as a Bayer mosaic EXR");
  for (auto* sub : {rgb, mosaic}) {
    sub->add_option("-o", output, "Output EXR")->required();
    sub->add_option("--width", width)->check(CLI::Range(1, 1 << 16));
    sub->add_option("--height", height)->check(CLI::Range(1, 1 << 16));
  }
  mosaic->add_option("--cfa", cfa, "Layout the scene is sampled through");
  mosaic->add_option("--cfa-attribute", cfa_attribute,
                     "Text of the cfa attribute (default: --cfa)");
  mosaic->add_flag("--no-cfa", no_cfa, "Write no cfa attribute");
  auto* info = app.add_subcommand("exr-info", "Print size, channels and attributes");
  info->add_option("file", a)->required();
  auto* compare = app.add_subcommand("exr-compare", "Print the largest difference");
  compare->add_option("a", a)->required();
  compare->add_option("b", b)->required();
  compare->add_option("--margin", margin)->check(CLI::Range(0, 1 << 16));
  CLI11_PARSE(app, argc, argv);

  try {
    if (*rgb) {
      exr::write(output, scene(width, height));
    } else if (*mosaic) {
      const exr::Image truth = scene(width, height);
      exr::Image m(width, height, 1);
      demosaic::mosaic(truth.pixels.data(), width, height, camera::parse_cfa(cfa),
                       m.pixels.data());
      if (!no_cfa) m.attributes["cfa"] = cfa_attribute.empty() ? cfa : cfa_attribute;
      exr::write(output, m);
    } else if (*info) {
      const exr::Image img = exr::read(a);
      std::cout << img.width << "x" << img.height << "x" << img.channels << "\n";
      for (const auto& [name, value] : img.attributes) std::cout << name << "=" << value << "\n";
    } else if (*compare) {
      std::printf("%.9g\n", max_difference(exr::read(a), exr::read(b), margin));
    }
  } catch (const Error& e) {
    std::cerr << "tl-test-fixture: error: " << e.message() << "\n";
    return 1;
  }
  return 0;
}
