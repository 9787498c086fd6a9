#include "hdr/demux.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <map>

#include "acquire/bracket.h"
#include "hdr/black.h"
#include "hdr/mosaic.h"
#include "sim/virtual_rig.h"
#include "support/test_util.h"
#include "util/error.h"
#include "util/rng.h"

namespace tl::hdr {
namespace {

fs::path source_dir() {
  const char* s = std::getenv("TL_SOURCE_DIR");
  return s ? fs::path(s) : fs::path(__FILE__).parent_path().parent_path().parent_path();
}

// The small virtual rig (320 x 240, RGGB) and a multiplexed grid over a 21 x 21 ROI at
// spacing 7: 49 offsets in groups of 15, 15, 15, 3 and 1.
class Demux : public test_support::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    rig_ = sim::read_rig(source_dir() / "examples/rigs/small.json");
    acquire::PatternOptions o;
    o.projector = rig_.projector.resolution;
    o.roi = {96, 64, 21, 21};
    o.dot_roi = {0, 0, o.projector.w, o.projector.h};
    o.spacing = 7;
    o.multiplex = "hadamard";
    o.group = 15;
    set_ = acquire::plan_patterns(o);
    fs::create_directories(dir_ / "hdr");
  }

  // The noise-free, black-subtracted rate the rig gives for pattern `id` (what hdr-merge
  // --black --black-rule subtract estimates without noise), as a mosaic.
  HdrImage rate_of(sim::VirtualRig& rig, const std::string& id) {
    rig.show(acquire::render_pattern(set_, set_.find(id)));
    const cv::Mat r = rig.signal_rate();
    HdrImage img;
    img.width = r.cols;
    img.height = r.rows;
    img.cfa = rig_.camera.cfa;
    img.pixels.assign(r.ptr<float>(), r.ptr<float>() + r.total());
    img.saturated.assign(img.size(), 0);
    return img;
  }

  MosaicInfo info_for(const std::string& id, const std::string& rule = "subtract") const {
    MosaicInfo m;
    m.sensor = {rig_.camera.resolution.w, rig_.camera.resolution.h, rig_.camera.cfa,
                rig_.camera.bit_depth,    rig_.camera.model,        rig_.camera.serial};
    m.pattern = id;
    m.black_subtracted = true;
    m.black_rule = rule;
    return m;
  }

  // A black level of the rig's camera with zero mean and the given variance everywhere.
  fs::path write_black_level(float variance) {
    BlackLevel b;
    b.width = rig_.camera.resolution.w;
    b.height = rig_.camera.resolution.h;
    b.cfa = rig_.camera.cfa;
    b.bit_depth = rig_.camera.bit_depth;
    b.camera_model = rig_.camera.model;
    b.camera_serial = rig_.camera.serial;
    b.count = 100;
    b.saturation = 971;
    b.mean.assign(std::size_t(b.width) * b.height, 0.0f);
    b.variance.assign(b.mean.size(), variance);
    const fs::path p = dir_ / "black.h5";
    write_black(p, b);
    return p;
  }

  // Writes every mux capture as its noise-free rate; returns the rates of the grid offsets.
  std::map<std::string, HdrImage> capture_all(const std::string& rule = "subtract") {
    sim::VirtualRig rig(rig_, 1);
    std::map<std::string, HdrImage> truth;
    for (const acquire::Pattern& p : set_.patterns) {
      if (p.kind == acquire::PatternKind::kMux)
        write_mosaic(dir_ / "hdr" / (p.id + ".exr"), rate_of(rig, p.id), info_for(p.id, rule));
      else if (p.kind == acquire::PatternKind::kGrid)
        truth[p.id] = rate_of(rig, p.id);
    }
    return truth;
  }

  DemuxStats run(const fs::path& black) {
    io::AtomicFolder folder(dir_ / "demux");
    DemuxStats st = demux_set(set_, dir_ / "hdr", black, {}, folder, DemuxOptions{});
    folder.commit();
    return st;
  }

  sim::RigOptions rig_;
  acquire::PatternSet set_;
};

