#include "sim/camera_truth.h"

#include <cmath>

#include "geometry/homography.h"
#include "geometry/psf_fit.h"
#include "util/error.h"

namespace tl::sim {

io::Json compare_camera(const RigOptions& rig, const camera::Mapping& mapping,
                        const std::optional<EstimatedBlur>& blur, Rect roi) {
  if (mapping.projector != rig.projector.resolution || mapping.camera != rig.camera.resolution)
    throw Error("the mapping is for a " + to_string(mapping.projector) + " projector and a " +
                    to_string(mapping.camera) + " camera, the rig has " +
                    to_string(rig.projector.resolution) + " and " +
                    to_string(rig.camera.resolution),
                "compare with the rig file the captures were made with");
  if (roi.empty() || !roi.inside(rig.projector.resolution))
    throw Error("the ROI " + to_string(roi) + " is not inside the " +
                    to_string(rig.projector.resolution) + " projector",
                "pass the sample's ROI");
  const camera::Mapping truth = rig.mapping();
  io::Json out;
  // The truth in the estimates' own fields (homography/2, psf/1), so they read side by side.
  io::Json& t = out["truth"];
  geometry::to_json(truth, t);
  geometry::to_json(geometry::PsfModel{rig.camera.psf(), rig.projector.defocus_px}, t);
  const camera::MappingError e = camera::compare_mappings(mapping, truth, roi);
  out["mapping"] = {{"rms_px", e.rms_px},
                    {"max_px", e.max_px},
                    {"points", e.points},
                    {"roi", {roi.x, roi.y, roi.w, roi.h}}};
  if (blur) {
    const cv::Point2d c(roi.x + roi.w / 2.0, roi.y + roi.h / 2.0);
    const double true_scale = std::sqrt(truth.density(c)),
                 est_scale = std::sqrt(mapping.density(c));
    const camera::Psf tp = rig.camera.psf();
    const double tc = camera::system_width(tp, rig.projector.defocus_px, true_scale, 0);
    const double tk = camera::system_width(tp, rig.projector.defocus_px, true_scale, 1);
    const double ec = camera::system_width(blur->psf, blur->defocus_px, est_scale, 0);
    const double ek = camera::system_width(blur->psf, blur->defocus_px, est_scale, 1);
    out["psf"] = {{"width_centre_px", ec},
                  {"width_corner_px", ek},
                  {"truth_centre_px", tc},
                  {"truth_corner_px", tk},
                  {"relative_error_centre", tc > 0 ? (ec - tc) / tc : 0.0},
                  {"relative_error_corner", tk > 0 ? (ek - tk) / tk : 0.0},
                  {"camera_width_centre_px", camera::psf_width(blur->psf, 0)},
                  {"camera_truth_centre_px", camera::psf_width(tp, 0)}};
  }
  return out;
}

}  // namespace tl::sim
