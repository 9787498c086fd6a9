#include "acquire/bracket.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "util/error.h"

namespace tl::acquire {
namespace {

// A camera whose grabs fail on cue: grab number k (0-based, counting every call) throws
// IncompleteFrame when k is in `incomplete`. It rounds exposures to whole microseconds, as
// the Aravis fake camera does.
class ScriptedCamera : public Camera {
 public:
  std::set<int> incomplete;
  std::vector<double> exposures_set;
  int grabs = 0;
  double rounding_error_s = 0;  // added to every exposure it reports

  std::string model() const override { return "Scripted"; }
  std::string serial() const override { return "S1"; }
  camera::Cfa cfa() const override { return camera::Cfa::kGBRG; }
  int bit_depth() const override { return 12; }
  Size resolution() const override { return {6, 4}; }
  void set_exposure(double s) override {
    exposures_set.push_back(s);
    exposure_ = std::round(s * 1e6) * 1e-6 + rounding_error_s;
  }
  double exposure() const override { return exposure_; }
  Frame grab() override {
    const int k = grabs++;
    if (incomplete.count(k)) throw IncompleteFrame("MISSING_PACKETS in grab " + std::to_string(k));
    Frame f;
    f.width = 6;
    f.height = 4;
    f.pixels.assign(24, std::uint16_t(k));
    f.exposure_s = exposure_;
    f.timestamp_s = k;
    f.frame_id = std::uint64_t(k);
    return f;
  }

 private:
  double exposure_ = 0.01;
};

class RecordingProjector : public Projector {
 public:
  explicit RecordingProjector(double hz) : hz_(hz) {}
  Size resolution() const override { return {8, 8}; }
  double refresh_hz() const override { return hz_; }
  void show(const cv::Mat& image) override { shown.push_back(image.clone()); }
  std::vector<cv::Mat> shown;

