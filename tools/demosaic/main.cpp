// demosaic: a linear HDR Bayer mosaic (EXR, one channel + "cfa") to an RGB EXR + manifest.
#include <chrono>
#include <filesystem>

#include "cli/tool.h"
#include "demosaic/demosaic.h"
#include "io/atomic.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  demosaic hdr/grid-3-5.exr -o rgb/grid-3-5.exr\n"
    "      Malvar-He-Cutler; the layout comes from the mosaic's 'cfa' attribute\n"
    "  demosaic hdr/white.exr -o rgb/white.exr --method bilinear --half\n"
    "      the bilinear baseline, stored as half floats\n";

// The mosaic's own manifest, when it has one: recorded as an input, and refused when it
// names another layout than the file does (one of them was not made for the other).
void check_input_manifest(const fs::path& manifest, camera::Cfa cfa) {
  const io::Json doc =
      io::parse_json(io::read_file(manifest), "manifest " + quote(manifest.string()),
                     "re-run the tool that wrote the mosaic, or remove the broken manifest");
  if (doc.is_object() && doc.contains("cfa") && doc["cfa"].is_string() &&
      doc["cfa"].get<std::string>() != camera::cfa_name(cfa))
    throw Error("manifest " + quote(manifest.string()) + " says cfa " +
                    quote(doc["cfa"].get<std::string>()) + " but the mosaic's attribute says " +
                    quote(camera::cfa_name(cfa)),
                "the manifest belongs to another file; re-run the tool that wrote the mosaic");
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("demosaic",
                 "Demosaic a linear Bayer mosaic (one-channel EXR with a 'cfa' attribute) into "
                 "an RGB EXR, by Malvar-He-Cutler 2004 or bilinear interpolation.",
                 kExamples);
  fs::path input;
  std::string method = demosaic::method_name(demosaic::Method::kMalvar);
  bool half = false;
  tool.app()
      .add_option("input", input,
                  "Bayer mosaic: a one-channel (Y) float EXR with a 'cfa' attribute")
      ->required()
      ->type_name("IN.exr");
  tool.describe_output("Output RGB EXR; its manifest is written beside it as OUT.exr.json");
  tool.option("--method", method, "malvar (5x5 gradient-corrected) or bilinear (the baseline)")
      ->check(CLI::IsMember({"malvar", "bilinear"}));
  tool.flag("--half", half, "Store half floats (16-bit) instead of float32");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path output = tool.standard().output;
    const fs::path manifest = io::manifest_path(output);
    const fs::path in_manifest = io::manifest_path(input);
    io::check_output(output, tool.standard().overwrite, {input, in_manifest});
    io::check_not_input(manifest, {input, in_manifest, tool.standard().params_file});

    const exr::Image mosaic = exr::read(input);
    const camera::Cfa cfa = demosaic::mosaic_layout(mosaic, input.string());
    std::error_code ec;
    const bool has_manifest = fs::is_regular_file(in_manifest, ec);
    if (has_manifest) check_input_manifest(in_manifest, cfa);

    demosaic::Options opt;
    opt.method = demosaic::parse_method(method);
    const auto work = std::chrono::steady_clock::now();
    const exr::Image rgb = demosaic::demosaic_image(mosaic, input.string(), opt, tool.progress());
    const double demosaic_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - work).count();

    exr::WriteOptions write;
    write.pixel_type = half ? exr::PixelType::kHalf : exr::PixelType::kFloat;
    const io::CommitResult written = exr::write(output, rgb, write);

    io::Manifest m = tool.manifest("rgb/1");
    m.add_input(input);
    if (has_manifest) m.add_input(in_manifest);
    if (!tool.standard().params_file.empty()) m.add_input(tool.standard().params_file);
    m.add_output(output, {std::size_t(rgb.height), std::size_t(rgb.width), 3},
                 half ? "half" : "float32");
    m["width"] = rgb.width;
    m["height"] = rgb.height;
    m["cfa"] = camera::cfa_name(cfa);
    m.stats()["megapixels"] = double(rgb.width) * rgb.height / 1e6;
    m.timing()["demosaic_seconds"] = demosaic_seconds;
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.write(manifest);
    tool.note(output.string() + ": " + std::to_string(rgb.width) + "x" +
              std::to_string(rgb.height) + " RGB from a " + camera::cfa_name(cfa) + " mosaic (" +
              method + (written == io::CommitResult::kUnchanged ? ", unchanged)" : ")"));
  });
}
