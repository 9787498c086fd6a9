#include "acquire/projectors.h"

#include <xcb/xcb.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <opencv2/highgui.hpp>

namespace tl::acquire {
namespace {

// Qt's platform plugin named by QT_QPA_PLATFORM ("xcb" when unset on X11 desktops).
bool uses_x11() {
  const char* platform = std::getenv("QT_QPA_PLATFORM");
  return !platform || !*platform || std::string(platform).rfind("xcb", 0) == 0;
}

// Connects and disconnects, with the library Qt's xcb plugin uses, so a missing or refused
// display is a tl::Error here rather than a qFatal() abort inside highgui.
void require_display(const std::string& display) {
  const std::string hint =
      "start the projector's X server, allow this user on it (xhost, XAUTHORITY), or use "
      "NoProjector when another program drives the projector";
  if (display.empty()) throw Error("cannot open display: none given and DISPLAY is not set", hint);
  int screen = 0;
  xcb_connection_t* c = xcb_connect(display.c_str(), &screen);
  const bool ok = xcb_connection_has_error(c) == 0;
  xcb_disconnect(c);
  if (!ok) throw Error("cannot open display " + quote(display), hint);
}

}  // namespace

bool WindowProjectorOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (resolution.w < 1 || resolution.h < 1)
    return fail("the projector resolution must be positive, got " + to_string(resolution));
  if (!(refresh_hz > 0) || !std::isfinite(refresh_hz))
    return fail("the projector refresh rate must be positive");
  if (!(settle_s >= 0) || !std::isfinite(settle_s))
    return fail("the projector settle time must not be negative");
  if (window_name.empty()) return fail("the projector window needs a name");
  return true;
}

WindowProjector::WindowProjector(const WindowProjectorOptions& opt) : opt_(opt) {
  if (std::string why; !opt.IsValid(&why)) throw UsageError("projector: " + why);
  const char* env = std::getenv("DISPLAY");
  const std::string display = !opt.display.empty() ? opt.display : env ? env : "";
  if (uses_x11()) {
    require_display(display);
    // highgui has no display argument: Qt and GTK open the one $DISPLAY names.
    setenv("DISPLAY", display.c_str(), 1);
  }
  try {
    cv::namedWindow(opt_.window_name, cv::WINDOW_NORMAL);
    cv::moveWindow(opt_.window_name, opt_.x, opt_.y);
    cv::setWindowProperty(opt_.window_name, cv::WND_PROP_FULLSCREEN, cv::WINDOW_FULLSCREEN);
  } catch (const cv::Exception& e) {
    throw Error("cannot open display " + quote(display) + ": " + e.what(),
                "check that OpenCV was built with a GUI backend (Qt or GTK)");
  }
  show(cv::Mat::zeros(opt_.resolution.h, opt_.resolution.w, CV_8UC1));
}

WindowProjector::~WindowProjector() {
  try {
    cv::destroyWindow(opt_.window_name);
  } catch (const cv::Exception&) {
    // The window is going away with the process anyway.
  }
}

void WindowProjector::show(const cv::Mat& image) {
  if ((image.type() != CV_8UC1 && image.type() != CV_16UC1) || image.cols != opt_.resolution.w ||
      image.rows != opt_.resolution.h)
    throw Error("cannot project a " + std::to_string(image.cols) + "x" +
                    std::to_string(image.rows) + " image of type " + cv::typeToString(image.type()),
                "patterns must be 8- or 16-bit single-channel images at the projector's " +
                    to_string(opt_.resolution));
  try {
    cv::imshow(opt_.window_name, image);
    // waitKey draws the window and returns early on a key press, hence the loop.
    using Clock = std::chrono::steady_clock;
    const auto until = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                          std::chrono::duration<double>(opt_.settle_s));
    do {
      const auto left =
          std::chrono::duration_cast<std::chrono::milliseconds>(until - Clock::now()).count();
      cv::waitKey(int(std::max<long long>(1, left)));
    } while (Clock::now() < until);
  } catch (const cv::Exception& e) {
    throw Error(std::string("projector window failed: ") + e.what(),
                "check the projector's display connection");
  }
}

NoProjector::NoProjector(double refresh_hz, Size resolution)
    : refresh_hz_(refresh_hz), resolution_(resolution) {
  if (!(refresh_hz > 0) || !std::isfinite(refresh_hz))
    throw UsageError("the projector refresh rate must be positive, got " +
                     std::to_string(refresh_hz));
}

}  // namespace tl::acquire
