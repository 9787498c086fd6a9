#pragma once
// The end-of-chain report (report/1, docs/formats.md): how good an acquisition and its
// factorisations are, gathered from the manifests the tools wrote, so it never recomputes
// a figure a tool already measured.
//
//   acquisition  the estimated camera model (homography-fit's mapping, psf-fit's blur) and
//                its error against the rig's truth (rig-sim camera), and the measured
//                responses against ground truth (rig-sim responses-error)
//                (extract-responses --truth): what the virtual rig checks; null fields on a
//                real rig, where no truth exists.
//   methods      one entry per factorisation: its size and errors, against the measured
//                responses and against ground truth (two sss-eval runs of the same model).
//
// Every evaluation names, with a content hash, the model it scored; a report refuses an
// evaluation of another version of the model file than the one given, so a stale figure
// cannot slip into it after a re-run.

#include <filesystem>
#include <string>
#include <vector>

#include "io/manifest.h"

namespace tl::reports {

namespace fs = std::filesystem;

// An evaluation is given as sss-eval's map (eval/nmf.exr) or as its manifest (eval/nmf.exr.json):
// the manifest's and the map's paths of either.
fs::path evaluation_manifest(const fs::path& evaluation);
fs::path evaluation_map(const fs::path& evaluation);

struct MethodInput {
  std::string name;           // e.g. "nmf", "svd-ga ID3"
  fs::path model;             // model-*.h5 (its manifest beside it)
  fs::path evaluation;        // sss-eval against the measured responses: its manifest or map
  fs::path evaluation_truth;  // the same against ground truth; empty when there is none
};

struct ReportInputs {
  fs::path homography;  // homography.json; empty: no acquisition figures
  fs::path responses_error;  // responses-error.json (rig-sim responses-error); empty: none
  std::vector<MethodInput> methods;
  fs::path psf{};           // psf.json (psf-fit); empty: no blur figures
  fs::path camera_error{};  // camera-error.json (rig-sim camera, a virtual rig); empty: none
};

// The report's kind-specific fields {"acquisition": ..., "methods": [...]}.
// Throws tl::Error naming the file for a missing or malformed manifest, an evaluation of a
// different model file (hash mismatch), or evaluations of differing grids.
io::Json build_report(const ReportInputs& in);

// The report's figures as text, what report.md and report.html both show under the same
// names: the acquisition's lines, the methods table, svd-ga's search notes, the relighting
// table (no rows when no method was relit).
struct TextTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};
struct ReportText {
  std::vector<std::string> acquisition;
  TextTable methods;
  std::vector<std::string> searches;
  std::string relight_caption;
  TextTable relight;
};
ReportText report_text(const io::Json& report);

// A Markdown page of the same figures (acquisition list, methods table).
std::string report_markdown(const io::Json& report);

}  // namespace tl::reports
