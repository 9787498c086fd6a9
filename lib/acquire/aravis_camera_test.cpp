// AravisCamera and capture_bracket against arv-fake-gv-camera-0.8 on 127.0.0.1.
//
// The fake camera's brightness grows with the logarithm of the exposure and it does not wait
// for the exposure before sending a frame, so these tests check protocol, control and
// bookkeeping (formats, ROI, exposure read back, frame ids, faults), not photometry.
// Every test starts its own camera process (the kill and stall tests need to); opening a
// camera costs about a second of GigE Vision discovery.

#include "acquire/aravis_camera.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <iostream>
#include <memory>
#include <thread>

#include "acquire/bracket.h"
#include "acquire/projectors.h"
#include "acquire/raw.h"
#include "fake_gv_camera.h"

namespace tl::acquire {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

class AravisFake : public ::testing::Test {
 protected:
  void SetUp() override { fake_ = std::make_unique<test::FakeGvCamera>(); }
  void TearDown() override { fake_.reset(); }

  // Small frames keep each one to a few packets; a short margin keeps fault tests quick
  // (the fake camera sends a frame within 40 ms of its trigger).
  static AravisOptions small(const std::string& format = "BayerRG8") {
    AravisOptions o;
    o.pixel_format = format;
    o.roi = {0, 0, 64, 48};
    o.timeout_margin_s = 0.5;
    return o;
  }

  static BracketOptions quick() {
    BracketOptions b;
    b.settle_s = 0;
    return b;
  }

  static void expect_intact(const RawBracket& b) {
    for (const Frame& f : b.frames) {
      std::string why;
      EXPECT_TRUE(test::fake_frame_intact(f, &why)) << "frame " << f.frame_id << ": " << why;
    }
  }

  std::unique_ptr<test::FakeGvCamera> fake_;
};

// Wraps a camera and, on grab number `at`, stalls the fake camera process just after the
// software trigger went out: the fake camera acts on a trigger at the next tick of its 25 Hz
// clock (aligned to wall-clock multiples of 40 ms), so grabbing right after a tick and
// stopping the process 20 ms later leaves the trigger acknowledged but its frame unsent.
// `resume_after_s` < 0 leaves it stopped.
class StallingCamera : public Camera {
 public:
  StallingCamera(Camera& inner, test::FakeGvCamera& fake, int at, double resume_after_s)
      : inner_(inner), fake_(fake), at_(at), resume_after_s_(resume_after_s) {}
  ~StallingCamera() override {
    if (staller_.joinable()) staller_.join();
  }
  std::string model() const override { return inner_.model(); }
  std::string serial() const override { return inner_.serial(); }
  camera::Cfa cfa() const override { return inner_.cfa(); }
  int bit_depth() const override { return inner_.bit_depth(); }
  Size resolution() const override { return inner_.resolution(); }
  void set_exposure(double s) override { inner_.set_exposure(s); }
  double exposure() const override { return inner_.exposure(); }
  Frame grab() override {
    if (grabs_++ == at_) {
      const auto us = std::chrono::duration_cast<std::chrono::microseconds>(
                          std::chrono::system_clock::now().time_since_epoch())
                          .count();
      std::this_thread::sleep_for(std::chrono::microseconds(40000 - us % 40000 + 2000));
      staller_ = std::thread([this] {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        fake_.stop();
        if (resume_after_s_ < 0) return;
        std::this_thread::sleep_for(std::chrono::duration<double>(resume_after_s_));
        fake_.resume();
      });
    }
    return inner_.grab();
  }

 private:
  Camera& inner_;
  test::FakeGvCamera& fake_;
  int at_, grabs_ = 0;
  double resume_after_s_;
  std::thread staller_;
};

TEST_F(AravisFake, OpensByIdAndReadsIdentity) {
  AravisOptions o = small("BayerGR8");
  o.roi = {2, 4, 64, 48};
  AravisCamera cam(fake_->id(), o);
  EXPECT_EQ(cam.device_id(), fake_->id());
  EXPECT_EQ(cam.model(), "Aravis Fake");
  EXPECT_EQ(cam.serial(), fake_->serial());
  EXPECT_EQ(cam.pixel_format(), "BayerGR8");
  EXPECT_EQ(cam.cfa(), camera::Cfa::kGRBG);
  EXPECT_EQ(cam.bit_depth(), 8);
  EXPECT_EQ(cam.resolution(), (Size{64, 48}));
}

TEST_F(AravisFake, FindsCamerasByIdOrSerialOnly) {
  try {
    AravisCamera cam("Nope-Camera-42", small());
    FAIL() << "opened a camera that does not exist";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "no camera 'Nope-Camera-42' found")) << e.what();
    EXPECT_TRUE(contains(e.what(), fake_->id())) << "should list the ids found: " << e.what();
    EXPECT_FALSE(e.hint().empty());
  }
  AravisCamera by_serial(fake_->serial(), small());
  EXPECT_EQ(by_serial.device_id(), fake_->id());
}