 private:
  double hz_;
};

BracketOptions fast() {
  BracketOptions o;
  o.settle_s = 0;
  return o;
}

std::vector<long> periods(const std::vector<double>& exposures, double hz) {
  std::vector<long> out;
  for (double e : exposures) out.push_back(std::lround(e * hz));
  return out;
}

TEST(PlanExposures, DefaultDoublesFromOnePeriodToTwoSeconds) {
  const std::vector<double> e = plan_exposures(fast(), 30);
  EXPECT_EQ(periods(e, 30), (std::vector<long>{1, 2, 4, 8, 16, 32, 60}));
  EXPECT_DOUBLE_EQ(e.front(), 1.0 / 30);
  EXPECT_DOUBLE_EQ(e.back(), 2.0);
}

TEST(PlanExposures, FollowsTheRefreshRate) {
  EXPECT_EQ(periods(plan_exposures(fast(), 60), 60),
            (std::vector<long>{1, 2, 4, 8, 16, 32, 64, 120}));
  BracketOptions o = fast();
  o.refresh_hz = 24;  // the option wins over the projector's rate
  EXPECT_EQ(periods(plan_exposures(o, 60), 24), (std::vector<long>{1, 2, 4, 8, 16, 32, 48}));
}

TEST(PlanExposures, RoundsTheRangeToWholePeriods) {
  BracketOptions o = fast();
  o.shortest_s = 0.05;  // 1.5 periods: up to 2
  o.longest_s = 0.5;    // 15 periods exactly
  EXPECT_EQ(periods(plan_exposures(o, 30), 30), (std::vector<long>{2, 4, 8, 15}));
  o.longest_s = 2.0;
  EXPECT_EQ(periods(plan_exposures(o, 59.94), 59.94).back(), 119);  // 119.88 periods: down
}

TEST(PlanExposures, CountSpacesEvenlyInLog) {
  BracketOptions o = fast();
  o.count = 3;
  o.longest_s = 64.0 / 30;
  EXPECT_EQ(periods(plan_exposures(o, 30), 30), (std::vector<long>{1, 8, 64}));
  o.count = 1;
  EXPECT_EQ(periods(plan_exposures(o, 30), 30), (std::vector<long>{1}));
  o.count = 10;
  o.longest_s = 4.0 / 30;  // 10 distinct whole periods do not fit in 1..4
  EXPECT_THROW(plan_exposures(o, 30), UsageError);
}

TEST(PlanExposures, ExplicitListMustBeWholeMultiples) {
  BracketOptions o = fast();
  o.exposures_s = {2.0, 1.0 / 30, 0.1};
  EXPECT_EQ(periods(plan_exposures(o, 30), 30), (std::vector<long>{60, 1, 3}));
  o.exposures_s = {0.05};
  try {
    plan_exposures(o, 30);
    FAIL() << "0.05 s is 1.5 periods at 30 Hz";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("0.05 s is not a whole multiple"), std::string::npos)
        << e.what();
    EXPECT_NE(e.hint().find("0.0333333 s or 0.0666667 s"), std::string::npos) << e.hint();
  }
}

TEST(PlanExposures, RejectsBadOptions) {
  BracketOptions o = fast();
  o.longest_s = 0.01;  // shorter than one period
  EXPECT_THROW(plan_exposures(o, 30), UsageError);
  o = fast();
  o.max_retries = -1;
  EXPECT_THROW(plan_exposures(o, 30), UsageError);
  o = fast();
  EXPECT_THROW(plan_exposures(o, 0), UsageError);  // no rate from anywhere
  o.shortest_s = 3;
  std::string why;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_NE(why.find("longer than the longest"), std::string::npos) << why;
}

TEST(ExposurePlan, WhiteRateIsTheMedianOfTheLitFootprint) {
  // 600 lit pixels around 1000 DN/s, 400 unlit, a hot pixel and a NaN.
  std::vector<float> w;
  for (int i = 0; i < 600; ++i) w.push_back(900.0f + i / 3.0f);
  for (int i = 0; i < 400; ++i) w.push_back(i % 2 ? 2.0f : -1.0f);
  w.push_back(1e6f);
  w.push_back(std::nanf(""));
  EXPECT_NEAR(white_reference_rate(w, "w"), 1000.0, 1.0);
  EXPECT_THROW(white_reference_rate(std::vector<float>(10, 0.0f), "w"), Error);
}

TEST(ExposurePlan, MeanPixelOfThePatternReachesTheFill) {
  BracketOptions b;  // one period (1/30 s) to 2 s
  // 10 bits, a 16000 DN/s white, one pixel in 225 lit: the mean pixel gives 71 DN/s, and half
  // of 1023 DN takes 7.2 s, past the 2 s cap.
  ExposurePlan p = plan_longest(16000, 1.0 / 225, 10, 0.5, b, 30);
  EXPECT_EQ(p.full_scale, 1023);
  EXPECT_TRUE(p.capped);
  EXPECT_EQ(p.longest_s, 2.0);
  // Eight offsets of 225 lit (a code of 15): 0.9 s.
  p = plan_longest(16000, 8.0 / 225, 10, 0.5, b, 30);
  EXPECT_FALSE(p.capped);
  EXPECT_NEAR(p.longest_s, 0.5 * 1023 / (8.0 / 225 * 16000), 1e-12);
  EXPECT_NEAR(p.lit_fraction * p.white_rate * p.longest_s, 0.5 * p.full_scale, 1e-9);
  // Twice the light, half the exposure.
  EXPECT_NEAR(plan_longest(32000, 8.0 / 225, 10, 0.5, b, 30).longest_s, p.longest_s / 2, 1e-12);
  EXPECT_EQ(plan_longest(65535, 8.0 / 225, 16, 0.5, b, 30).full_scale, 65535);
  // Never below a period beyond the shortest exposure as the bracket rounds it (one period,
  // or 0.05 s rounded up to two), so that the bracket has two exposures for the slope.
  EXPECT_DOUBLE_EQ(plan_longest(16000, 1.0, 10, 0.5, b, 30).longest_s, 2.0 / 30);
  b.shortest_s = 0.05;
  p = plan_longest(16000, 1.0, 10, 0.5, b, 30);
  EXPECT_DOUBLE_EQ(p.longest_s, 3.0 / 30);
  b.longest_s = p.longest_s;
  EXPECT_EQ(plan_exposures(b, 30), (std::vector<double>{2.0 / 30, 3.0 / 30}));
}

TEST(ExposurePlan, RefusesWhatCannotBePlanned) {
  const BracketOptions b;
  EXPECT_THROW(plan_longest(16000, 0.1, 10, 0, b, 30), UsageError);
  EXPECT_THROW(plan_longest(16000, 0.1, 10, 1.5, b, 30), UsageError);
  EXPECT_THROW(plan_longest(16000, 0.1, 10, std::nan(""), b, 30), UsageError);
  EXPECT_THROW(plan_longest(16000, 0.1, 10, 0.5, b, 0), UsageError);  // no refresh rate
  EXPECT_THROW(plan_longest(16000, 0, 10, 0.5, b, 30), Error);
  EXPECT_THROW(plan_longest(std::nan(""), 0.1, 10, 0.5, b, 30), Error);
  EXPECT_THROW(plan_longest(16000, 0.1, 17, 0.5, b, 30), Error);
}

TEST(CaptureBracket, ShowsThePatternThenGrabsOneFramePerExposure) {
  ScriptedCamera cam;
  RecordingProjector proj(30);
  const cv::Mat pattern(8, 8, CV_8UC1, cv::Scalar(255));
  std::vector<double> fractions;
  const RawBracket b =
      capture_bracket(cam, proj, pattern, "grid-01-02", fast(), [&](double f, std::string_view) {
        fractions.push_back(f);
        return true;
      });
  ASSERT_EQ(proj.shown.size(), 1u);
  EXPECT_EQ(cv::countNonZero(proj.shown[0] != pattern), 0);
  EXPECT_EQ(periods(cam.exposures_set, 30), (std::vector<long>{1, 2, 4, 8, 16, 32, 60}));
  ASSERT_EQ(b.frames.size(), 7u);
  for (std::size_t i = 0; i < b.frames.size(); ++i)
    EXPECT_NEAR(b.frames[i].exposure_s, cam.exposures_set[i], 1e-6);
  EXPECT_EQ(b.retries, 0);
  EXPECT_EQ(b.cfa, camera::Cfa::kGBRG);
  EXPECT_EQ(b.bit_depth, 12);
  EXPECT_EQ(b.camera_model, "Scripted");
  EXPECT_EQ(b.camera_serial, "S1");
  EXPECT_EQ(b.pattern, "grid-01-02");
  ASSERT_EQ(fractions.size(), 7u);
  EXPECT_DOUBLE_EQ(fractions.back(), 1.0);
  std::string why;
  EXPECT_TRUE(b.IsValid(&why)) << why;
}

TEST(BracketSeconds, SettleExposuresAndReadoutsFromTheTimestamps) {
  RawBracket b;
  // Three exposures with 0.05 s of readout after each, starting at t = 10 s on the camera clock.
  double t = 10;
  for (double e : {0.1, 0.2, 0.4}) {
    Frame f;
    f.exposure_s = e;
    f.timestamp_s = t;
    t += e + 0.05;
    b.frames.push_back(f);
  }
  EXPECT_NEAR(bracket_seconds(b, 0.25), 0.25 + 0.7 + 3 * 0.05, 1e-12);
  b.frames.resize(1);
  EXPECT_NEAR(bracket_seconds(b, 0.25), 0.35, 1e-12);
}

TEST(CaptureBracket, RetriesIncompleteFramesAndNeverStoresThem) {
  ScriptedCamera cam;
  cam.incomplete = {0, 3, 4, 5, 9};  // frame 0 once, frame 2 three times, frame 5 once
  RecordingProjector proj(30);
  const RawBracket b = capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "white", fast());
  EXPECT_EQ(b.retries, 5);
  EXPECT_EQ(cam.grabs, 12);
  ASSERT_EQ(b.frames.size(), 7u);
  for (const Frame& f : b.frames) EXPECT_EQ(cam.incomplete.count(int(f.frame_id)), 0u);
  // Retries repeat the same exposure: one set_exposure per planned frame.
  EXPECT_EQ(cam.exposures_set.size(), 7u);
}