TEST_F(Demux, RecoversTheRigsSingleOffsetRates) {
  // The rig is linear in the light, so the demultiplexed noise-free captures are the
  // single-offset rates up to float rounding (tiny dark noise: nothing real is zeroed).
  const std::map<std::string, HdrImage> truth = capture_all();
  const DemuxStats st = run(write_black_level(1e-12f));
  ASSERT_EQ(st.groups.size(), 5u);
  EXPECT_EQ(st.groups[0].size, 15);
  EXPECT_EQ(st.groups[4].size, 1);
  EXPECT_EQ(st.outputs.size(), 49u);
  double peak = 0;
  for (const auto& [id, t] : truth)
    for (float v : t.pixels) peak = std::max(peak, double(v));
  ASSERT_GT(peak, 1000);
  double worst = 0;
  for (const auto& [id, t] : truth) {
    MosaicInfo info;
    const HdrImage got = read_mosaic(dir_ / "demux" / (id + ".exr"), &info);
    EXPECT_EQ(info.pattern, id);
    EXPECT_EQ(info.black_rule, "zero");
    ASSERT_EQ(got.size(), t.size());
    for (std::size_t i = 0; i < t.size(); ++i)
      worst = std::max(worst, std::abs(double(got.pixels[i]) - t.pixels[i]));
  }
  EXPECT_LT(worst, 1e-5 * peak) << "peak " << peak;
}

TEST_F(Demux, RecoveredNoiseIsTheCodesShareOfTheCapturesNoise) {
  // Captures with independent noise of sigma 20 DN/s: where the recovered value lies far above
  // the black rule's limit, its error has mean 0 and variance 4 n sigma^2 / (n + 1)^2.
  const std::map<std::string, HdrImage> truth = capture_all();
  const float sigma = 20;
  Rng rng(7);
  for (const acquire::MuxGroup& g : set_.groups)
    for (const std::string& id : g.patterns) {
      const fs::path p = dir_ / "hdr" / (id + ".exr");
      HdrImage m = read_mosaic(p, nullptr);
      for (float& v : m.pixels) v += static_cast<float>(sigma * rng.normal());
      write_mosaic(p, m, info_for(id));
    }
  run(write_black_level(sigma * sigma));
  const int n = set_.groups[0].size;
  const double want = 4.0 * n / ((n + 1.0) * (n + 1.0)) * sigma * sigma;
  double sum = 0, sum2 = 0;
  std::size_t count = 0;
  for (const std::string& id : set_.groups[0].offsets) {
    const HdrImage got = read_mosaic(dir_ / "demux" / (id + ".exr"), nullptr);
    const HdrImage& t = truth.at(id);
    for (std::size_t i = 0; i < t.size(); ++i)
      if (t.pixels[i] > 8 * std::sqrt(want)) {
        const double d = double(got.pixels[i]) - t.pixels[i];
        sum += d;
        sum2 += d * d;
        ++count;
      }
  }
  ASSERT_GT(count, 1000u);  // 1491: the variance within 10% is 2.7 of its standard errors
  const double mean = sum / count, var = sum2 / count - mean * mean;
  EXPECT_LT(std::abs(mean), 4 * std::sqrt(want / count)) << mean;
  EXPECT_NEAR(var / want, 1.0, 0.1) << var << " vs " << want;
}

