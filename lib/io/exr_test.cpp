#include "io/exr.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <random>

#include "io/atomic.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::exr {
namespace {

// Smooth, so ZIP really compresses it: OpenEXR stores a chunk raw when compression does not
// pay, and then damage to pixel bytes cannot be detected at all.
Image gradient(int w, int h, int c) {
  Image image(w, h, c);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k) image.at(x, y, k) = 0.25f * x + 1.5f * y - 3.0f * k + 0.125f;
  return image;
}

// Values a writer outside exr::write stores at absolute pixel (x, y) of channel k.
float raw_value(int x, int y, int k) {
  return x + 100.0f * y + 10000.0f * k;
}

// Writes FLOAT channels straight through OpenEXR, for files exr::write would never make.
void write_raw(const fs::path& path, Imf::Header header, const std::vector<std::string>& names) {
  const Imath::Box2i dw = header.dataWindow();
  const int w = dw.max.x - dw.min.x + 1;
  const int h = dw.max.y - dw.min.y + 1;
  std::vector<std::vector<float>> planes(names.size(), std::vector<float>(std::size_t(w) * h));
  Imf::FrameBuffer fb;
  for (std::size_t k = 0; k < names.size(); ++k) {
    header.channels().insert(names[k], Imf::Channel(Imf::FLOAT));
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        planes[k][std::size_t(y) * w + x] = raw_value(dw.min.x + x, dw.min.y + y, int(k));
    fb.insert(names[k],
              Imf::Slice::Make(Imf::FLOAT, planes[k].data(), dw, sizeof(float), sizeof(float) * w));
  }
  Imf::OutputFile file(path.c_str(), header);
  file.setFrameBuffer(fb);
  file.writePixels(h);
}

void write_bytes(const fs::path& path, const std::string& bytes) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(f.good()) << path;
}

