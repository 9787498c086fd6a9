// AravisCamera and capture_bracket over a lossy stream: the tests run with the test-only
// shim tests/support/udp_loss.c preloaded, which drops the fraction TL_UDP_LOSS of GigE
// Vision stream datagrams (seeded by TL_UDP_LOSS_SEED), and the first TL_UDP_LOSS_FIRST of
// them, before Aravis sees them. CTest runs them so (aravis_loss.2pct, .10pct, .60pct and
// .blackout in CMakeLists.txt); run by hand:
//   LD_PRELOAD=build/test-lib/libtl_udp_loss.so TL_UDP_LOSS=0.1 build/bin/aravis_loss_tests
// The packet socket is disabled, so Aravis reads through the socket calls the shim wraps.

#include <dlfcn.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <iostream>

#include "acquire/aravis_camera.h"
#include "acquire/bracket.h"
#include "acquire/projectors.h"
#include "fake_gv_camera.h"

namespace tl::acquire {
namespace {

using StatsFn = void (*)(unsigned long long*, unsigned long long*);

// 128x96 8-bit frames: 10 payload packets of 1364 bytes plus leader and trailer.
constexpr int kPacketsPerFrame = 12;

class UdpLoss : public ::testing::Test {
 protected:
  void SetUp() override {
    stats_ = reinterpret_cast<StatsFn>(dlsym(RTLD_DEFAULT, "tl_udp_loss_stats"));
    const char* ratio = std::getenv("TL_UDP_LOSS");
    ASSERT_TRUE(stats_ && ratio) << "run with LD_PRELOAD=<build>/test-lib/libtl_udp_loss.so "
                                    "and TL_UDP_LOSS set (ctest does)";
    ratio_ = std::strtod(ratio, nullptr);
    fake_ = std::make_unique<test::FakeGvCamera>();
  }
  void TearDown() override { fake_.reset(); }

  static AravisOptions lossy() {
    AravisOptions o;
    o.pixel_format = "BayerRG8";
    o.roi = {0, 0, 128, 96};
    o.packet_socket = false;  // else Aravis reads a PF_PACKET ring the shim cannot see
    o.timeout_margin_s = 0.3;
    return o;
  }

  void shim_counts(unsigned long long* seen, unsigned long long* dropped) const {
    stats_(seen, dropped);
  }

  StatsFn stats_ = nullptr;
  double ratio_ = 0;
  std::unique_ptr<test::FakeGvCamera> fake_;
};

TEST_F(UdpLoss, FramesWholeRate) {
  AravisCamera cam(fake_->id(), lossy());
  cam.set_exposure(1.0 / 30);
  int whole = 0, incomplete = 0;
  for (int i = 0; i < 20; ++i) {
    try {
      const Frame f = cam.grab();
      std::string why;
      EXPECT_TRUE(test::fake_frame_intact(f, &why)) << "a whole frame is not: " << why;
      ++whole;
    } catch (const IncompleteFrame&) {
      ++incomplete;
    }
  }
  unsigned long long seen = 0, dropped = 0;
  shim_counts(&seen, &dropped);
  const double expected = 20 * std::pow(1 - ratio_, kPacketsPerFrame);
  std::cout << "frames whole: " << whole << "/20 at " << ratio_ * 100 << "% loss (expected "
            << expected << "); shim dropped " << dropped << " of " << seen << " GVSP datagrams\n";
  RecordProperty("frames_whole", whole);
  ASSERT_GT(seen, 100u) << "the shim saw no stream traffic: is the packet socket in use?";
  EXPECT_NEAR(double(dropped) / seen, ratio_, 0.5 * ratio_ + 0.01);
  // Binomial spread over 20 frames is about +-2; the seed makes the run repeatable anyway.
  EXPECT_NEAR(whole, expected, 6);
  EXPECT_GE(incomplete, 1);
}

TEST_F(UdpLoss, BracketCompletesThroughRetries) {
  AravisCamera cam(fake_->id(), lossy());
  NoProjector projector(30);
  BracketOptions o;
  o.settle_s = 0;
  o.max_retries = 30;  // at 10% loss a frame arrives whole 28% of the time: 31 tries suffice
  const RawBracket b = capture_bracket(cam, projector, cv::Mat(), "white", o);
  ASSERT_EQ(b.frames.size(), 7u);
  for (const Frame& f : b.frames) {
    std::string why;
    EXPECT_TRUE(test::fake_frame_intact(f, &why)) << "stored frame " << f.frame_id << ": " << why;
  }
  std::cout << "bracket of 7 frames at " << ratio_ * 100 << "% loss: " << b.retries << " retries\n";
  RecordProperty("retries", b.retries);
  if (ratio_ >= 0.05) {
    EXPECT_GE(b.retries, 1);
  }
  const AravisCamera::StreamStats st = cam.stream_stats();
  EXPECT_GE(st.missing_packets, 1u);
}

// With TL_UDP_LOSS_FIRST=36 (aravis_loss.blackout) not one packet of the first three frames
// arrives: each grab times out, making the next one restart acquisition, then frames flow.
TEST_F(UdpLoss, BlackoutTimesOutThenRecovers) {
  using Clock = std::chrono::steady_clock;
  AravisCamera cam(fake_->id(), lossy());
  cam.set_exposure(1.0 / 30);
  const Clock::time_point start = Clock::now();
  try {
    cam.grab();
    FAIL() << "a frame came through the blackout";
  } catch (const IncompleteFrame& e) {
    EXPECT_NE(std::string(e.what()).find("no frame from camera '" + fake_->id() +
                                         "' within 0.333333 s of its trigger: TIMEOUT"),
              std::string::npos)
        << e.what();
  }
  EXPECT_GE(std::chrono::duration<double>(Clock::now() - start).count(), 0.333);

  NoProjector projector(30);
  BracketOptions o;
  o.settle_s = 0;
  const RawBracket b = capture_bracket(cam, projector, cv::Mat(), "white", o);
  EXPECT_EQ(b.retries, 2);
  ASSERT_EQ(b.frames.size(), 7u);
  for (std::size_t i = 0; i < b.frames.size(); ++i) {
    std::string why;
    EXPECT_TRUE(test::fake_frame_intact(b.frames[i], &why)) << why;
    if (i > 0) {
      EXPECT_GT(b.frames[i].frame_id, b.frames[i - 1].frame_id);
    }
  }
  unsigned long long seen = 0, dropped = 0;
  shim_counts(&seen, &dropped);
  EXPECT_EQ(dropped, 36u);
  EXPECT_EQ(seen, 10u * kPacketsPerFrame);
}

TEST_F(UdpLoss, HopelessLossIsAClearError) {
  AravisCamera cam(fake_->id(), lossy());
  NoProjector projector(30);
  BracketOptions o;
  o.settle_s = 0;
  o.max_retries = 3;
  try {
    capture_bracket(cam, projector, cv::Mat(), "white", o);
    FAIL() << "a bracket went through " << ratio_ * 100 << "% loss";
  } catch (const Error& e) {
    EXPECT_NE(
        std::string(e.what()).find("frame at exposure 0.0333333 s arrived incomplete 4 times"),
        std::string::npos)
        << e.what();
    EXPECT_EQ(e.hint(), "check the network/cable or raise --retries");
  }
}

}  // namespace
}  // namespace tl::acquire
