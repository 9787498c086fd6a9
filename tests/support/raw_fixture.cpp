// tl-raw-fixture: writes synthetic raw brackets (raw/1) for the CLI suites, until cam-bracket
// and the virtual rig can, and shows what is inside an EXR. Test-only; built into
// build/test-bin.
//
//   tl-raw-fixture bracket [--size WxH] [--cfa RGGB] [--bit-depth 10] [--exposures LIST]
//                  [--rate flat|ramp|decades|checker|black] [--rate-max DN/s] [--vignette F]
//                  [--colour-gain R,G,B] [--pedestal DN] [--read-noise DN] [--shot DN]
//                  [--seed N (noise)] [--model M] [--serial S] [--pattern ID] [--corrupt KIND] -o
//                  F.h5
//   tl-raw-fixture inspect F.exr
//       prints {"width", "height", "channels", "attributes", "pixels"} as JSON on stdout
//
// The model is tests/support/raw_synth.h. --cfa takes any text: one that is not a known
// layout is written as it is (write_raw would refuse it), to test the readers' errors, as is
// --corrupt exposure-count (an /exposure_s one entry short of the frames).
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "acquire/raw.h"
#include "cli/parse.h"
#include "cli/tool.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "support/raw_synth.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::size_t start = 0;
  for (;;) {
    const std::size_t at = s.find(sep, start);
    parts.push_back(s.substr(start, at - start));
    if (at == std::string::npos) return parts;
    start = at + 1;
  }
}

// "1/30,2/30,0.5": seconds, each a decimal or a fraction.
std::vector<double> parse_exposures(const std::string& text) {
  std::vector<double> out;
  for (const std::string& item : split(text, ',')) {
    const auto slash = item.find('/');
    double v = cli::parse_double(item.substr(0, slash), "--exposures");
    if (slash != std::string::npos) v /= cli::parse_double(item.substr(slash + 1), "--exposures");
    if (!(v > 0)) throw UsageError("--exposures: " + quote(item) + " is not a positive time");
    out.push_back(v);
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("tl-raw-fixture", "Write synthetic raw brackets (raw/1) for tests.");
  synth::SynthOptions o;
  Size size{o.width, o.height};
  std::string cfa = "RGGB", exposures = "1/30,2/30,4/30,8/30,16/30,32/30,60/30";
  std::string rate = "ramp", gain = "1,1,1", corrupt;
  double rate_max = 2000;
  std::string inspected;
  CLI::App* bracket = tool.app().add_subcommand("bracket", "Write one synthetic raw bracket (-o)");
  bracket->fallthrough();
  CLI::App* inspect =
      tool.app().add_subcommand("inspect", "Print an EXR's size, attributes and pixels as JSON");
  inspect->add_option("exr", inspected, "EXR file")->required();
  tool.app().require_subcommand(1);
  tool.option("--size", size, "Frame size");
  tool.option("--cfa", cfa, "CFA attribute (any text; unknown ones are written as given)");
  tool.option("--bit-depth", o.bit_depth, "Sensor bit depth", 1, 16);
  tool.option("--exposures", exposures, "Exposure times, comma-separated (1/30 or 0.033)");
  tool.option("--rate", rate, "Rate map: flat, ramp, decades, checker, black");
  tool.option("--rate-max", rate_max, "Largest rate of the map (DN/s)");
  tool.option("--vignette", o.vignette, "Vignetting: corners get 1 - F of the light");
  tool.option("--colour-gain", gain, "Gain of the R, G and B pixels");
  tool.option("--pedestal", o.pedestal, "Raw value at zero exposure (DN)");
  tool.option("--read-noise", o.read_noise, "Read noise (DN, standard deviation)");
  tool.option("--shot", o.shot, "Shot noise: variance in DN per DN of signal");
  tool.option("--model", o.model, "Camera model attribute");
  tool.option("--serial", o.serial, "Camera serial attribute");
  tool.option("--pattern", o.pattern, "Pattern id attribute");
  tool.option("--corrupt", corrupt, "exposure-count: /exposure_s one entry short");

  return tool.run(argc, argv, [&] {
    if (inspect->parsed()) {
      const exr::Image img = exr::read(inspected);
      io::Json j;
      j["width"] = img.width;
      j["height"] = img.height;
      j["channels"] = img.channels;
      j["attributes"] = img.attributes;
      j["pixels"] = img.pixels;
      std::cout << j.dump() << "\n";
      return;
    }
    if (tool.standard().output.empty()) throw UsageError("bracket needs -o FILE.h5");
    io::check_output(tool.standard().output, tool.standard().overwrite);
    o.width = size.w;
    o.height = size.h;
    o.exposures = parse_exposures(exposures);
    o.seed = tool.standard().seed;
    o.rate = synth::rate_map(rate, rate_max, o.width, o.height);
    const auto g = split(gain, ',');
    if (g.size() != 3) throw UsageError("--colour-gain: give three gains R,G,B");
    for (int c = 0; c < 3; ++c) o.colour_gain[c] = cli::parse_double(g[c], "--colour-gain");
    if (corrupt != "" && corrupt != "exposure-count")
      throw UsageError("--corrupt: unknown kind " + quote(corrupt));
    bool known = true;
    try {
      o.cfa = camera::parse_cfa(cfa);
    } catch (const Error&) {
      known = false;
    }
    const acquire::RawBracket b = synth::synth_bracket(o);
    if (known && corrupt.empty())
      acquire::write_raw(tool.standard().output, b);
    else
      synth::write_raw_unchecked(tool.standard().output, b, cfa, corrupt == "exposure-count");
  });
}
