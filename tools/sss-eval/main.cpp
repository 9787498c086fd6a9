// sss-eval: how well a model reproduces reference responses (Peers et al. 2006, Table 1 and
// Figure 7): relative errors (and their squares), RMSE, PSNR, negative values, compression
// ratio, a relative-error map, and the error of the sample it renders under a fixed set of
// projections (render/projections.h).
#include <cctype>
#include <chrono>
#include <optional>
#include <filesystem>
#include <iostream>

#include "cli/tool.h"
#include "factor/evaluate.h"
#include "factor/model.h"
#include "io/atomic.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "render/projections.h"
#include "render/relight.h"
#include "responses/responses.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  sss-eval model-nmf.h5 truth.h5 -o errors.exr --markdown table.md\n"
    "      errors against ground truth; adds (or updates) the row 'model-nmf' of table.md\n"
    "  sss-eval responses.h5 truth.h5 -o errors.exr --name measured --json -\n"
    "      the measurement itself against truth, the row as JSON on stdout\n"
    "  sss-eval model-nmf.h5 responses.h5 -o eval/nmf.exr --relight-dir eval/nmf \\\n"
    "      --projection natural=examples/projections/astronaut.png\n"
    "      also relit under white, stripes, a checkerboard and a photograph; the images of\n"
    "      the reference and the model side by side in eval/nmf/ (EXR and PNG)\n";

