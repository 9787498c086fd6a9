// relight: the sample's outgoing radiance under an image projected onto it,
// Lo(xo) = sum over xi of Li(xi) Rd(xi, xo), from measured responses or any model.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>

#include "cli/tool.h"
#include "factor/model.h"
#include "io/atomic.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "render/relight.h"
#include "util/error.h"
#include "util/format.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  relight responses.h5 logo.png -o measured.exr\n"
    "  relight model-nmf.h5 logo.png -o modelled.exr --compare measured.exr --preview view.png\n"
    "      measured against modelled appearance under the same projection (Peers et al. 2006,\n"
    "      Figure 1); the relative error goes to stderr and the manifest\n"
    "  relight model-nmf.h5 texture.exr --fit resize -o lo.exr\n"
    "      a texture of any size, scaled onto the sample grid\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("relight",
                 "Render the sample under an image projected onto it: Lo(xo) = sum over xi of "
                 "Li(xi) Rd(xi, xo), from a responses.h5 or a model (model-nmf.h5, "
                 "model-svdga.h5), as linear RGB EXR over the sample grid.",
                 kExamples);
  fs::path model_path, image_path, compare_path, preview_path;
  std::string fit_name = "crop", png_name = "srgb";
  bool half = false;
  tool.app()
      .add_option("model", model_path, "responses.h5 or a model (any file sss-eval takes)")
      ->required();
  tool.app()
      .add_option("image", image_path,
                  "Projected image in projector space: PNG (8/16 bit) or EXR (linear)")
      ->required();
  tool.describe_output("Outgoing radiance (EXR, R G B, W x H of the sample grid)");
  tool.option("--fit", fit_name,
              "crop: cut the responses' ROI out of a projector-resolution image; resize: scale "
              "the whole image onto the grid");
  tool.option("--png", png_name, "PNG values: srgb (decoded to linear) or linear (value / white)");
  tool.option("--compare", compare_path,
              "Reference rendering (EXR over the same grid): report the relative error");
  tool.option("--preview", preview_path, "Also write an sRGB PNG of the result for viewing");
  tool.flag("--half", half, "Write the EXR as half floats");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const fs::path params = tool.standard().params_file;
    render::Fit fit;
    render::PngDecode png;
    if (!render::fit_from_string(fit_name, &fit))
      throw UsageError("--fit must be 'crop' or 'resize', got " + quote(fit_name));
    if (!render::png_decode_from_string(png_name, &png))
      throw UsageError("--png must be 'srgb' or 'linear', got " + quote(png_name));
    const bool overwrite = tool.standard().overwrite;
    io::check_output(out, overwrite, {model_path, image_path, compare_path, params});
    io::check_output(io::manifest_path(out), true, {model_path, image_path, compare_path});
    if (!preview_path.empty())
      io::check_output(preview_path, overwrite, {model_path, image_path, compare_path, out});

    const auto model = factor::load_model(model_path);
    const responses::Info& info = model->info();
    const exr::Image light = render::light_on_grid(render::read_light(image_path, png), info, fit);
    exr::Image reference;
    if (!compare_path.empty()) reference = exr::read(compare_path);
    exr::Image lo = render::relight(*model, light, {}, tool.progress());
    std::optional<render::Comparison> cmp;
    if (!compare_path.empty()) cmp = render::compare(lo, reference);

    lo.attributes["quantity"] = "outgoing light per texel, sum over xi of Li(xi) Rd(xi, xo)";
    lo.attributes["method"] = model->method();
    exr::WriteOptions wo;
    wo.pixel_type = half ? exr::PixelType::kHalf : exr::PixelType::kFloat;
    // The image, its preview and the manifest are written before any is renamed into place
    // (io::FileGroup): a kill while they are written leaves the old set.
    io::FileGroup outputs;
    exr::write(outputs.add(out), lo, wo);
    if (!preview_path.empty()) render::write_preview(outputs.add(preview_path), lo);

    io::Manifest m = tool.manifest("relight/1");
    m.add_input(model_path);
    m.add_input(image_path);
    if (!compare_path.empty()) m.add_input(compare_path);
    if (!params.empty()) m.add_input(params);
    m.add_output(outputs, out, {std::size_t(info.height), std::size_t(info.width), 3},
                 half ? "half" : "float32");
    if (!preview_path.empty()) m.add_output(outputs, preview_path);
    m["method"] = model->method();
    m["grid"] = {info.width, info.height};
    m["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
    m["kernel_size"] = info.kernel_size;
    m["pixel_pitch_mm"] = info.pixel_pitch_mm;
    double light_sum[3] = {0, 0, 0}, out_sum[3] = {0, 0, 0};
    for (std::size_t i = 0; i < lo.pixels.size(); ++i) {
      light_sum[i % 3] += light.pixels[i];
      out_sum[i % 3] += lo.pixels[i];
    }
    m.stats() = {{"light_sum", {light_sum[0], light_sum[1], light_sum[2]}},
                 {"radiance_sum", {out_sum[0], out_sum[1], out_sum[2]}}};
    if (cmp)
      m.stats()["compare"] = {{"reference", compare_path.string()},
                              {"relative_error", cmp->relative_error},
                              {"rmse", cmp->rmse},
                              {"peak", cmp->peak}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.stage(outputs, io::manifest_path(out));
    outputs.commit();
    if (cmp)
      tool.note("relative error " + format_number(cmp->relative_error) + " (RMSE " + format_number(cmp->rmse) +
                ") against " + compare_path.string());
    else
      tool.note(model->method() + " relit in " + out.string());
  });
}