// The message of the tl::Error read() throws; any other exception fails the test.
std::string read_error(const fs::path& path) {
  try {
    read(path);
  } catch (const Error& e) {
    EXPECT_FALSE(e.hint().empty()) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "read(" << path << ") did not throw";
  return {};
}

std::string write_error(const fs::path& path, const Image& image) {
  try {
    write(path, image);
  } catch (const Error& e) {
    EXPECT_FALSE(e.hint().empty()) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "write(" << path << ") did not throw";
  return {};
}

// Where the line offset table starts: its first entry points just past the table.
std::size_t offset_table_start(const std::string& bytes, std::size_t chunks) {
  for (std::size_t t = 8; t + 8 <= bytes.size(); ++t) {
    std::uint64_t first;
    std::memcpy(&first, bytes.data() + t, sizeof first);  // little-endian, as is the format
    if (first == t + 8 * chunks) return t;
  }
  return std::string::npos;
}

class ExrTest : public test_support::TempDirTest {
 protected:
  fs::path path(const std::string& name) const { return dir_ / name; }
  bool dir_is_empty() const { return fs::is_empty(dir_); }

 private:
};

TEST_F(ExrTest, RoundTripsOneChannelFloatExactly) {
  const Image image = gradient(16, 12, 1);
  EXPECT_EQ(write(path("y.exr"), image), io::CommitResult::kWritten);
  const Image back = read(path("y.exr"));
  EXPECT_EQ(back.width, 16);
  EXPECT_EQ(back.height, 12);
  EXPECT_EQ(back.channels, 1);
  EXPECT_EQ(back.pixels, image.pixels);
}

TEST_F(ExrTest, RoundTripsRgbFloatExactlyIncludingExtremeValues) {
  Image image = gradient(16, 12, 3);
  image.at(0, 0, 0) = 1e30f;
  image.at(1, 0, 1) = -1e-30f;
  image.at(2, 0, 2) = std::numeric_limits<float>::infinity();
  image.at(3, 0, 0) = std::numeric_limits<float>::denorm_min();
  write(path("rgb.exr"), image);
  const Image back = read(path("rgb.exr"));
  EXPECT_EQ(back.channels, 3);
  EXPECT_EQ(back.pixels, image.pixels);
}

TEST_F(ExrTest, RoundTripsNonSquareOddSizes) {
  for (auto [w, h] : {std::pair{7, 5}, {5, 7}, {1, 1}, {1, 33}, {33, 1}}) {
    SCOPED_TRACE(std::to_string(w) + "x" + std::to_string(h));
    const Image image = gradient(w, h, 3);
    write(path("odd.exr"), image);
    const Image back = read(path("odd.exr"));
    EXPECT_EQ(back.width, w);
    EXPECT_EQ(back.height, h);
    EXPECT_EQ(back.pixels, image.pixels);
    EXPECT_EQ(back.at(w - 1, h - 1, 2), image.at(w - 1, h - 1, 2));
  }
}

TEST_F(ExrTest, RoundTripsHalfWithinHalfPrecision) {
  Image image = gradient(9, 7, 3);
  for (float& v : image.pixels) v *= 1.0137f;  // off the half grid
  write(path("half.exr"), image, {.pixel_type = PixelType::kHalf});
  const Image back = read(path("half.exr"));
  ASSERT_EQ(back.pixels.size(), image.pixels.size());
  for (std::size_t i = 0; i < image.pixels.size(); ++i)
    EXPECT_NEAR(back.pixels[i], image.pixels[i], 1e-3 * std::abs(image.pixels[i])) << i;

  Imf::InputFile file(path("half.exr").c_str());
  for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it)
    EXPECT_EQ(it.channel().type, Imf::HALF) << it.name();
}

TEST_F(ExrTest, HalfOverflowBecomesInfinity) {
  Image image = gradient(2, 1, 1);
  image.at(0, 0) = 1e6f;
  image.at(1, 0) = -1e6f;
  write(path("inf.exr"), image, {.pixel_type = PixelType::kHalf});
  const Image back = read(path("inf.exr"));
  EXPECT_EQ(back.at(0, 0), std::numeric_limits<float>::infinity());
  EXPECT_EQ(back.at(1, 0), -std::numeric_limits<float>::infinity());
}

TEST_F(ExrTest, RoundTripsStringAttributes) {
  Image image = gradient(4, 3, 1);
  image.attributes = {{"cfa", "RGGB"}, {"camera", "left cam"}, {"empty", ""}};
  write(path("attr.exr"), image);
  EXPECT_EQ(read(path("attr.exr")).attributes, image.attributes);
}

TEST_F(ExrTest, WritesZipScanlineFileWithNamedChannels) {
  write(path("y.exr"), gradient(4, 3, 1));
  write(path("rgb.exr"), gradient(4, 3, 3));
  for (auto [name, channels] : {std::pair{"y.exr", "Y"}, {"rgb.exr", "BGR"}}) {
    Imf::InputFile file(path(name).c_str());
    EXPECT_EQ(file.header().compression(), Imf::ZIP_COMPRESSION);
    EXPECT_FALSE(file.header().hasTileDescription());
    std::string found;
    for (auto it = file.header().channels().begin(); it != file.header().channels().end(); ++it) {
      found += it.name();
      EXPECT_EQ(it.channel().type, Imf::FLOAT);
    }
    EXPECT_EQ(found, channels);
  }
}

TEST_F(ExrTest, SameImageGivesSameBytes) {
  Image image = gradient(20, 17, 3);
  image.attributes = {{"cfa", "RGGB"}};
  for (PixelType type : {PixelType::kFloat, PixelType::kHalf}) {
    write(path("a.exr"), image, {.pixel_type = type});
    write(path("b.exr"), image, {.pixel_type = type});
    EXPECT_TRUE(io::same_contents(path("a.exr"), path("b.exr")));
  }
}

TEST_F(ExrTest, RestatKeepsIdenticalFileAndReplacesChangedOne) {
  const fs::path p = path("r.exr");
  Image image = gradient(8, 8, 1);
  ASSERT_EQ(write(p, image), io::CommitResult::kWritten);
  const auto old_time = fs::last_write_time(p) - std::chrono::hours(1);
  fs::last_write_time(p, old_time);

  EXPECT_EQ(write(p, image), io::CommitResult::kUnchanged);
  EXPECT_EQ(fs::last_write_time(p), old_time);

  image.at(3, 3) = 42.0f;
  EXPECT_EQ(write(p, image), io::CommitResult::kWritten);
  EXPECT_NE(fs::last_write_time(p), old_time);
  EXPECT_EQ(read(p).at(3, 3), 42.0f);
}

TEST_F(ExrTest, RejectsInvalidImagesAndLeavesNoFile) {
  Image wrong_size = gradient(4, 4, 3);
  wrong_size.pixels.pop_back();
  Image negative;
  negative.width = -2;
  negative.height = 3;
  negative.channels = 1;
  const std::vector<std::pair<Image, std::string>> cases = {
      {Image(4, 4, 2), "2 channels"},  {Image(4, 4, 4), "4 channels"},
      {Image(4, 4, 0), "0 channels"},  {Image(0, 4, 1), "0x4"},
      {Image(4, 0, 3), "4x0"},         {negative, "-2x3"},
      {wrong_size, "47 pixel values"},
  };
  for (const auto& [image, expected] : cases) {
    const std::string what = write_error(path("bad.exr"), image);
    EXPECT_NE(what.find(expected), std::string::npos) << what;
    EXPECT_NE(what.find("bad.exr"), std::string::npos) << what;
  }
  EXPECT_TRUE(dir_is_empty());
}

TEST_F(ExrTest, RejectsAttributesOpenExrCannotStore) {
  Image image = gradient(4, 4, 1);
  image.attributes = {{"channels", "Y"}};
  EXPECT_NE(write_error(path("a.exr"), image).find("'channels' is reserved"), std::string::npos);
  image.attributes = {{"", "nameless"}};
  EXPECT_NE(write_error(path("a.exr"), image).find("empty name"), std::string::npos);
  EXPECT_TRUE(dir_is_empty());
}

TEST_F(ExrTest, WriteIntoMissingFolderThrows) {
  EXPECT_THROW(write(path("no/such/folder.exr"), gradient(2, 2, 1)), Error);
}

TEST_F(ExrTest, MissingFileThrowsWithHint) {
  const fs::path p = path("missing.exr");
  EXPECT_EQ(read_error(p), quote(p.string()) + " does not exist");
}

TEST_F(ExrTest, TextAndPngFilesAreNotOpenExr) {
  write_bytes(path("text.exr"), "just some text, not an image\n");
  write_bytes(path("png.exr"),
              std::string("\x89PNG\r\n\x1a\n\0\0\0\rIHDR", 16) + std::string(64, '\0'));
  for (const char* name : {"text.exr", "png.exr"}) {
    const std::string what = read_error(path(name));
    EXPECT_NE(what.find(quote(path(name).string()) + ": not an OpenEXR file or it is corrupted ("),
              std::string::npos)
        << what;
  }
}

// Found by fuzzing: an attribute whose size field claims more bytes than the file holds made
// OpenEXR allocate and read that much (5 s and gigabytes for a 16 KB file) before failing.
TEST_F(ExrTest, AnAttributeClaimingMoreThanTheFileIsRefusedAtOnce) {
  const fs::path full = path("full.exr");
  write(full, gradient(16, 16, 3));
  std::string bytes = io::read_file(full);
  // "channels\0chlist\0" then the value's 4-byte size.
  const std::size_t at = bytes.find(std::string("channels\0chlist\0", 16));
  ASSERT_NE(at, std::string::npos);
  bytes.replace(at + 16, 4, std::string("\x03\x02\x73\x61", 4));  // 1634927107 bytes
  write_bytes(path("huge.exr"), bytes);
  EXPECT_NE(read_error(path("huge.exr"))
                .find("attribute 'channels' claims 1634927107 bytes, more than the file holds"),
            std::string::npos)
      << read_error(path("huge.exr"));
}

TEST_F(ExrTest, TruncatedFilesThrow) {
  const fs::path full = path("full.exr");
  write(full, gradient(64, 80, 3));
  const std::string bytes = io::read_file(full);
  const std::size_t table = offset_table_start(bytes, 80 / 16);
  ASSERT_NE(table, std::string::npos);
  const std::size_t header_and_table = table + 8 * (80 / 16);
  for (std::size_t size :
       {std::size_t(0), std::size_t(4), std::size_t(100), table, header_and_table, bytes.size() / 2,
        bytes.size() * 9 / 10, bytes.size() - 1}) {
    SCOPED_TRACE("cut to " + std::to_string(size) + " of " + std::to_string(bytes.size()));
    write_bytes(path("cut.exr"), bytes.substr(0, size));
    EXPECT_NE(read_error(path("cut.exr")).find("not an OpenEXR file or it is corrupted"),
              std::string::npos);
  }
}

// What an interrupted non-atomic writer leaves: OpenEXR reserves the offset table with zeros
// and fills it in last. The library rebuilds the table by scanning and would read on.
TEST_F(ExrTest, FileWithoutLineOffsetsIsIncomplete) {
  const fs::path full = path("full.exr");
  write(full, gradient(64, 80, 1));
  std::string bytes = io::read_file(full);
  const std::size_t table = offset_table_start(bytes, 80 / 16);
  ASSERT_NE(table, std::string::npos);
  std::memset(bytes.data() + table, 0, 8 * (80 / 16));
  write_bytes(path("zeroed.exr"), bytes);
  EXPECT_NE(read_error(path("zeroed.exr")).find("is incomplete"), std::string::npos);
  write_bytes(path("zeroed_cut.exr"), bytes.substr(0, bytes.size() / 2));
  EXPECT_NE(read_error(path("zeroed_cut.exr")).find("is incomplete"), std::string::npos);
}

TEST_F(ExrTest, DamagedCompressedDataThrows) {
  const fs::path full = path("full.exr");
  write(full, gradient(64, 80, 3));
  std::string bytes = io::read_file(full);
  for (std::size_t i = 0; i < 16; ++i) bytes[bytes.size() / 2 + i] ^= 0x5a;
  write_bytes(path("damaged.exr"), bytes);
  EXPECT_NE(read_error(path("damaged.exr")).find("not an OpenEXR file or it is corrupted"),
            std::string::npos);
}

// Damage anywhere must never crash or escape as anything but tl::Error. A few hits land where
// nothing checks them (an attribute value, say) and read as a valid image.
TEST_F(ExrTest, RandomDamageThrowsErrorOrReadsButNeverCrashes) {
  const fs::path full = path("full.exr");
  write(full, gradient(64, 80, 3));
  const std::string bytes = io::read_file(full);
  std::mt19937 gen(20240601);
  int thrown = 0;
  const int trials = 200;
  for (int t = 0; t < trials; ++t) {
    std::string damaged = bytes;
    const std::size_t at = gen() % (damaged.size() - 16);
    for (std::size_t i = 0; i < 16; ++i) damaged[at + i] = static_cast<char>(gen());
    write_bytes(path("damaged.exr"), damaged);
    try {
      const Image image = read(path("damaged.exr"));
      EXPECT_EQ(image.pixels.size(), std::size_t(image.width) * image.height * image.channels);
    } catch (const Error&) {
      ++thrown;
    }
  }
  EXPECT_GT(thrown, trials * 3 / 4);
}

TEST_F(ExrTest, RejectsOtherChannelSetsNamingThem) {
  const std::vector<std::pair<std::vector<std::string>, std::string>> cases = {
      {{"R", "G", "B", "A"}, "has channels A, B, G, R, not Y or R, G, B"},
      {{"R", "G"}, "has channels G, R,"},
      {{"Y", "R", "G", "B"}, "has channels B, G, R, Y,"},
      {{"Z"}, "has channels Z,"},
  };
  for (const auto& [names, expected] : cases) {
    write_raw(path("other.exr"), Imf::Header(4, 3), names);
    const std::string what = read_error(path("other.exr"));
    EXPECT_NE(what.find(expected), std::string::npos) << what;
  }
}

TEST_F(ExrTest, RejectsSubsampledChannels) {
  Imf::Header header(4, 4);
  header.channels().insert("Y", Imf::Channel(Imf::FLOAT, 2, 2));
  std::vector<float> plane(4, 1.0f);
  Imf::FrameBuffer fb;
  fb.insert("Y", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(plane.data()), sizeof(float),
                            2 * sizeof(float), 2, 2));
  {
    Imf::OutputFile file(path("sub.exr").c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(4);
  }
  EXPECT_NE(read_error(path("sub.exr")).find("'Y' is subsampled"), std::string::npos);
}

TEST_F(ExrTest, HonoursDataWindowAwayFromOrigin) {
  Imf::Header header(Imath::Box2i({0, 0}, {31, 31}), Imath::Box2i({10, 20}, {16, 24}));
  write_raw(path("window.exr"), header, {"R", "G", "B"});
  const Image image = read(path("window.exr"));
  ASSERT_EQ(image.width, 7);
  ASSERT_EQ(image.height, 5);
  ASSERT_EQ(image.channels, 3);
  for (int y = 0; y < 5; ++y)
    for (int x = 0; x < 7; ++x)
      for (int k = 0; k < 3; ++k) EXPECT_EQ(image.at(x, y, k), raw_value(10 + x, 20 + y, k));
}

TEST_F(ExrTest, ReadsUintChannelAsFloat) {
  Imf::Header header(3, 2);
  header.channels().insert("Y", Imf::Channel(Imf::UINT));
  std::vector<std::uint32_t> plane = {0, 1, 2, 1000, 65536, 16777216};
  Imf::FrameBuffer fb;
  fb.insert("Y", Imf::Slice(Imf::UINT, reinterpret_cast<char*>(plane.data()), sizeof(std::uint32_t),
                            3 * sizeof(std::uint32_t)));
  {
    Imf::OutputFile file(path("uint.exr").c_str(), header);
    file.setFrameBuffer(fb);
    file.writePixels(2);
  }
  const Image image = read(path("uint.exr"));
  EXPECT_EQ(image.pixels, (std::vector<float>{0, 1, 2, 1000, 65536, 16777216}));
}

}  // namespace
}  // namespace tl::exr
