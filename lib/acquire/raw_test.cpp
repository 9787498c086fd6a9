#include "acquire/raw.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include "io/h5.h"
#include "support/test_util.h"

namespace tl::acquire {
namespace {

namespace fs = std::filesystem;

RawBracket bracket(int e, int w, int h) {
  RawBracket b;
  b.cfa = camera::Cfa::kGRBG;
  b.bit_depth = 10;
  b.camera_model = "model";
  b.camera_serial = "42";
  b.pattern = "grid-03-04";
  for (int i = 0; i < e; ++i) {
    Frame f;
    f.width = w;
    f.height = h;
    f.exposure_s = (1 << i) / 30.0;
    f.timestamp_s = i * 0.5;
    for (int p = 0; p < w * h; ++p) f.pixels.push_back(static_cast<std::uint16_t>((p * 7 + i) % 1024));
    b.frames.push_back(std::move(f));
  }
  return b;
}

class RawTest : public test_support::TempDirTest {
 protected:
};

TEST_F(RawTest, RoundTrips) {
  const RawBracket b = bracket(3, 6, 4);
  write_raw(dir_ / "r.h5", b);
  const RawBracket r = read_raw(dir_ / "r.h5");
  EXPECT_EQ(r.cfa, camera::Cfa::kGRBG);
  EXPECT_EQ(r.bit_depth, 10);
  EXPECT_EQ(r.pattern, "grid-03-04");
  ASSERT_EQ(r.frames.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(r.frames[i].pixels, b.frames[i].pixels);
    EXPECT_DOUBLE_EQ(r.frames[i].exposure_s, b.frames[i].exposure_s);
    EXPECT_DOUBLE_EQ(r.frames[i].timestamp_s, b.frames[i].timestamp_s);
  }
  EXPECT_EQ(write_raw(dir_ / "r.h5", b), io::CommitResult::kUnchanged);
}

TEST_F(RawTest, RejectsInvalidBrackets) {
  RawBracket b = bracket(2, 6, 4);
  b.frames[1].width = 5;
  b.frames[1].pixels.resize(20);
  EXPECT_THROW(write_raw(dir_ / "r.h5", b), Error);
  b = bracket(2, 6, 4);
  b.frames[0].pixels[3] = 1024;
  EXPECT_THROW(write_raw(dir_ / "r.h5", b), Error);
  b = bracket(0, 6, 4);
  EXPECT_THROW(write_raw(dir_ / "r.h5", b), Error);
  EXPECT_FALSE(fs::exists(dir_ / "r.h5"));
}

TEST_F(RawTest, RejectsFilesOfAnotherKindOrLayout) {
  {
    io::AtomicFile out(dir_ / "x.h5");
    {
      h5::File f = h5::File::create(out.temp_path());
      f.set("schema", "raw/1");
      f.set("cfa", "RGBW");
      f.close();
    }
    out.commit();
  }
  try {
    read_raw(dir_ / "x.h5");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("unknown colour filter layout 'RGBW'"), std::string::npos);
  }
  EXPECT_THROW(read_raw(dir_ / "missing.h5"), Error);
}

}  // namespace
}  // namespace tl::acquire