// "name=file" of --projection.
std::pair<std::string, fs::path> parse_projection(const std::string& text) {
  const std::size_t eq = text.find('=');
  if (eq == 0 || eq == std::string::npos || eq + 1 == text.size())
    throw UsageError("--projection " + quote(text) + ": expected NAME=FILE", "e.g. --projection natural=photo.png");
  const std::string name = text.substr(0, eq);
  for (char c : name)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '-' && c != '_')
      throw UsageError("--projection " + quote(text) + ": the name may hold letters, digits, - and _ only");
  return {name, text.substr(eq + 1)};
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("sss-eval",
                 "Compare a model (model-nmf.h5, model-svdga.h5 or a responses.h5) with "
                 "reference responses: min/avg/max relative error per response, RMSE, PSNR, "
                 "compression ratio, and the relative-error map as EXR.",
                 kExamples);
  fs::path model_path, reference_path, json_path, markdown_path;
  std::string name;
  tool.app()
      .add_option("model", model_path, "Model to judge (any file load_model opens)")
      ->required();
  tool.app()
      .add_option("reference", reference_path, "Reference responses.h5 (measured or truth)")
      ->required();
  tool.describe_output("Relative-error map (EXR, channel Y, W x H); its manifest goes beside it");
  tool.option("--name", name, "Name of the row (default: the model's file name without .h5)");
  tool.option("--json", json_path, "Write the row as JSON to this file ('-': stdout)");
  tool.option("--markdown", markdown_path,
              "Add the row to this Markdown table (created if missing; a row of the same "
              "name is replaced)");
  std::vector<std::string> projection_texts;
  fs::path relight_dir;
  bool no_relight = false;
  tool.option("--projection", projection_texts,
              "NAME=FILE: relight under this image too (PNG sRGB or EXR linear, resized onto the "
              "sample), besides white, stripes-2, stripes-8 and checker-8; repeatable");
  tool.option("--relight-dir", relight_dir,
              "Write the relit reference and model, <projection>-reference.exr and "
              "<projection>-model.exr with PNG previews on one scale, into this folder");
  tool.flag("--no-relight", no_relight, "Skip the relighting error (the per-response figures only)");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    const fs::path out = tool.standard().output;
    const bool overwrite = tool.standard().overwrite;
    const bool json_stdout = json_path == "-";
    io::check_output(out, overwrite, {model_path, reference_path});
    io::check_output(io::manifest_path(out), true, {model_path, reference_path});
    if (!json_path.empty() && !json_stdout)
      io::check_output(json_path, overwrite, {model_path, reference_path, out});
    if (!markdown_path.empty())
      io::check_not_input(markdown_path, {model_path, reference_path, out, json_path});
    if (name.empty()) name = model_path.stem().string();

    if (no_relight && (!projection_texts.empty() || !relight_dir.empty()))
      throw UsageError("--no-relight with --projection or --relight-dir", "pass one or the other");
    std::vector<std::pair<std::string, fs::path>> images;
    for (const auto& t : projection_texts) images.push_back(parse_projection(t));
    if (!relight_dir.empty() && !fs::is_directory(relight_dir))
      throw Error("the folder " + quote(relight_dir.string()) + " does not exist", "create it first");

    const auto model = factor::load_model(model_path);
    const responses::Reader reference(reference_path);
    const Progress progress = tool.progress();
    const factor::Evaluation e = factor::evaluate(*model, model_path.string(), reference, {},
                                                  no_relight ? progress : scaled(progress, 0, 0.5));
    std::optional<render::RelightEvaluation> relit;
    if (!no_relight) {
      const responses::Info& info = model->info();
      std::vector<render::Projection> projections = render::standard_projections(info);
      for (const auto& [pname, file] : images) {
        for (const auto& p : projections)
          if (p.name == pname) throw UsageError("--projection " + quote(pname) + " is given twice or is a standard one");
        projections.push_back(render::image_projection(pname, file, info));
      }
      const auto reference_model = factor::load_model(reference_path);
      relit = render::evaluate_relighting(*model, *reference_model, projections, {}, scaled(progress, 0.5, 1));
    }

    // Every file, the manifest last, is written to its temporary before any is renamed into
    // place (io::FileGroup): a kill while they are written leaves the old set.
    io::FileGroup outputs;
    exr::Image map(e.width, e.height, 1);
    map.pixels = e.error_map;
    map.attributes["quantity"] = "relative error ||R - R~|| / ||R|| per response";
    exr::write(outputs.add(out), map);

    io::Json row = factor::evaluation_json(e, name, model_path.string(), reference_path.string());
    row["relighting"] = relit ? render::relighting_json(*relit) : io::Json(nullptr);
    std::vector<fs::path> relit_files;
    if (relit && !relight_dir.empty())
      for (const auto& pair : relit->pairs) {
        // One scale for the pair: the reference's 99.5th percentile, so they compare by eye.
        const double white = render::preview_white(pair.reference);
        for (const auto& [suffix, image] : {std::pair{"reference", &pair.reference}, std::pair{"model", &pair.model}}) {
          const fs::path base = relight_dir / (pair.name + "-" + suffix);
          exr::write(outputs.add(base.string() + ".exr"), *image);
          render::write_preview(outputs.add(base.string() + ".png"), *image, white);
          relit_files.push_back(base.string() + ".exr");
          relit_files.push_back(base.string() + ".png");
        }
      }
    if (json_stdout)
      std::cout << row.dump(2) << "\n";
    else if (!json_path.empty())
      io::write_file_atomic(outputs.add(json_path), row.dump(2) + "\n");
    if (!markdown_path.empty()) {
      std::error_code ec;
      const std::string old =
          fs::exists(markdown_path, ec) ? io::read_file(markdown_path) : std::string();
      io::write_file_atomic(outputs.add(markdown_path),
                            factor::upsert_markdown_row(
                                old, markdown_path.string(), name,
                                factor::markdown_row(e, name,
                                                     relit ? std::optional<double>(relit->mean_error) : std::nullopt)));
    }

    io::Manifest m = tool.manifest("evaluation/1");
    m.add_input(model_path);
    m.add_input(reference_path);
    if (!tool.standard().params_file.empty()) m.add_input(tool.standard().params_file);
    m.add_output(outputs, out, {std::size_t(e.height), std::size_t(e.width)}, "float32");
    if (!json_path.empty() && !json_stdout) m.add_output(outputs, json_path);
    if (!markdown_path.empty()) m.add_output(outputs, markdown_path);
    for (const auto& f : relit_files) m.add_output(outputs, f);
    for (const auto& [pname, file] : images) m.add_input(file);
    m["name"] = name;
    m["method"] = e.method;
    m["grid"] = {e.width, e.height};
    m["kernel_size"] = e.kernel_size;
    io::Json stats = row;
    for (const char* k : {"name", "model", "reference", "method", "grid", "kernel_size"})
      stats.erase(k);
    m.stats() = stats;
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.stage(outputs, io::manifest_path(out));
    outputs.commit();
    tool.note(name + ": relative error " + std::to_string(e.relative_min) + " / " +
              std::to_string(e.relative_avg) + " / " + std::to_string(e.relative_max) + ", ratio " +
              factor::ratio_string(e.ratio) +
              (relit ? ", relit " + std::to_string(relit->mean_error) + " (mean of " +
                           std::to_string(relit->pairs.size()) + " projections)"
                     : std::string()));
  });
}