TEST_F(AravisFake, PixelFormatsAndRoi) {
  {
    // No format asked: the deepest Bayer one it offers (the fake camera has only 8-bit ones).
    AravisOptions o = small("");
    AravisCamera cam(fake_->id(), o);
    EXPECT_NE(cam.cfa(), camera::Cfa::kMono);
    EXPECT_EQ(cam.bit_depth(), 8);
    EXPECT_TRUE(contains(cam.pixel_format(), "Bayer")) << cam.pixel_format();
  }
  try {
    AravisCamera cam(fake_->id(), small("BayerRG16"));
    FAIL() << "the fake camera has no BayerRG16";
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), "does not offer the pixel format 'BayerRG16'")) << e.what();
    EXPECT_TRUE(contains(e.what(), "BayerRG8")) << "should list what it offers: " << e.what();
  }
  {
    AravisOptions o = small("BayerRG8");
    o.roi = {1, 0, 64, 48};
    EXPECT_THROW(AravisCamera(fake_->id(), o), Error);  // odd offset shifts the mosaic
  }
  {
    // 16-bit data, little-endian on the wire.
    AravisCamera cam(fake_->id(), small("Mono16"));
    EXPECT_EQ(cam.cfa(), camera::Cfa::kMono);
    EXPECT_EQ(cam.bit_depth(), 16);
    cam.set_exposure(0.1);
    const Frame f = cam.grab();
    std::string why;
    EXPECT_TRUE(test::fake_frame_intact(f, &why)) << why;
    EXPECT_GT(*std::max_element(f.pixels.begin(), f.pixels.end()), 255);
  }
}

TEST_F(AravisFake, GrabsFramesAtTheExposureItReadsBack) {
  AravisCamera cam(fake_->id(), small());
  cam.set_exposure(1.0 / 30);
  // The fake camera keeps whole microseconds.
  EXPECT_NEAR(cam.exposure(), 0.033333, 1e-9);
  std::uint64_t last_id = 0;
  double last_stamp = 0;
  for (int i = 0; i < 3; ++i) {
    const Frame f = cam.grab();
    EXPECT_EQ(f.width, 64);
    EXPECT_EQ(f.height, 48);
    ASSERT_EQ(f.pixels.size(), 64u * 48u);
    EXPECT_DOUBLE_EQ(f.exposure_s, cam.exposure());
    EXPECT_LT(*std::max_element(f.pixels.begin(), f.pixels.end()), 256);
    std::string why;
    EXPECT_TRUE(test::fake_frame_intact(f, &why)) << why;
    if (i > 0) {
      EXPECT_GT(f.frame_id, last_id);
      EXPECT_GT(f.timestamp_s, last_stamp);
    }
    last_id = f.frame_id;
    last_stamp = f.timestamp_s;
  }
  cam.set_exposure(0.5);
  EXPECT_DOUBLE_EQ(cam.exposure(), 0.5);
  EXPECT_DOUBLE_EQ(cam.grab().exposure_s, 0.5);

  EXPECT_THROW(cam.set_exposure(20), Error);    // the fake camera stops at 10 s
  EXPECT_THROW(cam.set_exposure(1e-6), Error);  // and starts at 10 us
  EXPECT_DOUBLE_EQ(cam.exposure(), 0.5);        // a refused exposure changes nothing

  const AravisCamera::StreamStats st = cam.stream_stats();
  EXPECT_GE(st.completed, 4u);
  EXPECT_EQ(st.failures, 0u);
}

