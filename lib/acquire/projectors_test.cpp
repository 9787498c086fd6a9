#include "acquire/projectors.h"

#include <gtest/gtest.h>

#include <cstdlib>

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

// Only the failure is testable here: a test machine has no display (and the window itself
// needs a person to look at it).
TEST(WindowProjector, WithoutADisplayIsAClearError) {
  ::unsetenv("QT_QPA_PLATFORM");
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

}  // namespace
}  // namespace tl::acquire
