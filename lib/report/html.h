#pragma once
// report.html: the report's figures as a page a person looks at, beside report.json.
//
// The page is self-contained: plain HTML and CSS (no script, nothing fetched), its pictures
// PNG files in a folder named after it (report.html -> report/). What it shows:
//   acquisition  the camera model's figures, the white capture, the measured albedo and the
//                cluster label map over it;
//   per model    its rendering beside the measured one's under each of sss-eval's projections
//                (the PNG previews sss-eval wrote, one scale per pair), its per-point relative
//                error map (viridis, one scale for every model, with a scale bar), its albedo
//                (on the measured albedo's scale) and its factors (Peers: the first terms of
//                F and H; Kurt: f_j and v_j; knmf also V_t);
//   plots        the radial fall-off of each cluster kernel (log), the fits' convergence (nmf,
//                knmf), each model's error against its compression ratio;
//   numbers      the tables of report.md, under the same names (report_text()).

#include <filesystem>

#include "io/manifest.h"
#include "report/report.h"
#include "util/progress.h"

namespace tl::reports {

namespace fs = std::filesystem;

struct HtmlInputs {
  fs::path white;      // the white capture (demosaiced RGB EXR, camera view); empty: none
  fs::path clusters;   // clusters.h5: label map and kernels; empty: none
  fs::path responses;  // responses.h5: the measured albedo; empty: none
};

// The folder of the page's pictures: report.html -> report/.
fs::path html_folder(const fs::path& html);

// Writes the pictures into html_folder(html) (replaced as one folder: io::AtomicFolder), then
// the page (atomic). `report` is build_report(in)'s output. Throws tl::Error naming the file
// for an unreadable input (the model files, evaluations and relit previews the report names;
// the white capture, clusters, responses).
void write_html(const fs::path& html, const io::Json& report, const ReportInputs& in,
                const HtmlInputs& extra, const Progress& progress = {});

}  // namespace tl::reports
