#include "acquire/projectors.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>
#include <xcb/xcb.h>

#include <cstdlib>
#include <memory>
#include <opencv2/core.hpp>
#include <string>
#include <vector>

namespace tl::acquire {
namespace {

TEST(NoProjector, ReportsWhatItIsGivenAndShowsNothing) {
  NoProjector p(60, {800, 600});
  EXPECT_DOUBLE_EQ(p.refresh_hz(), 60);
  EXPECT_EQ(p.resolution(), (Size{800, 600}));
  p.show(cv::Mat(2, 2, CV_8UC1));  // whatever it is given: nothing to draw on
  EXPECT_DOUBLE_EQ(NoProjector().refresh_hz(), 30);
  EXPECT_THROW(NoProjector(0), UsageError);
}

TEST(WindowProjector, WithoutADisplayIsAClearError) {
  WindowProjectorOptions o;
  o.display = ":97";  // no X server there
  try {
    WindowProjector p(o);
    FAIL() << "opened a window on a display that does not exist";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "cannot open display ':97'");
    EXPECT_NE(e.hint().find("NoProjector"), std::string::npos) << e.hint();
  }
  o.display.clear();
  ::unsetenv("DISPLAY");
  try {
    WindowProjector p(o);
    FAIL() << "opened a window without any display";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "cannot open display: none given and DISPLAY is not set");
  }
  o.resolution = {0, 768};
  EXPECT_THROW(WindowProjector{o}, UsageError);
}

// An X server of its own (Xvfb) with the given screens ("640x480x24" each), on the display
// number it picks (-displayfd); stopped at the end of the test.
class Xvfb {
 public:
  explicit Xvfb(const std::vector<std::string>& screens) {
    int fds[2];
    if (pipe(fds) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      close(fds[0]);
      // -noreset: an X server resets when its last client leaves, refusing connections
      // meanwhile; the tests connect one client after another.
      std::vector<std::string> args{"Xvfb", "-displayfd", std::to_string(fds[1]), "-nolisten",
                                    "tcp", "-br", "-noreset"};
      for (std::size_t i = 0; i < screens.size(); ++i)
        args.insert(args.end(), {"-screen", std::to_string(i), screens[i]});
      std::vector<char*> argv;
      for (auto& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      freopen("/dev/null", "w", stderr);
      execvp("Xvfb", argv.data());
      _exit(127);
    }
    close(fds[1]);
    // The display number and a newline, once it is up (two writes: read to the newline, or
    // Xvfb dies writing the second to a closed pipe).
    std::string number;
    char ch = 0;
    while (read(fds[0], &ch, 1) == 1 && ch != '\n') number += ch;
    close(fds[0]);
    if (ch == '\n' && !number.empty()) display_ = ":" + number;
  }
  ~Xvfb() {
    if (pid_ > 0) {
      kill(pid_, SIGTERM);
      waitpid(pid_, nullptr, 0);
    }
  }
  const std::string& display() const { return display_; }  // empty when it did not start

 private:
  pid_t pid_ = -1;
  std::string display_;
};

// The grey levels of a screen's region, from the X server's framebuffer: each pixel's three
// channels must agree (the projector shows grey), else -1 there.
cv::Mat screen_grey(const std::string& display, Rect r) {
  int n = 0;
  xcb_connection_t* c = xcb_connect(display.c_str(), &n);
  auto it = xcb_setup_roots_iterator(xcb_get_setup(c));
  for (int i = 0; i < n; ++i) xcb_screen_next(&it);
  const xcb_screen_t* s = it.data;
  xcb_get_image_reply_t* img = xcb_get_image_reply(
      c,
      xcb_get_image(c, XCB_IMAGE_FORMAT_Z_PIXMAP, s->root, std::int16_t(r.x), std::int16_t(r.y),
                    std::uint16_t(r.w), std::uint16_t(r.h), ~0u),
      nullptr);
  cv::Mat grey(r.h, r.w, CV_32SC1, cv::Scalar(-1));
  if (img) {
    const std::uint8_t* p = xcb_get_image_data(img);
    const int row = xcb_get_image_data_length(img) / r.h;
    for (int y = 0; y < r.h; ++y)
      for (int x = 0; x < r.w; ++x) {
        const std::uint8_t* q = p + y * row + x * 4;  // 24-bit screens: B, G, R, pad
        if (q[0] == q[1] && q[1] == q[2]) grey.at<int>(y, x) = q[0];
      }
    std::free(img);
  }
  xcb_disconnect(c);
  return grey;
}

TEST(WindowProjector, PutsEachPatternPixelOnOneScreenPixelAtItsPosition) {
  Xvfb x({"320x240x24", "400x300x24"});
  if (x.display().empty()) GTEST_SKIP() << "Xvfb did not start (scripts/install-deps.sh installs it)";
  WindowProjectorOptions o;
  o.display = x.display() + ".1";  // the projector's screen, not the operator's
  o.resolution = {64, 48};
  o.x = 300;
  o.y = 200;
  o.settle_s = 0;
  WindowProjector p(o);
  const Rect at{300, 200, 64, 48};
  EXPECT_EQ(cv::countNonZero(screen_grey(o.display, at)), 0) << "shows black when it opens";

  cv::Mat pattern(48, 64, CV_8UC1);
  cv::randu(pattern, 0, 256);
  p.show(pattern);
  cv::Mat shown = screen_grey(o.display, at), want;
  pattern.convertTo(want, CV_32SC1);
  EXPECT_EQ(cv::countNonZero(shown != want), 0);
  // Nothing else on either screen: the window is exactly the pattern, where it was put.
  const cv::Mat whole = screen_grey(o.display, {0, 0, 400, 300});
  EXPECT_EQ(cv::countNonZero(whole), cv::countNonZero(want));
  EXPECT_EQ(cv::countNonZero(screen_grey(x.display() + ".0", {0, 0, 320, 240})), 0);

  // 16-bit patterns: the nearest of the display's 256 levels.
  cv::Mat deep(48, 64, CV_16UC1);
  for (int y = 0; y < 48; ++y)
    for (int xx = 0; xx < 64; ++xx) deep.at<std::uint16_t>(y, xx) = std::uint16_t((y * 64 + xx) * 21);
  p.show(deep);
  shown = screen_grey(o.display, at);
  for (int y = 0; y < 48; ++y)
    for (int xx = 0; xx < 64; ++xx)
      ASSERT_EQ(shown.at<int>(y, xx), int(std::lround(deep.at<std::uint16_t>(y, xx) / 257.0)))
          << "at " << xx << ", " << y;
  EXPECT_THROW(p.show(cv::Mat(48, 64, CV_8UC3)), Error);
}

TEST(WindowProjector, RefusesAWindowOffTheScreenAndAScreenWithoutTrueColour) {
  Xvfb x({"320x240x24", "320x240x16"});
  if (x.display().empty()) GTEST_SKIP() << "Xvfb did not start (scripts/install-deps.sh installs it)";
  WindowProjectorOptions o;
  o.display = x.display();
  o.resolution = {64, 48};
  o.x = 300;
  try {
    WindowProjector p(o);
    FAIL() << "opened a window that hangs off the screen";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), "the projector's 64x48 window at 300, 0 does not fit on "
                                     "display '" + x.display() + "''s 320x240 screen");
  }
  o.x = 0;
  o.display = x.display() + ".1";
  try {
    WindowProjector p(o);
    FAIL() << "opened a window on a 16-bit screen";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("is 16-bit, not 24-bit true colour"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace tl::acquire