TEST_F(AravisFake, CapturesABracketEndToEnd) {
  AravisCamera cam(fake_->id(), small());
  NoProjector projector(30);
  const RawBracket b = capture_bracket(cam, projector, cv::Mat(), "white", quick());
  ASSERT_EQ(b.frames.size(), 7u);
  const long periods[] = {1, 2, 4, 8, 16, 32, 60};
  for (std::size_t i = 0; i < 7; ++i) EXPECT_NEAR(b.frames[i].exposure_s, periods[i] / 30.0, 1e-6);
  EXPECT_EQ(b.retries, 0);
  EXPECT_EQ(b.cfa, camera::Cfa::kRGGB);
  EXPECT_EQ(b.camera_model, "Aravis Fake");
  EXPECT_EQ(b.camera_serial, fake_->serial());
  expect_intact(b);

  const std::filesystem::path file =
      std::filesystem::temp_directory_path() / ("tl-aravis-" + std::to_string(::getpid()) + ".h5");
  write_raw(file, b);
  const RawBracket back = read_raw(file);
  std::filesystem::remove(file);
  ASSERT_EQ(back.frames.size(), 7u);
  EXPECT_EQ(back.frames[6].pixels, b.frames[6].pixels);
  EXPECT_EQ(back.pattern, "white");
}

TEST_F(AravisFake, KilledCameraIsAnErrorNotAHang) {
  auto cam = std::make_unique<AravisCamera>(fake_->id(), small());
  NoProjector projector(30);
  Clock::time_point killed{};
  auto kill_at_third = [&](double f, std::string_view) {
    if (f > 2.5 / 7 && killed == Clock::time_point{}) {
      fake_->kill();
      killed = Clock::now();
    }
    return true;
  };
  try {
    capture_bracket(*cam, projector, cv::Mat(), "white", quick(), kill_at_third);
    FAIL() << "the bracket completed without its camera";
  } catch (const IncompleteFrame& e) {
    FAIL() << "a vanished camera is not worth retrying: " << e.what();
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), fake_->id())) << e.what();
    EXPECT_TRUE(contains(e.what(), "did not answer") || contains(e.what(), "lost control"))
        << e.what();
    EXPECT_FALSE(e.hint().empty());
  }
  // Aravis gives up on an unanswered command after 5 x 500 ms (plus up to one heartbeat
  // retry window when its heartbeat thread holds the control channel).
  EXPECT_LT(seconds_since(killed), 10.0);
  // Nor does closing the camera wait for one that is gone.
  const Clock::time_point closing = Clock::now();
  cam.reset();
  EXPECT_LT(seconds_since(closing), 1.0);
}

TEST_F(AravisFake, StalledCameraRecovers) {
  AravisCamera aravis(fake_->id(), small());
  StallingCamera cam(aravis, *fake_, 2, 2.0);
  NoProjector projector(30);
  const Clock::time_point start = Clock::now();
  const RawBracket b = capture_bracket(cam, projector, cv::Mat(), "white", quick());
  ASSERT_EQ(b.frames.size(), 7u);
  EXPECT_GE(seconds_since(start), 1.9) << "the stall did not happen";
  expect_intact(b);
  // Mostly the stall lands between the trigger's acknowledgement and its frame: that grab
  // times out and the frame is captured again. On a loaded machine the stop can come late,
  // after the frame left; then the next commands wait for the camera instead. Either way
  // the bracket completes, in order, with no frame taken for another exposure.
  if (b.retries == 0) std::cout << "note: the stall missed the trigger window this time\n";
  for (std::size_t i = 1; i < b.frames.size(); ++i)
    EXPECT_GT(b.frames[i].frame_id, b.frames[i - 1].frame_id);
  RecordProperty("retries", b.retries);
  RecordProperty("stale_frames", int(aravis.stream_stats().stale_frames));
}

TEST_F(AravisFake, CameraStoppedForGoodIsAClearError) {
  auto aravis = std::make_unique<AravisCamera>(fake_->id(), small());
  StallingCamera cam(*aravis, *fake_, 2, -1);
  NoProjector projector(30);
  const Clock::time_point start = Clock::now();
  try {
    capture_bracket(cam, projector, cv::Mat(), "white", quick());
    FAIL() << "the bracket completed with its camera stopped";
  } catch (const IncompleteFrame& e) {
    FAIL() << "should end in a plain tl::Error: " << e.what();
  } catch (const Error& e) {
    EXPECT_TRUE(contains(e.what(), fake_->id())) << e.what();
    EXPECT_FALSE(e.hint().empty());
  }
  // One grab timeout, then one unanswered command.
  EXPECT_LT(seconds_since(start), 12.0);
  // Closing a camera that does not answer does not wait for it either.
  const Clock::time_point closing = Clock::now();
  aravis.reset();
  EXPECT_LT(seconds_since(closing), 1.0);
}

}  // namespace
}  // namespace tl::acquire