TEST(CaptureBracket, GivesUpPastTheRetryLimit) {
  ScriptedCamera cam;
  cam.incomplete = {0, 1, 2, 3};  // frame 0 fails four times: beyond 3 retries
  RecordingProjector proj(30);
  BracketOptions o = fast();
  o.max_retries = 3;
  try {
    capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "black", o);
    FAIL() << "expected the bracket to fail";
  } catch (const IncompleteFrame& e) {
    FAIL() << "the limit must end in a plain tl::Error, not a retryable one: " << e.what();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("frame at exposure 0.0333333 s arrived incomplete 4 "
                                         "times (last: MISSING_PACKETS in grab 3)"),
              std::string::npos)
        << e.what();
    EXPECT_EQ(e.hint(), "check the network/cable or raise --retries");
  }
  EXPECT_EQ(cam.grabs, 4);

  cam = ScriptedCamera();
  cam.incomplete = {0, 1, 2};  // exactly the limit: fine
  EXPECT_EQ(capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "black", o).retries, 3);
}

TEST(CaptureBracket, RejectsACameraThatIgnoresTheExposure) {
  ScriptedCamera cam;
  cam.rounding_error_s = 0.01;  // 30% off at 1/30 s
  RecordingProjector proj(30);
  EXPECT_THROW(capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "white", fast()), Error);
}

TEST(CaptureBracket, RefreshRateMustFitTheProjector) {
  ScriptedCamera cam;
  RecordingProjector proj(60);
  BracketOptions o = fast();
  o.refresh_hz = 30;  // 1/30 s is two 60 Hz periods: fine
  EXPECT_NO_THROW(capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "white", o));
  o.refresh_hz = 25;  // 1/25 s is 2.4 periods of 60 Hz
  EXPECT_THROW(capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "white", o), UsageError);
}

TEST(CaptureBracket, ProgressCanCancel) {
  ScriptedCamera cam;
  RecordingProjector proj(30);
  EXPECT_THROW(capture_bracket(cam, proj, cv::Mat(8, 8, CV_8UC1), "white", fast(),
                               [](double f, std::string_view) { return f < 0.5; }),
               Cancelled);
  EXPECT_EQ(cam.grabs, 4);
}

}  // namespace
}  // namespace tl::acquire
