#pragma once
// The virtual projector-camera rig: a Camera and a Projector (acquire/device.h) that share one
// simulated scene, so that what the projector shows is what the camera sees.
//
// A frame, for the pattern last shown (docs/rig.md has every formula):
//   light per projector pixel   L = white * v_p(x) * (1/c + (1 - 1/c) * value / white_level)
//   radiance leaving it         white cover: albedo * L;  sample: responses::exitance(L)
//   radiance at camera pixel    E = that radiance integrated over the pixel's response
//                               (sim/optics.h: footprint through H^-1, lens blur), RGB
//   signal                      S = sensitivity * t * gain(x) * v_c(x) * E[cfa(x)]   (DN)
//   value                       clip(round(offset + Poisson(S * e) / e + read * N(0, 1)))
// The scene radiance and the noise-free camera image are cached per shown pattern, since a
// bracket grabs many exposures of one pattern. Noise of frame k, row y comes from
// Rng(seed, k * 65536 + y): the same seed gives the same bytes whatever the thread count.
// Time is a virtual clock: each grab advances it by the exposure plus the readout time.
//
// Use from one thread at a time or many: every call takes the rig's lock.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <mutex>
#include <opencv2/core.hpp>

#include "acquire/device.h"
#include "camera/optics.h"
#include "sim/rig.h"

namespace tl::responses {
class Reader;
}

namespace tl::sim {

class VirtualRig {
 public:
  // Builds the rig's fixed parts (per-pixel gain, vignetting, the optics weights: about 2.5 s
  // and 90 MB for the paper's rig, 0.2 s for the small one). Throws tl::Error when the
  // description is invalid, its camera or projector is not virtual, or its sample scene's
  // responses cannot be read or do not fit the projector and geometry.roi. `optics_cache`: a
  // folder where the optics weights are kept between processes (CameraOptics::cached; empty:
  // built every time).
  VirtualRig(const RigOptions& rig, std::uint64_t seed, const std::filesystem::path& optics_cache = {});
  ~VirtualRig();
  VirtualRig(const VirtualRig&) = delete;
  VirtualRig& operator=(const VirtualRig&) = delete;

  // The description (scene.kind and scene.responses follow set_scene / set_responses; read
  // them through scene() when other threads may switch it).
  const RigOptions& options() const { return opt_; }
  // Projector -> camera (x_cam ~ H x_proj) and its inverse, H(2, 2) = 1.
  const cv::Matx33d& homography() const { return h_; }
  const cv::Matx33d& inverse_homography() const { return h_inv_; }

  // --- Scene (cam-bracket's --scene cover|sample). Switching to the sample opens the rig's
  // scene.responses if not yet open (tl::Error if it is missing or unreadable). ---
  void set_scene(SceneKind kind);
  SceneKind scene() const;
  // Replaces the sample's responses file, opened now (tl::Error as for the constructor, and
  // the old file stays); takes effect for the sample scene.
  void set_responses(const fs::path& path);

  // --- Projector ---
  // `image`: CV_8UC1 (white level 255) or CV_16UC1 (65535) at projector resolution; tl::Error
  // otherwise. Until the first show() the projector shows black.
  void show(const cv::Mat& image);

  // --- Camera ---
  // Rounds to camera.exposure_step_s and clamps to [exposure_min_s, exposure_max_s];
  // tl::Error for a non-finite or non-positive exposure.
  void set_exposure(double seconds);
  double exposure() const;
  acquire::Frame grab();
  double clock() const;  // virtual time, s: start of the next exposure
  std::uint64_t frames_grabbed() const;

  // --- Truth for the shown pattern and current scene (copies; computed on first use) ---
  cv::Mat light() const;            // CV_32FC3 projector res.: light arriving at each pixel
  cv::Mat scene_radiance() const;   // CV_32FC3 projector res.: light leaving each pixel
  cv::Mat camera_radiance() const;  // CV_32FC3 camera res.: radiance on each camera pixel, RGB
  cv::Mat expected_rate() const;    // CV_32FC1 camera res.: noise-free signal, DN per second
                                    // (no black offset): sensitivity * gain * v_c * E[cfa]
  // CV_32FC1: offset + rate * t, clipped to [0, saturation]: the mean frame at exposure t
  // (up to rounding, and noise near the clipping limits).
  cv::Mat expected_dn(double exposure_s) const;
  // CV_32FC1 camera res.: sensitivity * gain * v_c, DN per second per unit radiance: the
  // sensor's part of a flat field (which also holds the projector's white and vignetting).
  cv::Mat sensor_response() const;

