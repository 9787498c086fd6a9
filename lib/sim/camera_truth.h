#pragma once
// How far an estimated camera model (homography-fit's mapping, psf-fit's blur) is from the
// virtual rig's truth: the comparison step of a virtual-rig recipe (rig-sim camera), never
// read by a measurement tool.

#include <optional>

#include "camera/lens.h"
#include "camera/psf.h"
#include "io/manifest.h"
#include "sim/rig.h"

namespace tl::sim {

struct EstimatedBlur {
  camera::Psf psf;
  double defocus_px = 0;
};

// The truth of `rig` beside the estimate, as the kind-specific fields of camera-error/1
// (docs/formats.md): "truth" (the rig's mapping and blur in homography/2's and psf/1's
// fields: projector, camera, homography, inverse, distortion, psf, defocus_px), "mapping"
// {rms_px, max_px, points} over `roi` (projector pixels), and with a blur "psf"
// {width_centre_px, width_corner_px, truth_centre_px, truth_corner_px, relative_error_centre,
// relative_error_corner}: the system's RMS widths (camera/psf.h: system_width).
io::Json compare_camera(const RigOptions& rig, const camera::Mapping& mapping,
                        const std::optional<EstimatedBlur>& blur, Rect roi);

}  // namespace tl::sim
