// export-textures: a factored model as EXR textures over the sample grid and material.json,
// which tells a renderer how to evaluate Rd(xi, xo) from them.
#include <algorithm>
#include <chrono>
#include <filesystem>
#include <set>

#include "cli/tool.h"
#include "export/textures.h"
#include "factor/model.h"
#include "io/atomic.h"
#include "io/manifest.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  export-textures model-nmf.h5 -o textures\n"
    "      F_tt.exr, H_tt.exr, kernel_cc.exr, labels.exr, albedo.exr and material.json\n"
    "  sss-eval model-nmf.h5 truth.h5 -o errors.exr\n"
    "  export-textures model-nmf.h5 --evaluation errors.exr --half -o textures\n"
    "      the same in half floats, with the relative-error map as error.exr\n";

io::Json channel_stats(const exr::Image& image) {
  io::Json mean = io::Json::array(), max = io::Json::array();
  const std::size_t n = std::size_t(image.width) * image.height;
  for (int c = 0; c < image.channels; ++c) {
    double sum = 0, top = 0;
    for (std::size_t p = 0; p < n; ++p) {
      sum += image.pixels[p * image.channels + c];
      top = std::max(top, double(image.pixels[p * image.channels + c]));
    }
    mean.push_back(sum / double(n));
    max.push_back(top);
  }
  return {{"mean", mean}, {"max", max}};
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("export-textures",
                 "Export a factored model (model-nmf.h5; model-svdga.h5 as its reader lands) as "
                 "EXR textures over the sample grid, the diffuse albedo map and, given an "
                 "evaluation, the relative-error map, with material.json: how a renderer "
                 "evaluates Rd(xi, xo) from them.",
                 kExamples);
  fs::path model_path, evaluation_path;
  bool half = false;
  tool.app().add_option("model", model_path, "Model to export (model-nmf.h5)")->required();
  tool.describe_output("Output folder (created if missing): the textures and material.json");
  tool.option("--evaluation", evaluation_path,
              "errors.exr that sss-eval wrote for this model: exported as error.exr");
  tool.flag("--half", half, "Write the textures as half floats (labels stay float)");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path dir = tool.standard().output;
    const fs::path manifest = dir / "material.json";
    const fs::path params = tool.standard().params_file;
    std::error_code ec;
    if (fs::exists(manifest, ec) && !tool.standard().overwrite)
      throw UsageError("output " + quote(dir.string()) + " already holds exported textures",
                       "pass --overwrite to replace them");
    if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
      throw Error("output " + quote(dir.string()) + " exists and is not a folder",
                  "choose another output path");
    const exr::PixelType type = half ? exr::PixelType::kHalf : exr::PixelType::kFloat;

    // Everything is read and checked before the folder is touched: a bad input leaves it as
    // it was.
    Progress progress = tool.progress();
    textures::TextureSet set = textures::model_textures(model_path);
    const auto model = factor::load_model(model_path);
    const responses::Info& info = model->info();
    textures::Texture albedo{"albedo.exr", "albedo", -1, false,
                             textures::albedo_map(*model, scaled(progress, 0, 0.8))};
    const io::Json albedo_stats = channel_stats(albedo.image);
    set.textures.push_back(std::move(albedo));
    io::Json error_stats;
    if (!evaluation_path.empty()) {
      textures::Texture error{"error.exr", "error", -1, false,
                              textures::evaluation_map(evaluation_path, model_path, info)};
      error_stats = channel_stats(error.image);
      set.textures.push_back(std::move(error));
    }
    set.rd["roles"]["albedo"] =
        "sum over xo on the grid of Rd(xi, xo): RGB over the grid (diffuse albedo)";
    if (!evaluation_path.empty())
      set.rd["roles"]["error"] =
          "relative error of each response against the evaluation's reference: Y over the grid";

    textures::check_pixel_type(set, type);
    io::check_not_input(manifest, {model_path, evaluation_path, params});
    // The textures and material.json are replaced as one folder: a kill at any moment leaves
    // the old set or the new one, never new textures beside the old material.json.
    io::AtomicFolder folder(dir);
    const fs::path stage = folder.stage();
    textures::write_textures(stage, set, type, scaled(progress, 0.8, 1));
    const std::vector<std::string> stale = folder.stale(io::manifest_outputs(manifest, "textures"));

    io::Manifest m = tool.manifest("textures/1");
    m.add_input(model_path);
    if (!evaluation_path.empty()) {
      m.add_input(evaluation_path);
      m.add_input(io::manifest_path(evaluation_path));
    }
    if (!params.empty()) m.add_input(params);
    for (const auto& t : set.textures) {
      const std::size_t c = std::size_t(t.image.channels);
      m.add_output(stage / t.file, {std::size_t(t.image.height), std::size_t(t.image.width), c},
                   t.exact || !half ? "float32" : "half", stage);
    }
    const io::Json description = textures::material_description(info, set, type);
    for (const auto& [k, v] : description.items()) m[k] = v;
    m.stats() = {{"textures", set.textures.size()},
                 {"factored_bytes", model->factored_bytes()},
                 {"albedo", albedo_stats},
                 {"removed", stale.size()}};
    if (!evaluation_path.empty()) m.stats()["relative_error"] = error_stats;
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    folder.carry("material.json");  // restat: kept when equal to the old one up to timing
    m.write(stage / "material.json");
    folder.commit(stale);
    tool.note(std::to_string(set.textures.size()) + " textures and material.json in " +
              dir.string());
  });
}