TEST_F(Demux, RigNoiseIsTheVarianceItPropagates) {
  // The rig's own sensor (read, shot and quantisation noise, per-pixel gain) behind every mux
  // capture: each bracket merged with its variance, the black (the rig's exact background
  // rate) subtracted, then demultiplexed. Against the rig's noise-free single-offset rates,
  // the errors divided by the propagated standard deviation have mean 0 and variance 1 where
  // the value lies well above 0 (the zeroing below the dark noise would truncate them there).
  // Measured over ~3980 values: variance 1.073, 0.968 and 1.008 for rig seeds 3, 4 and 5 (its
  // standard error is 0.022; the rest is the bracket's fitted read + shot model).
  sim::VirtualDevices dev = sim::make_virtual_devices(rig_, 3);
  acquire::BracketOptions b;
  b.longest_s = 4.0 / 30;  // 1, 2 and 4 periods: three samples to fit the noise by
  b.settle_s = 0;
  MergeOptions mo;
  mo.variance = true;
  dev.rig->show(acquire::render_pattern(set_, set_.find("black")));
  BlackLevel background;
  {
    const cv::Mat r = dev.rig->background_rate();
    background.width = r.cols;
    background.height = r.rows;
    background.cfa = rig_.camera.cfa;
    background.count = 100;
    background.mean.assign(r.ptr<float>(), r.ptr<float>() + r.total());
    background.variance.assign(background.mean.size(), 0.0f);
  }
  for (const acquire::MuxGroup& g : set_.groups)
    for (const std::string& id : g.patterns) {
      const acquire::RawBracket raw = acquire::capture_bracket(
          *dev.camera, *dev.projector, acquire::render_pattern(set_, set_.find(id)), id, b);
      HdrImage m;
      merge_bracket(raw, mo, m, id);
      apply_black(m, background, 0.99, BlackRule::kSubtract);
      write_mosaic(dir_ / "hdr" / (id + ".exr"), m, info_for(id));
      write_variance(dir_ / "hdr" / (id + ".var.exr"), m, info_for(id));
    }
  DemuxOptions opt;
  opt.variance = true;
  {
    io::AtomicFolder folder(dir_ / "demux");
    demux_set(set_, dir_ / "hdr", write_black_level(1e-12f), {}, folder, opt);
    folder.commit();
  }
  sim::VirtualRig clean(rig_, 1);
  double sum = 0, sum2 = 0;
  std::size_t count = 0;
  for (const acquire::MuxGroup& g : set_.groups) {
    if (g.size < 15) continue;
    for (const std::string& id : g.offsets) {
      const HdrImage t = rate_of(clean, id);
      const HdrImage got = read_mosaic(dir_ / "demux" / (id + ".exr"), nullptr);
      const std::vector<float> var = read_variance(dir_ / "demux" / (id + ".var.exr"));
      for (std::size_t i = 0; i < t.size(); ++i) {
        if (!std::isfinite(var[i]) || !(t.pixels[i] > 6 * std::sqrt(var[i]))) continue;
        const double z = (double(got.pixels[i]) - t.pixels[i]) / std::sqrt(double(var[i]));
        sum += z;
        sum2 += z * z;
        ++count;
      }
    }
  }
  ASSERT_GT(count, 2000u);
  const double mean = sum / count, var = sum2 / count - mean * mean;
  EXPECT_LT(std::abs(mean), 0.1) << count << " values";
  EXPECT_NEAR(var, 1.0, 0.15) << count << " values";
}

TEST_F(Demux, PropagatesTheCapturesVariances) {
  capture_all();
  // Capture j of every group has variance j + 1 everywhere: a recovered value's is
  // (2 / (n + 1))^2 sum_j (j + 1), written beside its mosaic.
  for (const acquire::MuxGroup& g : set_.groups)
    for (std::size_t j = 0; j < g.patterns.size(); ++j) {
      HdrImage v = read_mosaic(dir_ / "hdr" / (g.patterns[j] + ".exr"), nullptr);
      v.variance.assign(v.size(), float(j + 1));
      write_variance(dir_ / "hdr" / (g.patterns[j] + ".var.exr"), v, info_for(g.patterns[j]));
    }
  DemuxOptions opt;
  opt.variance = true;
  DemuxStats st;
  {
    // One AtomicFolder per parent at a time in a process (it holds the parent's flock).
    io::AtomicFolder folder(dir_ / "demux");
    st = demux_set(set_, dir_ / "hdr", write_black_level(1.0f), {}, folder, opt);
    folder.commit();
  }
  EXPECT_EQ(st.outputs.size(), 2 * 49u);
  for (const acquire::MuxGroup& g : set_.groups) {
    const double n = g.size;
    const double want = 4 / ((n + 1) * (n + 1)) * n * (n + 1) / 2;
    std::string pattern;
    const std::vector<float> v =
        read_variance(dir_ / "demux" / (g.offsets.back() + ".var.exr"), 0, 0, &pattern);
    EXPECT_EQ(pattern, g.offsets.back());
    EXPECT_NEAR(v[1234], want, 1e-5 * want) << g.size;
  }
  // A capture without its variance file is an error naming it.
  fs::remove(dir_ / "hdr" / (set_.groups[1].patterns[2] + ".var.exr"));
  io::AtomicFolder again(dir_ / "demux");
  const std::string msg = test_support::error_message(
      [&] { demux_set(set_, dir_ / "hdr", dir_ / "black.h5", {}, again, opt); });
  EXPECT_NE(msg.find(set_.groups[1].patterns[2] + ".var.exr"), std::string::npos) << msg;
}

