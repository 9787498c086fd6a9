#include "report/report.h"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "io/hash.h"
#include "util/error.h"

namespace tl::reports {

fs::path evaluation_manifest(const fs::path& evaluation) {
  return evaluation.extension() == ".json" ? evaluation : io::manifest_path(evaluation);
}

fs::path evaluation_map(const fs::path& evaluation) {
  return evaluation.extension() == ".json" ? evaluation.parent_path() / evaluation.stem() : evaluation;
}

namespace {

// The manifest of a model file: any "model-*" kind.
io::Json model_manifest(const fs::path& model) {
  const fs::path path = io::manifest_path(model);
  if (!fs::exists(path))
    throw Error("model " + quote(model.string()) + " has no manifest " + quote(path.string()),
                "pass a model written by nmf or svd-ga, with its .json beside it");
  const io::Json doc = io::Json::parse(io::read_file(path), nullptr, false);
  const std::string schema =
      doc.is_object() && doc.contains("schema") && doc["schema"].is_string() ? doc["schema"].get<std::string>() : "";
  if (schema.rfind("model-", 0) != 0)
    throw Error(quote(path.string()) + " is not the manifest of a model (schema " +
                    (schema.empty() ? std::string("missing") : quote(schema)) + ")",
                "pass a model-*.h5 file written by nmf or svd-ga");
  return doc;
}

const io::Json& field(const io::Json& doc, const char* key, const fs::path& source) {
  if (!doc.is_object() || !doc.contains(key))
    throw Error(quote(source.string()) + " has no '" + std::string(key) + "' field",
                "re-run the tool that wrote it with this build");
  return doc[key];
}

// The evaluation's stats, after checking it scored this very model file.
io::Json evaluation_stats(const fs::path& eval, const fs::path& model, const std::string& model_hash) {
  const io::Json doc = io::read_manifest(evaluation_manifest(eval), "evaluation");
  const io::Json& inputs = field(doc, "inputs", eval);
  if (!inputs.is_array() || inputs.empty() || !inputs[0].contains("hash"))
    throw Error(quote(eval.string()) + " does not name the model it scored", "re-run sss-eval");
  if (inputs[0]["hash"] != model_hash)
    throw Error("evaluation " + quote(eval.string()) + " scored another version of " +
                    quote(model.string()) + " than the one given",
                "re-run sss-eval on the current model");
  io::Json s = field(doc, "stats", eval);
  s["grid"] = field(doc, "grid", eval);
  s["kernel_size"] = field(doc, "kernel_size", eval);
  s["method"] = field(doc, "method", eval);
  return s;
}

io::Json errors(const io::Json& stats) {
  const io::Json& r = stats.at("relative_error");
  return {{"min", r.at("min")}, {"avg", r.at("avg")}, {"max", r.at("max")}};
}

io::Json method_entry(const MethodInput& in) {
  const io::Json model = model_manifest(in.model);
  const std::string hash = io::hash_file(in.model);
  const io::Json measured = evaluation_stats(in.evaluation, in.model, hash);
  io::Json e;
  e["name"] = in.name;
  e["method"] = measured["method"];
  e["model"] = in.model.string();
  // Terms of the factorisation: nmf's T, svd-ga's K, a truncated SVD's rank.
  e["terms"] = model.contains("terms") ? model["terms"]
               : model.contains("rank") ? model["rank"]
                                        : io::Json(nullptr);
  e["clusters"] = model.contains("clusters") ? model["clusters"] : io::Json(nullptr);
  e["resolution"] = measured["grid"];
  e["kernel_size"] = measured["kernel_size"];
  e["original_bytes"] = measured.at("original_bytes");
  e["factored_bytes"] = measured.at("factored_bytes");
  e["ratio"] = measured.at("ratio");
  e["ratio_text"] = measured.at("ratio_text");
  e["rel_error"] = errors(measured);
  // Squared reading, negatives, relighting: evaluation/1 manifests of older builds lack them.
  const auto optional = [&](const char* key) { return measured.contains(key) ? measured[key] : io::Json(nullptr); };
  e["rel_error_squared"] = optional("relative_error_squared");
  e["rmse"] = measured.at("rmse");
  e["psnr_db"] = measured.at("psnr_db");
  e["negative"] = optional("negative");
  e["relight"] = optional("relighting");
  if (!in.evaluation_truth.empty()) {
    const io::Json truth = evaluation_stats(in.evaluation_truth, in.model, hash);
    if (truth["grid"] != measured["grid"] || truth["kernel_size"] != measured["kernel_size"])
      throw Error(quote(in.evaluation.string()) + " and " + quote(in.evaluation_truth.string()) +
                      " score different grids",
                  "evaluate the model against the responses it was fitted to and their truth");
    e["rel_error_vs_truth"] = errors(truth);
    e["rmse_vs_truth"] = truth.at("rmse");
  } else {
    e["rel_error_vs_truth"] = nullptr;
    e["rmse_vs_truth"] = nullptr;
  }
  const io::Json timing = model.contains("timing") ? model["timing"] : io::Json::object();
  e["seconds"] = timing.contains("seconds") ? timing["seconds"] : io::Json(nullptr);
  // svd-ga: what its transformation's search bought against ID0 (no transformation).
  const io::Json mstats = model.contains("stats") ? model["stats"] : io::Json::object();
  if (mstats.contains("gain_over_id0"))
    e["search"] = {{"transform_id", model.contains("transform_id") ? model["transform_id"] : io::Json(nullptr)},
                   {"generations", mstats.contains("generations") ? mstats["generations"] : io::Json(nullptr)},
                   {"id0_rmse", mstats["id0_rmse"]},
                   {"rmse", mstats.contains("rmse") ? mstats["rmse"] : io::Json(nullptr)},
                   {"gain_over_id0", mstats["gain_over_id0"]},
                   {"search_seconds", timing.contains("search_seconds") ? timing["search_seconds"] : io::Json(nullptr)}};
  else
    e["search"] = nullptr;
  return e;
}

io::Json acquisition(const ReportInputs& in) {
  io::Json a = {{"homography_rms_px", nullptr},
                {"homography_max_px", nullptr},
                {"homography_fit_rms_px", nullptr},
                {"responses_vs_truth", nullptr}};
  io::Json cm = {{"mapping_rms_px", nullptr}, {"mapping_max_px", nullptr}, {"mapping_fit_rms_px", nullptr},
                 {"distortion", nullptr}, {"psf", nullptr}, {"defocus_px", nullptr},
                 {"psf_fit_residual", nullptr}, {"psf_noise_floor", nullptr},
                 {"psf_width_centre_px", nullptr}, {"psf_width_corner_px", nullptr},
                 {"psf_width_error_centre", nullptr}, {"psf_width_error_corner", nullptr}};
  if (!in.homography.empty()) {
    const io::Json h = io::read_manifest(in.homography, "homography", 2);
    const io::Json& stats = field(h, "stats", in.homography);
    a["homography_fit_rms_px"] = field(stats, "rms_px", in.homography);
    cm["mapping_fit_rms_px"] = a["homography_fit_rms_px"];
    if (h.contains("distortion")) cm["distortion"] = h["distortion"];
    // homography/1 files fitted with --truth-rig carried their error in stats.truth.
    if (stats.contains("truth")) {
      a["homography_rms_px"] = stats["truth"].at("rms_px");
      a["homography_max_px"] = stats["truth"].at("max_px");
    }
  }
  if (!in.psf.empty()) {
    const io::Json p = io::read_manifest(in.psf, "psf");
    const io::Json& stats = field(p, "stats", in.psf);
    cm["psf"] = field(p, "psf", in.psf);
    cm["defocus_px"] = field(p, "defocus_px", in.psf);
    cm["psf_fit_residual"] = field(stats, "residual", in.psf);
    cm["psf_noise_floor"] = field(stats, "noise_floor", in.psf);
    cm["psf_width_centre_px"] = field(stats, "width_centre_px", in.psf);
    cm["psf_width_corner_px"] = field(stats, "width_corner_px", in.psf);
  }
  if (!in.camera_error.empty()) {
    const io::Json e = io::read_manifest(in.camera_error, "camera-error");
    const io::Json& mapping = field(e, "mapping", in.camera_error);
    cm["mapping_rms_px"] = field(mapping, "rms_px", in.camera_error);
    cm["mapping_max_px"] = field(mapping, "max_px", in.camera_error);
    a["homography_rms_px"] = cm["mapping_rms_px"];
    a["homography_max_px"] = cm["mapping_max_px"];
    if (e.contains("psf")) {
      cm["psf_width_error_centre"] = e["psf"].at("relative_error_centre");
      cm["psf_width_error_corner"] = e["psf"].at("relative_error_corner");
    }
  }
  a["camera_model"] = cm;
  if (!in.responses_error.empty()) {
    const io::Json r = io::read_manifest(in.responses_error, "responses-error");
    const io::Json& t = field(r, "error", in.responses_error);
    a["responses_vs_truth"] = {{"median", field(t, "median", in.responses_error)},
                               {"p95", field(t, "p95", in.responses_error)},
                               {"mean", field(t, "mean", in.responses_error)},
                               {"points", field(t, "points", in.responses_error)}};
  }
  return a;
}

std::string num(const io::Json& v, const char* format) {
  if (v.is_null()) return "n/a";
  char buf[64];
  std::snprintf(buf, sizeof buf, format, v.get<double>());
  return buf;
}

}  // namespace

io::Json build_report(const ReportInputs& in) {
  io::Json out;
  out["acquisition"] = acquisition(in);
  out["methods"] = io::Json::array();
  for (const auto& m : in.methods) {
    io::Json e;
    try {
      e = method_entry(m);
    } catch (const io::Json::exception& ex) {
      throw Error("the manifests of method " + quote(m.name) + " lack a field: " + ex.what(),
                  "re-run its model and sss-eval with this build");
    }
    if (!out["methods"].empty() && (out["methods"][0]["resolution"] != e["resolution"] ||
                                    out["methods"][0]["kernel_size"] != e["kernel_size"]))
      throw Error("method " + quote(m.name) + " covers another grid than " +
                      quote(out["methods"][0]["name"].get<std::string>()),
                  "report on models of one set of responses");
    out["methods"].push_back(std::move(e));
  }
  return out;
}

ReportText report_text(const io::Json& report) {
  ReportText t;
  const io::Json& a = report.at("acquisition");
  t.acquisition.push_back("mapping (homography + lens) vs the rig's truth: RMS " + num(a["homography_rms_px"], "%.4f") +
                          " px, max " + num(a["homography_max_px"], "%.4f") + " px (fit residual RMS " +
                          num(a["homography_fit_rms_px"], "%.4f") + " px)");
  const io::Json& cm = a.at("camera_model");
  if (cm["distortion"].is_object()) {
    const io::Json& d = cm["distortion"];
    t.acquisition.push_back("lens distortion (estimated): k1 " + num(d["k1"], "%.4f") + ", k2 " + num(d["k2"], "%.4f") +
                            ", p1 " + num(d["p1"], "%.5f") + ", p2 " + num(d["p2"], "%.5f"));
  }
  if (cm["psf"].is_object()) {
    const io::Json& p = cm["psf"];
    t.acquisition.push_back("system blur (estimated): core sigma " + num(p["sigma_px"], "%.3f") + " px (growth " +
                            num(p["growth"], "%.2f") + "), halo " + num(p["halo_weight"], "%.3f") + " at " +
                            num(p["halo_sigma_px"], "%.2f") + " px, projector defocus " +
                            num(cm["defocus_px"], "%.3f") + " px; RMS width " + num(cm["psf_width_centre_px"], "%.3f") +
                            " px centre, " + num(cm["psf_width_corner_px"], "%.3f") + " px corners; fit residual " +
                            num(cm["psf_fit_residual"], "%.4f") + " (noise " + num(cm["psf_noise_floor"], "%.4f") + ")");
    t.acquisition.push_back("system blur width vs the rig's truth: " + num(cm["psf_width_error_centre"], "%+.3f") +
                            " (centre), " + num(cm["psf_width_error_corner"], "%+.3f") + " (corners), relative");
  }
  const io::Json& r = a["responses_vs_truth"];
  std::string line = "measured responses vs ground truth, per-response relative error: ";
  if (r.is_null())
    line += "n/a (no ground truth)";
  else
    line += "median " + num(r["median"], "%.4f") + ", p95 " + num(r["p95"], "%.4f") + ", mean " +
            num(r["mean"], "%.4f") + " over " + std::to_string(r["points"].get<long long>()) + " points";
  t.acquisition.push_back(line);

  t.methods.header = {"name", "terms", "clusters", "grid", "K", "factored / original", "ratio",
                      "rel. error vs measured min / avg / max", "squared avg", "vs truth min / avg / max",
                      "RMSE", "negative", "relight mean", "seconds"};
  const auto triple = [](const io::Json& e) {
    return e.is_null() ? std::string("n/a")
                       : num(e["min"], "%.4f") + " / " + num(e["avg"], "%.4f") + " / " + num(e["max"], "%.4f");
  };
  for (const auto& m : report.at("methods"))
    t.methods.rows.push_back(
        {m["name"].get<std::string>(), m["terms"].is_null() ? "" : m["terms"].dump(),
         m["clusters"].is_null() ? "" : m["clusters"].dump(),
         m["resolution"][0].dump() + "x" + m["resolution"][1].dump(), m["kernel_size"].dump(),
         m["factored_bytes"].dump() + " / " + m["original_bytes"].dump() + " B", m["ratio_text"].get<std::string>(),
         triple(m["rel_error"]),
         m["rel_error_squared"].is_null() ? std::string("n/a") : num(m["rel_error_squared"]["avg"], "%.5f"),
         triple(m["rel_error_vs_truth"]), num(m["rmse"], "%.6f"),
         m["negative"].is_null() ? std::string("n/a") : num(m["negative"]["fraction"], "%.4f"),
         m["relight"].is_null() ? std::string("n/a") : num(m["relight"]["mean"], "%.4f"), num(m["seconds"], "%.1f")});
  for (const auto& m : report.at("methods")) {
    const io::Json& g = m["search"];
    if (g.is_null() || g["transform_id"] == 0) continue;
    t.searches.push_back(m["name"].get<std::string>() + ": the search of transform ID" + g["transform_id"].dump() +
                         " (" + g["generations"].dump() + " generations, " + num(g["search_seconds"], "%.1f") +
                         " s) lowered the RMSE by " + num(100 * g["gain_over_id0"].get<double>(), "%.3g") +
                         "% against ID0's (no transformation: " + num(g["id0_rmse"], "%.6g") + ")");
  }
  // Relighting: each model's sample against the measured one's under the same projection.
  std::vector<std::string> projections;
  for (const auto& m : report.at("methods"))
    if (!m["relight"].is_null())
      for (const auto& p : m["relight"]["projections"])
        if (std::find(projections.begin(), projections.end(), p["name"].get<std::string>()) == projections.end())
          projections.push_back(p["name"].get<std::string>());
  t.relight_caption =
      "Relative L2 error of each model's rendering against the measured responses' rendering under the same "
      "projection (sss-eval)";
  if (!projections.empty()) {
    t.relight.header = {"name"};
    t.relight.header.insert(t.relight.header.end(), projections.begin(), projections.end());
    t.relight.header.push_back("mean");
    for (const auto& m : report.at("methods")) {
      if (m["relight"].is_null()) continue;
      std::vector<std::string> row{m["name"].get<std::string>()};
      for (const auto& name : projections) {
        std::string cell = "n/a";
        for (const auto& p : m["relight"]["projections"])
          if (p["name"] == name) cell = num(p["relative_error"], "%.4f");
        row.push_back(cell);
      }
      row.push_back(num(m["relight"]["mean"], "%.4f"));
      t.relight.rows.push_back(std::move(row));
    }
  }
  return t;
}

namespace {

void markdown_table(std::ostringstream& s, const TextTable& t) {
  s << "|";
  for (const auto& h : t.header) s << " " << h << " |";
  s << "\n|";
  for (std::size_t i = 0; i < t.header.size(); ++i) s << "---|";
  s << "\n";
  for (const auto& row : t.rows) {
    s << "|";
    for (const auto& c : row) s << " " << c << " |";
    s << "\n";
  }
}

}  // namespace

std::string report_markdown(const io::Json& report) {
  const ReportText t = report_text(report);
  std::ostringstream s;
  s << "# translucent report\n\n## Acquisition\n\n";
  for (const auto& line : t.acquisition) s << "- " << line << "\n";
  s << "\n## Factorisations\n\n";
  markdown_table(s, t.methods);
  for (const auto& line : t.searches) s << "\n" << line << "\n";
  if (!t.relight.rows.empty()) {
    s << "\n## Relighting\n\n" << t.relight_caption << ":\n\n";
    markdown_table(s, t.relight);
  }
  return s.str();
}

}  // namespace tl::reports
