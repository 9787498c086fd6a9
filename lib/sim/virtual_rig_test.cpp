#include "sim/virtual_rig.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>
#include <cstdlib>

#include "responses/responses.h"
#include "responses/transport.h"
#include "util/error.h"

namespace tl::sim {
namespace {

fs::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

RigOptions small_rig() {
  return read_rig(source_dir() / "examples/rigs/small.json");
}

cv::Mat filled(Size s, int value) {
  return cv::Mat(s.h, s.w, CV_8UC1, cv::Scalar(value));
}

cv::Mat one_pixel(Size s, int x, int y, bool sixteen_bit = false) {
  cv::Mat m = cv::Mat::zeros(s.h, s.w, sixteen_bit ? CV_16UC1 : CV_8UC1);
  if (sixteen_bit)
    m.at<std::uint16_t>(y, x) = 65535;
  else
    m.at<std::uint8_t>(y, x) = 255;
  return m;
}

// Mean of the frame's pixels in `r` whose CFA channel is `channel` (-1: all).
double region_mean(const acquire::Frame& f, Rect r, camera::Cfa cfa, int channel = -1) {
  double s = 0;
  int n = 0;
  for (int y = r.y; y < r.y + r.h; ++y)
    for (int x = r.x; x < r.x + r.w; ++x)
      if (channel < 0 || camera::cfa_channel(cfa, x, y) == channel) {
        s += f.pixels[std::size_t(y) * f.width + x];
        ++n;
      }
  return s / n;
}

double region_mean(const cv::Mat& m, Rect r) {
  return cv::mean(m(cv::Rect(r.x, r.y, r.w, r.h)))[0];
}

TEST(VirtualRig, FramesAreLinearInExposureUntilSaturation) {
  VirtualRig rig(small_rig(), 1);
  const CameraOptions& cam = rig.options().camera;
  rig.show(filled(rig.options().projector.resolution, 255));
  const Rect region{140, 100, 40, 40};
  const double rate = region_mean(rig.expected_rate(), region);
  ASSERT_GT(rate, 15000);  // white cover: about sensitivity * albedo
  for (double t : {0.001, 0.005, 0.01, 0.02, 0.03, 0.04}) {
    rig.set_exposure(t);
    const acquire::Frame f = rig.grab();
    EXPECT_DOUBLE_EQ(f.exposure_s, t);
    const double mean = region_mean(f, region, cam.cfa);
    EXPECT_NEAR(mean - cam.black_offset_dn, rate * t, 0.003 * rate * t + 0.3) << t;
  }
  // Far beyond full well every pixel reads the saturation value, 2^10 - 1.
  for (double t : {0.2, 1.0}) {
    rig.set_exposure(t);
    const acquire::Frame f = rig.grab();
    for (int y = region.y; y < region.y + region.h; ++y)
      for (int x = region.x; x < region.x + region.w; ++x)
        ASSERT_EQ(f.pixels[std::size_t(y) * f.width + x], 1023) << t;
  }
}

TEST(VirtualRig, NoiseMeanAndVarianceMatchTheSettings) {
  RigOptions o = small_rig();
  o.camera.read_noise_dn = 2.0;
  o.camera.electrons_per_dn = 4.0;
  VirtualRig rig(o, 3);
  rig.show(filled(o.projector.resolution, 255));
  const Rect region{120, 80, 64, 64};
  const int frames = 64;
  for (double t : {0.0025, 0.025}) {
    rig.set_exposure(t);
    const cv::Mat expected = rig.expected_dn(t);
    std::vector<double> s(region.w * region.h, 0), s2(region.w * region.h, 0);
    for (int k = 0; k < frames; ++k) {
      const acquire::Frame f = rig.grab();
      for (int y = 0; y < region.h; ++y)
        for (int x = 0; x < region.w; ++x) {
          const double v = f.pixels[std::size_t(y + region.y) * f.width + x + region.x];
          s[y * region.w + x] += v;
          s2[y * region.w + x] += v * v;
        }
    }
    // Per pixel over time, then averaged over the region: mean = offset + S and
    // variance = read^2 + S / e (+ 1/12 from rounding to whole DN).
    double mean_err = 0, var = 0, var_expected = 0;
    for (int y = 0; y < region.h; ++y)
      for (int x = 0; x < region.w; ++x) {
        const int i = y * region.w + x;
        const double m = s[i] / frames;
        var += (s2[i] - frames * m * m) / (frames - 1);
        const double e = expected.at<float>(y + region.y, x + region.x);
        mean_err += m - e;
        var_expected += 4.0 + (e - o.camera.black_offset_dn) / 4.0 + 1.0 / 12;
      }
    const int n = region.w * region.h;
    EXPECT_NEAR(mean_err / n, 0.0, 0.05) << t;
    EXPECT_NEAR(var / var_expected, 1.0, 0.03)
        << t << ": " << var / n << " vs " << var_expected / n;
  }
  // Without shot noise only the read noise (and rounding) is left.
  o.camera.shot_noise = false;
  VirtualRig quiet(o, 3);
  quiet.show(filled(o.projector.resolution, 255));
  quiet.set_exposure(0.025);
  const acquire::Frame a = quiet.grab();
  const cv::Mat e = quiet.expected_dn(0.025);
  double d2 = 0;
  for (int y = region.y; y < region.y + region.h; ++y)
    for (int x = region.x; x < region.x + region.w; ++x) {
      const double d = a.pixels[std::size_t(y) * a.width + x] - e.at<float>(y, x);
      d2 += d * d;
    }
  EXPECT_NEAR(d2 / (region.w * region.h), 4.0 + 1.0 / 12, 0.25);
}

// Intensity-weighted centroid of the pattern's light in the camera (background removed).
cv::Point2d centroid(VirtualRig& rig, const cv::Mat& pattern, cv::Point2d around) {
  const Size p = rig.options().projector.resolution;
  rig.show(filled(p, 0));
  const cv::Mat background = rig.camera_radiance();
  rig.show(pattern);
  const cv::Mat img = rig.camera_radiance() - background;
  double s = 0, sx = 0, sy = 0;
  const int cx = static_cast<int>(std::lround(around.x)),
            cy = static_cast<int>(std::lround(around.y));
  for (int y = cy - 6; y <= cy + 6; ++y)
    for (int x = cx - 6; x <= cx + 6; ++x) {
      const cv::Vec3f v = img.at<cv::Vec3f>(y, x);
      const double w = v[0] + v[1] + v[2];
      s += w;
      sx += w * x;
      sy += w * y;
    }
  return {sx / s, sy / s};
}

TEST(VirtualRig, ASingleLitProjectorPixelAppearsAtHx) {
  RigOptions turned = small_rig();
  turned.geometry.rotation_deg = -20;
  turned.geometry.scale = 0.85;
  turned.geometry.translation = {-4, 2};
  turned.geometry.perspective = {-2e-4, 1.5e-4};
  RigOptions explicit_h = small_rig();
  explicit_h.geometry.explicit_matrix = true;
  explicit_h.geometry.matrix = cv::Matx33d(1.1, 0.05, 12, -0.04, 1.1, 14, 1e-4, 5e-5, 1);
  for (const RigOptions& o : {small_rig(), turned, explicit_h}) {
    VirtualRig rig(o, 1);
    const Size p = o.projector.resolution;
    int k = 0;
    for (cv::Point q : {cv::Point(40, 30), cv::Point(128, 96), cv::Point(201, 77),
                        cv::Point(17, 170), cv::Point(233, 160)}) {
      const cv::Vec3d m = rig.homography() * cv::Vec3d(q.x, q.y, 1);
      const cv::Point2d expect(m[0] / m[2], m[1] / m[2]);
      const cv::Point2d c = centroid(rig, one_pixel(p, q.x, q.y, ++k % 2 == 0), expect);
      EXPECT_LT(cv::norm(c - expect), 0.05)
          << "projector (" << q.x << ", " << q.y << ") -> expected (" << expect.x << ", "
          << expect.y << "), got (" << c.x << ", " << c.y << ")";
    }
    // H^-1 undoes H.
    const cv::Matx33d i = rig.inverse_homography() * rig.homography();
    EXPECT_NEAR(i(0, 0) / i(2, 2), 1, 1e-12);
    EXPECT_NEAR(i(0, 1) / i(2, 2), 0, 1e-12);
  }
}

TEST(VirtualRig, BlackShowsTheBackgroundLightAndWhiteIsNotNeutral) {
  const RigOptions o = small_rig();
  VirtualRig rig(o, 5);
  const Size p = o.projector.resolution;
  rig.show(filled(p, 255));
  const cv::Mat white_rate = rig.expected_rate();
  const cv::Mat white_light = rig.light();
  rig.show(filled(p, 0));
  const cv::Mat black_rate = rig.expected_rate();
  const cv::Mat black_light = rig.light();
  // The black pattern still emits white / contrast everywhere.
  const cv::Vec3f wl = white_light.at<cv::Vec3f>(96, 128), bl = black_light.at<cv::Vec3f>(96, 128);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(bl[c], wl[c] / 2000, 1e-9);
  EXPECT_NEAR(wl[0], 1.0, 1e-3);  // at the centre: the projector's white itself
  EXPECT_NEAR(wl[1], 0.93, 1e-3);
  EXPECT_NEAR(wl[2], 0.82, 1e-3);
  int seen = 0;
  for (int y = 0; y < 240; y += 7)
    for (int x = 0; x < 320; x += 9) {
      if (white_rate.at<float>(y, x) < 1) continue;  // outside the projector's image
      ++seen;
      EXPECT_NEAR(black_rate.at<float>(y, x) / white_rate.at<float>(y, x), 1 / 2000.0, 1e-7);
    }
  EXPECT_GT(seen, 900);
  // In a long exposure of black the background shows well above the black offset.
  rig.set_exposure(2.0);
  const Rect region{130, 90, 60, 60};
  const acquire::Frame dark = rig.grab();
  const double expected_dark = region_mean(rig.expected_dn(2.0), region);
  EXPECT_GT(expected_dark - o.camera.black_offset_dn, 10);
  EXPECT_NEAR(region_mean(dark, region, o.camera.cfa), expected_dark, 0.2);
  // The white's colour shows in the ratios of the CFA's channels.
  rig.show(filled(p, 255));
  rig.set_exposure(0.02);
  const acquire::Frame f = rig.grab();
  const double r = region_mean(f, region, o.camera.cfa, 0) - o.camera.black_offset_dn;
  const double g = region_mean(f, region, o.camera.cfa, 1) - o.camera.black_offset_dn;
  const double b = region_mean(f, region, o.camera.cfa, 2) - o.camera.black_offset_dn;
  EXPECT_NEAR(r / g, 1.0 / 0.93, 0.01);
  EXPECT_NEAR(b / g, 0.82 / 0.93, 0.01);
}

std::vector<std::uint16_t> two_frames(std::uint64_t seed, int threads) {
  const int before = omp_get_max_threads();
  omp_set_num_threads(threads);
  VirtualRig rig(small_rig(), seed);
  rig.show(filled(rig.options().projector.resolution, 255));
  rig.set_exposure(0.01);
  std::vector<std::uint16_t> out = rig.grab().pixels;
  rig.set_exposure(0.02);
  const std::vector<std::uint16_t> second = rig.grab().pixels;
  out.insert(out.end(), second.begin(), second.end());
  omp_set_num_threads(before);
  return out;
}

TEST(VirtualRig, SameSeedSameBytesWhateverTheThreadsOtherSeedOtherNoise) {
  const auto a = two_frames(7, 2), b = two_frames(7, 1), c = two_frames(8, 2);
  EXPECT_EQ(a, b);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < a.size(); ++i) differ += a[i] != c[i];
  EXPECT_GT(differ, a.size() / 2);
  // Frames differ from each other too: noise follows the frame counter.
  VirtualRig rig(small_rig(), 7);
  rig.show(filled(rig.options().projector.resolution, 255));
  rig.set_exposure(0.01);
  const auto f1 = rig.grab().pixels, f2 = rig.grab().pixels;
  EXPECT_NE(f1, f2);
  EXPECT_EQ(f1, std::vector<std::uint16_t>(a.begin(), a.begin() + f1.size()));
}

TEST(VirtualRig, ExposuresAreRoundedAndTheClockIsVirtual) {
  const RigOptions o = small_rig();
  VirtualRig rig(o, 1);
  EXPECT_NEAR(rig.exposure(), 0.033333, 1e-12);  // one projector frame, in whole microseconds
  rig.set_exposure(1.0 / 30);
  EXPECT_NEAR(rig.exposure(), 0.033333, 1e-12);
  rig.set_exposure(1e-9);
  EXPECT_EQ(rig.exposure(), o.camera.exposure_min_s);
  rig.set_exposure(1e6);
  EXPECT_EQ(rig.exposure(), o.camera.exposure_max_s);
  EXPECT_THROW(rig.set_exposure(0), Error);
  EXPECT_THROW(rig.set_exposure(-1), Error);
  EXPECT_THROW(rig.set_exposure(std::nan("")), Error);
  double t = 0;
  for (int k = 0; k < 3; ++k) {
    rig.set_exposure(0.1 * (k + 1));
    const acquire::Frame f = rig.grab();
    EXPECT_EQ(f.frame_id, static_cast<std::uint64_t>(k));
    EXPECT_NEAR(f.timestamp_s, t, 1e-12);
    t += 0.1 * (k + 1) + o.camera.readout_s;
  }
  EXPECT_NEAR(rig.clock(), t, 1e-12);
  EXPECT_EQ(rig.frames_grabbed(), 3u);
}

TEST(VirtualRig, TheDevicesShareOneScene) {
  const RigOptions o = small_rig();
  VirtualDevices d = make_virtual_devices(o, 1);
  EXPECT_EQ(d.camera->resolution(), o.camera.resolution);
  EXPECT_EQ(d.camera->cfa(), camera::Cfa::kRGGB);
  EXPECT_EQ(d.camera->bit_depth(), 10);
  EXPECT_EQ(d.camera->serial(), o.camera.serial);
  EXPECT_EQ(d.camera->model(), o.camera.model);
  EXPECT_EQ(d.projector->resolution(), o.projector.resolution);
  EXPECT_EQ(d.projector->refresh_hz(), 30);
  d.camera->set_exposure(0.01);
  const Rect region{140, 100, 40, 40};
  d.projector->show(filled(o.projector.resolution, 0));
  const double dark = region_mean(d.camera->grab(), region, o.camera.cfa);
  d.projector->show(filled(o.projector.resolution, 255));
  const double lit = region_mean(d.camera->grab(), region, o.camera.cfa);
  EXPECT_GT(lit, dark + 100);
  EXPECT_EQ(d.rig->frames_grabbed(), 2u);
  // Wrong images are refused with a hint.
  EXPECT_THROW(d.projector->show(filled({100, 100}, 0)), Error);
  EXPECT_THROW(d.projector->show(cv::Mat(192, 256, CV_32FC1, cv::Scalar(0))), Error);
  // Hardware kinds are not simulated.
  RigOptions hw = o;
  hw.camera.kind = CameraKind::kAravis;
  hw.camera.device = "cam0";
  EXPECT_THROW(make_virtual_devices(hw, 1), Error);
  RigOptions bad = o;
  bad.camera.read_noise_dn = -1;
  EXPECT_THROW(VirtualRig(bad, 1), Error);
}

// A small ground truth: every grid point scatters a 5x5 cross, per channel.
fs::path write_cross_responses(const fs::path& path, Rect roi) {
  responses::Info info;
  info.width = roi.w;
  info.height = roi.h;
  info.kernel_size = 5;
  info.roi = roi;
  info.pixel_pitch_mm = 0.1;
  responses::Writer w(path, info);
  std::vector<float> rows(info.row_floats() * roi.h, 0.0f);
  const float colour[3] = {1.0f, 0.8f, 0.5f};
  for (int p = 0; p < roi.w * roi.h; ++p) {
    float* r = rows.data() + std::size_t(p) * info.window() * 3;
    for (int c = 0; c < 3; ++c) {
      r[responses::window_index(5, 0, 0, c)] = 0.3f * colour[c];
      for (auto [dx, dy] : {std::pair{1, 0}, {-1, 0}, {0, 1}, {0, -1}})
        r[responses::window_index(5, dx, dy, c)] = 0.05f * colour[c];
      r[responses::window_index(5, 2, 2, c)] = 0.01f * colour[c];
    }
  }
  w.write_rows(0, roi.h, rows, std::vector<std::uint8_t>(std::size_t(roi.w) * roi.h, 1));
  w.commit();
  return path;
}

TEST(VirtualRig, TheSampleSceneTransportsLightThroughItsResponses) {
  const fs::path dir = fs::path(::testing::TempDir()) / "virtual_rig_sample";
  fs::create_directories(dir);
  const Rect roi{100, 80, 16, 12};
  RigOptions o = small_rig();
  o.scene.kind = SceneKind::kSample;
  o.scene.responses = write_cross_responses(dir / "responses.h5", roi);
  VirtualRig rig(o, 1);
  const Size p = o.projector.resolution;
  rig.show(one_pixel(p, 108, 86));
  const cv::Mat light = rig.light();
  const cv::Mat radiance = rig.scene_radiance();
  // Background and pattern transported apart and added equal the whole light transported.
  const responses::Reader reader(o.scene.responses);
  const cv::Mat direct = responses::exitance(reader, light);
  EXPECT_LT(cv::norm(radiance, direct, cv::NORM_INF), 1e-6);
  // The lit pixel's cross: 0.3 at the pixel, 0.05 beside it (plus the background's share).
  const cv::Vec3f l = light.at<cv::Vec3f>(86, 108);
  EXPECT_NEAR(radiance.at<cv::Vec3f>(86, 108)[0], 0.3 * l[0], 0.001 * l[0]);
  EXPECT_NEAR(radiance.at<cv::Vec3f>(86, 109)[2], 0.05 * 0.5 * l[2], 0.001 * l[2]);
  // Outside the sample nothing comes back; the camera sees the cross where H puts it.
  EXPECT_EQ(radiance.at<cv::Vec3f>(40, 40), cv::Vec3f(0, 0, 0));
  const cv::Vec3d m = rig.homography() * cv::Vec3d(108, 86, 1);
  const cv::Mat cam = rig.camera_radiance();
  const cv::Vec3f peak = cam.at<cv::Vec3f>(static_cast<int>(std::lround(m[1] / m[2])),
                                           static_cast<int>(std::lround(m[0] / m[2])));
  EXPECT_GT(peak[0], 0.1 * l[0]);
  // Switching to the white cover and back, at run time.
  rig.set_scene(SceneKind::kCover);
  EXPECT_NEAR(rig.scene_radiance().at<cv::Vec3f>(86, 108)[1], 0.8 * l[1], 1e-6);
  rig.set_scene(SceneKind::kSample);
  EXPECT_LT(cv::norm(rig.scene_radiance(), direct, cv::NORM_INF), 1e-6);
  // A sample outside the part of the projector the camera sees whole is refused.
  RigOptions narrow = o;
  narrow.geometry.roi = {0, 0, 64, 64};
  EXPECT_THROW(VirtualRig(narrow, 1), Error);
  // A missing responses file names itself when the scene is switched to the sample.
  RigOptions missing = small_rig();
  missing.scene.responses = dir / "absent.h5";
  VirtualRig cover(missing, 1);
  try {
    cover.set_scene(SceneKind::kSample);
    ADD_FAILURE() << "a missing responses file was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("absent.h5"), std::string::npos) << e.what();
  }
  EXPECT_EQ(cover.scene(), SceneKind::kCover);
}

TEST(VirtualRig, TheCoverReflectsItsAlbedoPerChannel) {
  RigOptions o = small_rig();
  o.scene.cover_albedo = {0.9, 0.5, 0.2};
  VirtualRig rig(o, 1);
  rig.show(filled(o.projector.resolution, 255));
  const cv::Vec3f l = rig.light().at<cv::Vec3f>(50, 60),
                  r = rig.scene_radiance().at<cv::Vec3f>(50, 60);
  EXPECT_NEAR(r[0], 0.9 * l[0], 1e-6);
  EXPECT_NEAR(r[1], 0.5 * l[1], 1e-6);
  EXPECT_NEAR(r[2], 0.2 * l[2], 1e-6);
}

}  // namespace
}  // namespace tl::sim

