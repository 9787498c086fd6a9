// sss-report: the end-of-chain report (report/1): acquisition accuracy and every
// factorisation's size and errors, gathered from the manifests of the tools that measured them.
#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

#include "cli/tool.h"
#include "io/atomic.h"
#include "io/manifest.h"
#include "report/html.h"
#include "report/report.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  sss-report --homography calib/homography.json --psf calib/psf.json \\\n"
    "      --camera-error calib/camera-error.json --responses-error responses-error.json \\\n"
    "      --method nmf model-nmf.h5 eval/nmf.exr eval/nmf-truth.exr \\\n"
    "      --method svd-ga model-svdga.h5 eval/svdga.exr eval/svdga-truth.exr \\\n"
    "      -o report.json --markdown report.md\n"
    "      a virtual-rig run: every figure, against the measurement and against ground truth\n"
    "  sss-report --method nmf model-nmf.h5 eval/nmf.exr --clusters clusters.h5 \\\n"
    "      --responses responses.h5 --white rgb/white.exr -o report.json --html report.html\n"
    "      also the page with the pictures: report.html, its PNGs in report/\n"
    "  sss-report --method nmf model-nmf.h5 eval/nmf.exr -o report.json\n"
    "      a real capture: no truth, so the *_vs_truth fields are null\n";

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("sss-report",
                 "Gather the figures of an acquisition and its factorisations (homography error, "
                 "responses vs truth, per model: size, ratio, relative errors, RMSE, seconds) "
                 "into report.json (report/1), a Markdown page and an HTML page with the pictures.",
                 kExamples);
  reports::ReportInputs in;
  fs::path markdown;
  std::vector<std::vector<std::string>> methods;
  tool.describe_output("The report (report/1, its own manifest)", "report.json");
  tool.option("--homography", in.homography, "homography.json (homography-fit): the estimated mapping");
  tool.option("--psf", in.psf, "psf.json (psf-fit): the estimated blur");
  tool.option("--camera-error", in.camera_error,
              "camera-error.json (rig-sim camera, a virtual rig): the camera model's error vs truth");
  tool.option("--responses-error", in.responses_error,
              "responses-error.json (rig-sim responses-error, a virtual rig): the measured responses vs truth");
  tool.app()
      .add_option("--method", methods,
                  "NAME MODEL EVAL [EVAL_TRUTH]: a factorisation, its sss-eval output against the "
                  "measured responses and, optionally, against ground truth (repeatable)")
      ->expected(3, 4)
      ->type_name("NAME MODEL EVAL [EVAL_TRUTH]");
  tool.option("--markdown", markdown, "Also write the report as Markdown to this file");
  fs::path html;
  reports::HtmlInputs pictures;
  tool.option("--html", html,
              "Also write the report as a page with its pictures: FILE.html, the PNGs in the folder FILE/ "
              "beside it (relit pairs, error maps, albedo, factors, plots)");
  tool.option("--white", pictures.white, "For --html: the white capture (demosaiced EXR) to show");
  tool.option("--clusters", pictures.clusters,
              "For --html: clusters.h5, for the label map and the kernels' fall-off");
  tool.option("--responses", pictures.responses, "For --html: the measured responses.h5, for the measured albedo");

  return tool.run(argc, argv, [&] {
    const auto start = std::chrono::steady_clock::now();
    if (in.homography.empty() && in.responses_error.empty() && methods.empty())
      throw UsageError("nothing to report", "pass --homography, --responses-error or --method");
    for (const auto& m : methods) {
      if (m.size() < 3 || m.size() > 4)
        throw UsageError("--method takes NAME MODEL EVAL [EVAL_TRUTH], got " + std::to_string(m.size()) +
                             " values",
                         "e.g. --method nmf model-nmf.h5 eval/nmf.exr eval/nmf-truth.exr");
      in.methods.push_back({m[0], m[1], m[2], m.size() > 3 ? fs::path(m[3]) : fs::path()});
    }
    std::vector<fs::path> inputs;
    for (const fs::path& p : {in.homography, in.psf, in.camera_error, in.responses_error})
      if (!p.empty()) inputs.push_back(p);
    for (const auto& m : in.methods) {
      inputs.push_back(m.model);
      inputs.push_back(m.evaluation);
      if (!m.evaluation_truth.empty()) inputs.push_back(m.evaluation_truth);
    }
    if (html.empty() && !(pictures.white.empty() && pictures.clusters.empty() && pictures.responses.empty()))
      throw UsageError("--white, --clusters and --responses are pictures for --html", "add --html report.html");
    if (!html.empty() && html.extension() != ".html")
      throw UsageError("--html " + quote(html.string()) + " does not end in .html",
                       "name the page FILE.html (its pictures go to FILE/)");
    for (const fs::path& p : {pictures.white, pictures.clusters, pictures.responses})
      if (!p.empty()) inputs.push_back(p);
    for (const auto& p : inputs)
      if (!fs::exists(p)) throw Error(quote(p.string()) + " does not exist", "run the step that writes it first");
    const fs::path out = tool.standard().output;
    io::check_output(out, tool.standard().overwrite);
    if (!markdown.empty()) io::check_output(markdown, tool.standard().overwrite, {out});
    if (!html.empty()) {
      io::check_output(html, tool.standard().overwrite, {out});
      if (!markdown.empty()) io::check_not_input(html, {markdown});
      const fs::path folder = reports::html_folder(html);
      if (fs::exists(folder) && !tool.standard().overwrite)
        throw UsageError(quote(folder.string()) + " exists", "pass --overwrite to replace it");
    }
    for (const auto& p : inputs) {
      io::check_not_input(out, {p});
      if (!markdown.empty()) io::check_not_input(markdown, {p});
      if (!html.empty()) io::check_not_input(html, {p});
    }

    const io::Json body = reports::build_report(in);
    // The page first: it reads the most (models, pictures), so a bad input stops it before
    // anything is written.
    if (!html.empty()) reports::write_html(html, body, in, pictures, tool.progress());
    if (!markdown.empty()) io::write_file_atomic(markdown, reports::report_markdown(body));
    io::Manifest m = tool.manifest("report/1");
    for (const auto& p : inputs) m.add_input(p);
    if (!markdown.empty()) m.add_output(markdown);
    if (!html.empty()) m.add_output(html);
    for (auto& [k, v] : body.items()) m[k] = v;
    m.stats() = {{"methods", body["methods"].size()}};
    m.timing()["seconds"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    m.write(out);
    tool.note(out.string() + ": " + std::to_string(body["methods"].size()) + " methods");
  });
}