TEST_F(Demux, ZeroesRecoveredValuesWithinTheDarkNoise) {
  capture_all();
  // A dark noise of sigma 10 DN/s: recovered values below z sigma, with sigma shrunk by the
  // code's 2 sqrt(n) / (n + 1), become 0, as hdr-merge's black rule would make them.
  const DemuxStats st = run(write_black_level(100.0f));
  EXPECT_GT(st.zeroed, 0u);
  EXPECT_NEAR(st.median_sigma, 10.0, 1e-4);
  const HdrImage got = read_mosaic(dir_ / "demux" / (set_.groups[0].offsets[0] + ".exr"), nullptr);
  const double sigma15 = 10.0 * 2 * std::sqrt(15.0) / 16;
  for (float v : got.pixels) EXPECT_TRUE(v == 0 || v >= st.z * sigma15 * (1 - 1e-6)) << v;
}

TEST_F(Demux, CountsValuesTheCapturesDisagreeOn) {
  capture_all();
  // A capture taken after the sample moved (here: of nothing at all) makes the code's other
  // equations disagree: recovered values go negative beyond the noise.
  const std::string id = set_.groups[0].patterns[3];
  HdrImage dark = read_mosaic(dir_ / "hdr" / (id + ".exr"), nullptr);
  std::fill(dark.pixels.begin(), dark.pixels.end(), 0.0f);
  write_mosaic(dir_ / "hdr" / (id + ".exr"), dark, info_for(id));
  const DemuxStats st = run(write_black_level(1.0f));
  EXPECT_GT(st.groups[0].negative, 100u);
  EXPECT_EQ(st.groups[1].negative, 0u);
}

TEST_F(Demux, RefusesCapturesTheBlackRuleZeroed) {
  capture_all("zero");
  const std::string msg = test_support::error_message([&] { run(write_black_level(1.0f)); });
  EXPECT_NE(msg.find("--black-rule subtract"), std::string::npos) << msg;
}

TEST_F(Demux, RefusesAMissingCaptureAndASetWithoutGroups) {
  capture_all();
  fs::remove(dir_ / "hdr" / (set_.groups[2].patterns[0] + ".exr"));
  const fs::path black = write_black_level(1.0f);
  EXPECT_THROW(run(black), Error);
  EXPECT_FALSE(fs::exists(dir_ / "demux" / "grid-0-0.exr"));
  acquire::PatternOptions o;
  o.projector = rig_.projector.resolution;
  o.roi = {96, 64, 21, 21};
  o.dot_roi = {0, 0, o.projector.w, o.projector.h};
  o.spacing = 7;
  const acquire::PatternSet plain = acquire::plan_patterns(o);
  io::AtomicFolder folder(dir_ / "demux");
  EXPECT_THROW(demux_set(plain, dir_ / "hdr", black, {}, folder, DemuxOptions{}), UsageError);
}

TEST(DemuxOptions, RejectsImpossibleValues) {
  std::string why;
  DemuxOptions o;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.confidence = 1.5;
  EXPECT_FALSE(o.IsValid(&why));
  o = DemuxOptions{};
  o.check_z = std::nan("");
  EXPECT_FALSE(o.IsValid(&why));
}

}  // namespace
}  // namespace tl::hdr