namespace tl::sim {
namespace {

// The front end's truth: the pattern's own light and the background add up to the rate,
// the flat is white's signal on the cover, and the flat-fielded radiance undoes exactly the
// gain and vignetting the flat holds.
TEST(VirtualRig, SignalAndBackgroundSplitTheRate) {
  const fs::path dir = fs::path(::testing::TempDir()) / "virtual_rig_signal";
  fs::create_directories(dir);
  RigOptions o = small_rig();
  o.scene.responses = write_cross_responses(dir / "responses.h5", {100, 80, 16, 12});
  VirtualRig rig(o, 1);
  const Size p = o.projector.resolution;
  for (SceneKind scene : {SceneKind::kCover, SceneKind::kSample}) {
    rig.set_scene(scene);
    rig.show(one_pixel(p, 108, 86));
    const cv::Mat rate = rig.expected_rate(), signal = rig.signal_rate();
    const cv::Mat background = rig.background_rate();
    double top;
    cv::minMaxLoc(rate, nullptr, &top);
    EXPECT_LT(cv::norm(signal + background, rate, cv::NORM_INF), 1e-5 * top);
    // Far from the lit pixel the pattern brings nothing: exactly 0, not a rounding residue.
    EXPECT_EQ(signal.at<float>(20, 20), 0.0f);
    const cv::Vec3d m = rig.homography() * cv::Vec3d(108, 86, 1);
    const int mx = static_cast<int>(std::lround(m[0] / m[2])),
              my = static_cast<int>(std::lround(m[1] / m[2]));
    EXPECT_GT(signal.at<float>(my, mx), 0.0f);
    EXPECT_GT(background.at<float>(my, mx), 0.0f);
    // The black pattern's rate is the background, whatever was shown before.
    rig.show(filled(p, 0));
    EXPECT_LT(cv::norm(rig.expected_rate(), background, cv::NORM_INF), 1e-6 * top);
    EXPECT_EQ(cv::countNonZero(rig.signal_rate()), 0);
  }
  // The flat is the white pattern's signal on the cover.
  rig.set_scene(SceneKind::kCover);
  rig.show(filled(p, 255));
  const cv::Mat flat = rig.flat_rate();
  double top;
  cv::minMaxLoc(flat, nullptr, &top);
  EXPECT_LT(cv::norm(flat, rig.signal_rate(), cv::NORM_INF), 1e-5 * top);
  // V: 1 / (1 + k r^2)^2 seen through the optics; about 1 at the centre of the projector's
  // image, 0 where the projector does not reach.
  const cv::Mat v = rig.projector_vignetting_seen();
  const cv::Vec3d c = rig.homography() * cv::Vec3d((p.w - 1) / 2.0, (p.h - 1) / 2.0, 1);
  EXPECT_NEAR(v.at<float>(static_cast<int>(c[1] / c[2]), static_cast<int>(c[0] / c[2])), 1.0, 1e-3);
  EXPECT_EQ(v.at<float>(0, 0), 0.0f);
  // Flat-fielded white on the cover: each colour's flat mean wherever the projector reaches
  // (gain, camera and projector vignetting gone), 0 where the flat is too dark.
  const cv::Mat ff = flat_fielded_radiance(rig);
  const cv::Mat gain = rig.pixel_gain(), vc = rig.camera_vignetting();
  double sum[3] = {0, 0, 0}, n[3] = {0, 0, 0};
  for (int y = 0; y < flat.rows; ++y)
    for (int x = 0; x < flat.cols; ++x) {
      const int ch = camera::cfa_channel(o.camera.cfa, x, y);
      sum[ch] += flat.at<float>(y, x);
      n[ch] += 1;
      // The flat is what the fixed maps say it is.
      const double expect = o.camera.sensitivity * gain.at<float>(y, x) * vc.at<float>(y, x) *
                            o.scene.cover_albedo[ch] * (1 - 1 / o.projector.contrast) *
                            o.projector.white[ch] * v.at<float>(y, x);
      ASSERT_NEAR(flat.at<float>(y, x), expect, 1e-5 * top) << x << "," << y;
    }
  for (int y = 40; y < 200; y += 7)
    for (int x = 40; x < 280; x += 7)
      for (int ch = 0; ch < 3; ++ch)
        ASSERT_NEAR(ff.at<cv::Vec3f>(y, x)[ch], sum[ch] / n[ch], 1e-4 * sum[ch] / n[ch])
            << x << "," << y << " channel " << ch;
  EXPECT_EQ(ff.at<cv::Vec3f>(0, 0), cv::Vec3f(0, 0, 0));
}

}  // namespace
}  // namespace tl::sim
