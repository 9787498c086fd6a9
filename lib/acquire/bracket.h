#pragma once
// One exposure bracket of one projector pattern (Peers et al. 2006, section 4).
//
// Every exposure is a whole multiple of the projector's refresh period, so each frame
// integrates whole projector frames and shows no flicker bands or frame-to-frame ripple. The
// default bracket at 30 Hz is 1, 2, 4, 8, 16, 32 and 60 periods (1/30 s ... 2 s).
//
// capture_bracket() shows the pattern, waits for it to settle, then sets each exposure and
// grabs one frame. A frame that arrives incomplete is captured again (never stored) up to
// `max_retries` times; past that the whole bracket fails, so the caller writes nothing.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "acquire/device.h"
#include "acquire/raw.h"
#include "util/progress.h"

namespace tl::acquire {

struct BracketOptions {
  // Projector refresh rate (Hz) whose period the exposures are multiples of; 0: the
  // projector's refresh_hz(). It must divide the projector's rate evenly (30 Hz multiples are
  // fine on a 60 Hz projector).
  double refresh_hz = 0;
  // Range of a planned bracket, seconds. Rounded to whole periods: shortest up (0: one
  // period), longest down.
  double shortest_s = 0;
  double longest_s = 2.0;
  // 0: doubling from the shortest (1, 2, 4, ... periods), the last clamped to the longest.
  // N > 0: N exposures spaced evenly in log between shortest and longest, rounded to periods.
  int count = 0;
  // An explicit list in capture order, overriding the plan; each must be a whole multiple of
  // the period (within 1/1000 of a period), else an error.
  std::vector<double> exposures_s;
  // Wait between showing the pattern and the first exposure (projector and sample settle).
  double settle_s = 0.1;
  // Captures of one frame that may arrive incomplete before the bracket fails.
  int max_retries = 5;
  // Largest relative difference allowed between a requested exposure and the one the camera
  // reports using (cameras round to their line time).
  double exposure_tolerance = 0.01;

  // False with a message saying what is wrong and what to do.
  bool IsValid(std::string* error) const;
};

// The exposures of a bracket, seconds, in capture order, for a projector refreshing at
// `refresh_hz` (used when opt.refresh_hz is 0). Throws tl::UsageError for invalid options,
// an exposure that is not a whole multiple of the period, or an empty plan.
std::vector<double> plan_exposures(const BracketOptions& opt, double refresh_hz);

// The exposure plan from the white: the longest exposure of a pattern's bracket from the
// white pattern's capture and the share of the ROI the pattern lights (lit_fraction()).
//
// By linearity, a pattern lighting a share f of the ROI gives the sample's pixels under the
// ROI a mean rate of f times the white's rate there. The plan ends the bracket where that
// mean reaches `fill` of the full scale: brighter pixels (the lit points and their
// neighbourhood) are measured by the shorter exposures, dimmer ones (the tails) get the
// longest exposure that still leaves most of the image unsaturated, and a longer one would
// only add saturated samples and capture time. A pattern lighting more of the ROI (a
// multiplexed one) gets a shorter bracket. The white's rate is taken on the cover (calibration):
// a sample scatters back no more than the white cover, so the plan errs towards shorter.
struct ExposurePlan {
  double white_rate = 0;    // DN/s: the median of the white's lit pixels (white_reference_rate)
  double lit_fraction = 0;  // of the ROI
  double full_scale = 0;    // DN: 2^bit_depth - 1
  double longest_s = 0;     // fill * full_scale / (lit_fraction * white_rate), within the bounds
  bool capped = false;      // the plan asked for more than `longest_cap_s`
};

// The white's typical lit pixel, DN/s: the median of the finite pixels above half the 99.5th
// percentile (the projector's whole footprint, without hot pixels or the unlit border; where
// vignetting dims the ROI's part of it, the plan errs towards longer). Throws tl::Error naming
// `source` when no pixel is positive.
double white_reference_rate(const std::vector<float>& white_rate, const std::string& source);

// The plan for `lit_fraction` (0, 1] with a white of `white_rate` DN/s on a `bit_depth`-bit
// sensor, `fill` in (0, 1]: at least one period (of `opt`'s or the projector's refresh rate)
// beyond the bracket's shortest exposure as plan_exposures() rounds it, so that the bracket
// has two exposures to fit a slope to, and at most opt.longest_s (unless that is shorter). Throws tl::UsageError for a fill out of range or invalid options, tl::Error
// for a white rate, lit fraction or bit depth out of range.
ExposurePlan plan_longest(double white_rate, double lit_fraction, int bit_depth, double fill,
                          const BracketOptions& opt, double refresh_hz);

// Captures the bracket of `pattern` (shown on `projector` as is; `pattern_id` is recorded).
// [in]  camera: configured (pixel format, ROI); its exposure is changed.
// [out] RawBracket with one whole frame per planned exposure, in plan order; `retries` counts
//       the frames captured again because they arrived incomplete.
// Throws tl::UsageError for invalid options, tl::Error when a frame stays incomplete past
// opt.max_retries, when the camera cannot be set to an exposure (or reports one too far from
// it), or for any camera or projector fault that retrying will not mend; tl::Cancelled when
// `progress` asks to stop. Progress is reported after every frame.
RawBracket capture_bracket(Camera& camera, Projector& projector, const cv::Mat& pattern,
                           const std::string& pattern_id, const BracketOptions& opt,
                           const Progress& progress = {});

// How long the rig spent on a captured bracket, seconds, as the camera's clock tells it: the
// settle wait, then from the start of the first exposure to the end of the last one's readout.
// The readout of the last frame is not timed by any timestamp; it is taken as the mean gap
// between one frame's end of exposure and the next one's start. One frame: settle + exposure.
double bracket_seconds(const RawBracket& b, double settle_s);

}  // namespace tl::acquire
