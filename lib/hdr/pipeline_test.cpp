#include "hdr/pipeline.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "io/atomic.h"
#include "io/exr.h"
#include "support/raw_synth.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::hdr {
namespace {

namespace fs = std::filesystem;

std::string message_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.message();
  }
  return "(no error)";
}

synth::SynthOptions camera(const std::string& pattern, std::uint64_t seed) {
  synth::SynthOptions o;
  o.width = 48;
  o.height = 32;
  o.cfa = camera::Cfa::kBGGR;
  o.read_noise = 1;
  o.shot = 0.2;
  o.vignette = 0.4;
  o.seed = seed;
  o.serial = "S7";
  o.pattern = pattern;
  o.rate = pattern == "black"   ? synth::rate_map("black", 4, o.width, o.height)
           : pattern == "white" ? synth::rate_map("flat", 2500, o.width, o.height)
                                : synth::rate_map("decades", 20000, o.width, o.height);
  return o;
}

class HdrPipeline : public test_support::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    black_ = dir_ / "black.h5";
    flat_ = dir_ / "white.exr";
    raw_ = dir_ / "P.h5";
    std::vector<fs::path> blacks;
    for (int i = 0; i < 12; ++i) {
      blacks.push_back(dir_ / ("black-" + std::to_string(i) + ".h5"));
      acquire::write_raw(blacks.back(), synth::synth_bracket(camera("black", 50 + i)));
    }
    write_black(black_, measure_black(blacks, {}));
    acquire::write_raw(dir_ / "white.h5", synth::synth_bracket(camera("white", 3)));
    const HdrMergeResult w = hdr_merge(dir_ / "white.h5", black_, {}, {});
    write_mosaic(flat_, w.image, w.info);
    acquire::write_raw(raw_, synth::synth_bracket(camera("grid-0-0", 4)));
  }
  fs::path black_, flat_, raw_;
};

TEST_F(HdrPipeline, MergesSubtractsBlackAndDividesByTheFlat) {
  const HdrMergeResult plain = hdr_merge(raw_, {}, {}, {});
  EXPECT_FALSE(plain.stats.black);
  EXPECT_FALSE(plain.info.black_subtracted);
  const HdrMergeResult r = hdr_merge(raw_, black_, flat_, {});
  EXPECT_TRUE(r.stats.black);
  EXPECT_TRUE(r.stats.flat);
  EXPECT_TRUE(r.stats.flat_black_subtracted);
  EXPECT_TRUE(r.info.black_subtracted && r.info.flat_fielded);
  EXPECT_EQ(r.info.sensor.serial, "S7");
  EXPECT_EQ(r.info.pattern, "grid-0-0");
  EXPECT_EQ(r.image.cfa, camera::Cfa::kBGGR);
  EXPECT_GT(r.stats.black_rule.zeroed, 0u);
  EXPECT_EQ(r.stats.flat_field.masked, 0u);
  EXPECT_NEAR(r.stats.merge.pedestal, 32, 0.3);

  // The same chain by hand.
  HdrImage img = plain.image;
  apply_black(img, read_black(black_));
  MosaicInfo info;
  apply_flat(img, read_mosaic(flat_, &info));
  EXPECT_EQ(img.pixels, r.image.pixels);
  // Four decades of radiance, less what the black rule takes off the dark end.
  EXPECT_GT(r.stats.range.robust(), 100);
  EXPECT_GE(r.stats.range.ratio(), r.stats.range.robust());
}

TEST_F(HdrPipeline, IsDeterministic) {
  const HdrMergeResult a = hdr_merge(raw_, black_, flat_, {});
  write_mosaic(dir_ / "a.exr", a.image, a.info);
  const HdrMergeResult b = hdr_merge(raw_, black_, flat_, {});
  EXPECT_EQ(write_mosaic(dir_ / "a.exr", b.image, b.info), io::CommitResult::kUnchanged);
}

TEST_F(HdrPipeline, MosaicCarriesItsLayoutAndCamera) {
  const exr::Image e = exr::read(flat_);
  EXPECT_EQ(e.channels, 1);
  EXPECT_EQ(e.attributes.at("cfa"), "BGGR");
  EXPECT_EQ(e.attributes.at("units"), "DN/s");
  EXPECT_EQ(e.attributes.at("schema"), "hdr/1");
  EXPECT_EQ(e.attributes.at("black_subtracted"), "yes");
  EXPECT_EQ(e.attributes.at("flat_fielded"), "no");
  MosaicInfo info;
  const HdrImage img = read_mosaic(flat_, &info);
  EXPECT_EQ(info.sensor.serial, "S7");
  EXPECT_EQ(info.sensor.bit_depth, 10);
  EXPECT_EQ(img.width, 48);
}

