// sss-eval: how well a model reproduces reference responses (Peers et al. 2006, Table 1 and
// Figure 7): relative errors, RMSE, PSNR, compression ratio and a relative-error map.
#include <chrono>
#include <filesystem>
#include <iostream>

#include "cli/tool.h"
#include "factor/evaluate.h"
#include "factor/model.h"
#include "io/atomic.h"
#include "io/exr.h"
#include "io/manifest.h"
#include "responses/responses.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  sss-eval model-nmf.h5 truth.h5 -o errors.exr --markdown table.md\n"
    "      errors against ground truth; adds (or updates) the row 'model-nmf' of table.md\n"
    "  sss-eval responses.h5 truth.h5 -o errors.exr --name measured --json -\n"
    "      the measurement itself against truth, the row as JSON on stdout\n";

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

    const auto model = factor::load_model(model_path);
    const responses::Reader reference(reference_path);
    const factor::Evaluation e =
        factor::evaluate(*model, model_path.string(), reference, {}, tool.progress());

    exr::Image map(e.width, e.height, 1);
    map.pixels = e.error_map;
    map.attributes["quantity"] = "relative error ||R - R~|| / ||R|| per response";
    exr::write(out, map);

    const io::Json row =
        factor::evaluation_json(e, name, model_path.string(), reference_path.string());
    if (json_stdout)
      std::cout << row.dump(2) << "\n";
    else if (!json_path.empty())
      io::write_file_atomic(json_path, row.dump(2) + "\n");
    if (!markdown_path.empty()) {
      std::error_code ec;
      const std::string old =
          fs::exists(markdown_path, ec) ? io::read_file(markdown_path) : std::string();
      io::write_file_atomic(markdown_path,
                            factor::upsert_markdown_row(old, markdown_path.string(), name,
                                                        factor::markdown_row(e, name)));
    }

    io::Manifest m = tool.manifest("evaluation/1");
    m.add_input(model_path);
    m.add_input(reference_path);
    if (!tool.standard().params_file.empty()) m.add_input(tool.standard().params_file);
    m.add_output(out, {std::size_t(e.height), std::size_t(e.width)}, "float32");
    if (!json_path.empty() && !json_stdout) m.add_output(json_path);
    if (!markdown_path.empty()) m.add_output(markdown_path);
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
    m.write(io::manifest_path(out));
    tool.note(name + ": relative error " + std::to_string(e.relative_min) + " / " +
              std::to_string(e.relative_avg) + " / " + std::to_string(e.relative_max) + ", ratio " +
              factor::ratio_string(e.ratio));
  });
}
