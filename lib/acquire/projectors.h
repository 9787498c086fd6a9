#pragma once
// Projectors for real captures.
//
// WindowProjector draws each pattern on the X display the projector is attached to (a
// projector is a monitor to the desktop), one pattern pixel on one projector pixel, in a
// window of exactly the projector's resolution placed where its monitor sits. NoProjector is for
// rigs where something else puts the patterns on the projector (a second machine, a
// projector with its own player): show() does nothing, and only the refresh rate it is
// given matters, since exposures are timed by it.

#include <memory>
#include <opencv2/core.hpp>
#include <string>

#include "acquire/device.h"
#include "util/types.h"

namespace tl::acquire {

struct WindowProjectorOptions {
  // X display and screen of the projector, e.g. ":0" or ":0.1"; empty: $DISPLAY.
  std::string display;
  Size resolution{1024, 768};  // the projector's native mode
  double refresh_hz = 60;
  // Where the projector's monitor sits on the screen (its top-left pixel), so the window
  // fills that monitor and not the operator's. The window must fit on the screen.
  int x = 0, y = 0;
  // Time show() waits after drawing, so the projector is displaying the new image (a few
  // refresh periods plus the projector's own processing delay).
  double settle_s = 0.1;
  std::string window_name = "translucent projector";

  // False with a message saying what is wrong and what to do.
  bool IsValid(std::string* error) const;
};

class WindowProjector : public Projector {
 public:
  // Opens the window and shows black. Throws tl::Error "cannot open display ..." when there
  // is no display to open, when the window does not fit on the screen or the screen is not
  // 24-bit colour; tl::UsageError for invalid options.
  explicit WindowProjector(const WindowProjectorOptions& opt);
  ~WindowProjector() override;
  WindowProjector(const WindowProjector&) = delete;
  WindowProjector& operator=(const WindowProjector&) = delete;

  Size resolution() const override { return opt_.resolution; }
  double refresh_hz() const override { return opt_.refresh_hz; }
  // Draws `image` and returns once the X server has it on screen plus settle_s. A 16-bit
  // pattern is rounded to the display's 8 bits. Throws tl::Error for an image that is not
  // CV_8UC1/CV_16UC1 at the projector resolution, or when the display is lost.
  void show(const cv::Mat& image) override;

 private:
  struct Impl;
  WindowProjectorOptions opt_;
  std::unique_ptr<Impl> impl_;
};

class NoProjector : public Projector {
 public:
  // Throws tl::UsageError for a refresh rate that is not positive.
  explicit NoProjector(double refresh_hz = 30, Size resolution = {});

  Size resolution() const override { return resolution_; }
  double refresh_hz() const override { return refresh_hz_; }
  void show(const cv::Mat&) override {}

 private:
  double refresh_hz_;
  Size resolution_;
};

}  // namespace tl::acquire