TEST_F(HdrPipeline, BlackOrFlatOfAnotherCameraIsAnErrorNamingBothFiles) {
  synth::SynthOptions o = camera("grid-0-0", 4);
  o.width = 40;
  acquire::write_raw(dir_ / "small.h5", synth::synth_bracket(o));
  std::string m = message_of([&] { hdr_merge(dir_ / "small.h5", black_, {}, {}); });
  EXPECT_NE(m.find("black.h5' is 48x32 but '"), std::string::npos) << m;
  EXPECT_NE(m.find("small.h5' is 40x32; use a black level measured with this camera"),
            std::string::npos)
      << m;
  m = message_of([&] { hdr_merge(dir_ / "small.h5", {}, flat_, {}); });
  EXPECT_NE(m.find("white.exr' is 48x32 but '"), std::string::npos) << m;

  o = camera("grid-0-0", 4);
  o.cfa = camera::Cfa::kRGGB;
  acquire::write_raw(dir_ / "rggb.h5", synth::synth_bracket(o));
  m = message_of([&] { hdr_merge(dir_ / "rggb.h5", black_, {}, {}); });
  EXPECT_NE(m.find("black.h5' has the CFA BGGR but '"), std::string::npos) << m;
}

TEST_F(HdrPipeline, AFlatFieldedFlatIsRefused) {
  const HdrMergeResult r = hdr_merge(raw_, black_, flat_, {});
  write_mosaic(dir_ / "ff.exr", r.image, r.info);
  const std::string m = message_of([&] { hdr_merge(raw_, black_, dir_ / "ff.exr", {}); });
  EXPECT_NE(m.find("is itself flat-fielded"), std::string::npos) << m;
}

TEST_F(HdrPipeline, MosaicsWithoutALayoutAreRefused) {
  exr::Image e(4, 4, 1);
  exr::write(dir_ / "nocfa.exr", e);
  EXPECT_NE(message_of([&] {
              hdr_merge(raw_, {}, dir_ / "nocfa.exr", {});
            }).find("has no 'cfa' attribute"),
            std::string::npos);
  e.attributes["cfa"] = "XYZW";
  exr::write(dir_ / "badcfa.exr", e);
  EXPECT_NE(message_of([&] {
              read_mosaic(dir_ / "badcfa.exr", nullptr);
            }).find("badcfa.exr': unknown colour filter layout 'XYZW'"),
            std::string::npos);
  exr::Image rgb(4, 4, 3);
  exr::write(dir_ / "rgb.exr", rgb);
  EXPECT_NE(message_of([&] { read_mosaic(dir_ / "rgb.exr", nullptr); }).find("has 3 channels"),
            std::string::npos);
}

TEST_F(HdrPipeline, BrokenRawFilesAreErrors) {
  const synth::SynthOptions o = camera("grid-0-0", 4);
  synth::write_raw_unchecked(dir_ / "rgbw.h5", synth::synth_bracket(o), "RGBW");
  std::string m = message_of([&] { hdr_merge(dir_ / "rgbw.h5", {}, {}, {}); });
  EXPECT_NE(m.find("rgbw.h5': unknown colour filter layout 'RGBW'"), std::string::npos) << m;
  // /exposure_s one entry short of the frames: the frames do not match their exposures.
  synth::write_raw_unchecked(dir_ / "short.h5", synth::synth_bracket(o), "BGGR", true);
  m = message_of([&] { hdr_merge(dir_ / "short.h5", {}, {}, {}); });
  EXPECT_NE(m.find("short.h5"), std::string::npos) << m;
  EXPECT_NE(m.find("exposure_s"), std::string::npos) << m;
  // Cut short.
  const std::string bytes = io::read_file(raw_);
  io::write_file_atomic(dir_ / "cut.h5", std::string_view(bytes).substr(0, bytes.size() / 2));
  m = message_of([&] { hdr_merge(dir_ / "cut.h5", {}, {}, {}); });
  EXPECT_NE(m.find("cut.h5"), std::string::npos) << m;
  // A black level where a raw bracket is expected, and the other way round.
  m = message_of([&] { hdr_merge(black_, {}, {}, {}); });
  EXPECT_NE(m.find("is not a raw bracket"), std::string::npos) << m;
  m = message_of([&] { hdr_merge(raw_, raw_, {}, {}); });
  EXPECT_NE(m.find("is not a black level"), std::string::npos) << m;
}

TEST(DynamicRange, UsesPositiveFiniteValues) {
  HdrImage img;
  img.width = 1000;
  img.height = 1;
  for (int i = 0; i < 1000; ++i) img.pixels.push_back(float(i + 1));
  img.pixels[0] = 0;
  img.pixels[1] = -5;
  img.pixels[2] = std::numeric_limits<float>::infinity();
  const DynamicRange r = dynamic_range(img);
  EXPECT_EQ(r.positive, 997u);
  EXPECT_EQ(r.min_positive, 4);
  EXPECT_EQ(r.max, 1000);
  EXPECT_EQ(r.ratio(), 250);
  EXPECT_EQ(r.p_low, 4);      // rank ceil(0.997) = 1
  EXPECT_EQ(r.p_high, 1000);  // rank ceil(996.003) = 997
  img.pixels.assign(1000, 0);
  EXPECT_EQ(dynamic_range(img).ratio(), 0);
}

}  // namespace
}  // namespace tl::hdr