  // --- Truth in the units of the acquisition front end (docs/rig.md, "Truth") ---
  // The shown pattern's own light, without the projector's background (the light of the
  // black pattern, white * v_p / contrast, which the black level measures and hdr-merge
  // --black subtracts). Transport and optics are linear, so this is camera_radiance() minus
  // the camera radiance of the black pattern in the same scene, computed on its own so that
  // pixels the pattern does not reach are exactly 0.
  cv::Mat signal_radiance() const;  // CV_32FC3 camera res., RGB
  // CV_32FC1 camera res.: sensor_response * signal_radiance[cfa], DN/s: what hdr-merge with
  // --black (and without --flat) estimates for the shown pattern.
  cv::Mat signal_rate() const;
  // CV_32FC1 camera res.: the rate of the black pattern in the current scene, DN/s (no
  // offset): what black-level's per-pixel mean estimates. The pedestal (what hdr-merge
  // reports as pedestal_dn) is options().camera.black_offset_dn.
  cv::Mat background_rate() const;
  // CV_32FC1 camera res.: the black-subtracted flat, white on the white cover, DN/s:
  // sensitivity * g * v_c * cover_albedo[c] * (1 - 1/contrast) * white[c] * V, whatever the
  // scene and pattern (V: projector_vignetting_seen()).
  cv::Mat flat_rate() const;

  // --- Fixed maps of the rig ---
  cv::Mat pixel_gain() const;            // CV_32FC1 camera res.: g (photo-response non-uniformity)
  cv::Mat camera_vignetting() const;     // CV_32FC1 camera res.: v_c
  cv::Mat projector_vignetting() const;  // CV_32FC1 projector res.: v_p
  // CV_32FC1 camera res.: V = the camera optics applied to v_p, the projector's fall-off as
  // each camera pixel sees it (0 where the projector's image does not reach, partial at its
  // edge).
  cv::Mat projector_vignetting_seen() const;

 private:
  void ensure_scene() const;   // scene_radiance_ for the shown pattern
  void ensure_camera() const;  // camera_radiance_ and rate_
  void open_responses();
  cv::Mat light_locked() const;
  cv::Mat lit_locked() const;      // the pattern's own light, light - white * v_p / contrast
  cv::Mat background_light_locked() const;  // white * v_p / contrast, defocused
  void ensure_signal() const;      // signal_radiance_ and signal_rate_
  void ensure_background() const;  // background_rate_
  void ensure_vp_seen() const;     // vp_seen_
  cv::Mat rate_of(const cv::Mat& camera_radiance) const;  // response * E[cfa]

  RigOptions opt_;
  std::uint64_t seed_;
  cv::Matx33d h_, h_inv_;
  camera::CameraOptics optics_;
  cv::Mat base_light_;  // CV_32FC3 projector res.: white * v_p (full-white light)
  cv::Mat response_;    // CV_32FC1 camera res.: sensitivity * gain * v_c
  cv::Mat channel_;     // CV_8UC1 camera res.: CFA channel of each pixel
  std::unique_ptr<responses::Reader> sample_;
  mutable cv::Mat sample_background_;  // exitance of the background light alone (linearity)
  mutable cv::Mat sample_signal_;      // exitance of the pattern's own light (with scene_radiance_)

  mutable std::mutex mutex_;
  cv::Mat pattern_;  // CV_32FC1 projector res.: value / white_level of the shown image
  double exposure_ = 0;
  double clock_ = 0;
  std::uint64_t frames_ = 0;
  mutable bool scene_valid_ = false, camera_valid_ = false;
  mutable cv::Mat scene_radiance_, camera_radiance_, rate_;
  // Truth caches: the pattern's own light (show() and scene switches invalidate), the black
  // pattern's rate (scene switches invalidate), V (fixed).
  mutable bool signal_valid_ = false, background_valid_ = false;
  mutable cv::Mat signal_radiance_, signal_rate_, background_rate_, vp_seen_;
  cv::Mat gain_, vc_, vp_;
};

// What hdr-merge --black --flat (hdr/flat.h) gives for the shown pattern and scene, per
// channel, noise-free: the signal radiance divided by the projector's vignetting as the camera
// sees it, in the flat's per-colour normalisation,
//   out[c] = M_c * signal_radiance[c] / V
//   M_c    = mean_c(flat_rate) / (cover_albedo[c] * (1 - 1/contrast) * white[c])
// with mean_c the mean of flat_rate over the camera pixels of colour c (all pixels for mono).
// The camera's gain and vignetting cancel in the flat division and do not appear. Pixels
// whose normalised flat flat_rate / mean_c is below `min_relative` (hdr-merge --min-flat)
// are 0, as in hdr-merge. CV_32FC3 camera res., RGB.
cv::Mat flat_fielded_radiance(const VirtualRig& rig, double min_relative = 0.05);

// The devices cam-bracket drives: the Camera and the Projector share `rig` (each keeps it
// alive), through which the caller switches the scene or reads the truth.
struct VirtualDevices {
  std::shared_ptr<VirtualRig> rig;
  std::shared_ptr<acquire::Camera> camera;
  std::shared_ptr<acquire::Projector> projector;
};

// Throws what VirtualRig's constructor throws.
VirtualDevices make_virtual_devices(const RigOptions& rig, std::uint64_t seed,
                                    const std::filesystem::path& optics_cache = {});

}  // namespace tl::sim
