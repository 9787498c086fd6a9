#include "io/h5.h"
#include "io/h5_memory.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdint>
#include <fstream>
#include <iterator>
#include <functional>
#include <string>
#include <thread>
#include <type_traits>
#include <vector>

#include "io/atomic.h"
#include "util/error.h"
#include "support/test_util.h"

#if defined(__SANITIZE_ADDRESS__)
#include <sanitizer/lsan_interface.h>
#endif

namespace tl::h5 {
namespace {

using ::testing::HasSubstr;

// Distinct values that every element type holds exactly; fractional for floating point, so a
// float read back as an integer type would show.
template <class T>
T value_at(std::size_t i) {
  const auto v = static_cast<T>(i % 251);
  if constexpr (std::is_floating_point_v<T>) return v + T(0.25);
  return v;
}

template <class T>
std::vector<T> values(std::size_t n, std::size_t first = 0) {
  std::vector<T> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = value_at<T>(first + i);
  return v;
}

// The message of the tl::Error `f` throws; a failure when it throws none.
using test_support::error_message;

void overwrite(const fs::path& p, std::uintmax_t offset, const std::string& bytes) {
  std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(offset));
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(f.good());
}

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p) << text;
}

class H5Test : public test_support::TempDirTest {
 protected:

  // A small float32 [rows, 4, 3] dataset "/x" with chunks of `chunk_rows` rows.
  fs::path write_small(const std::string& name, std::size_t rows = 40, std::size_t chunk_rows = 8) {
    const fs::path p = dir_ / name;
    File f = File::create(p);
    Dataset d = f.create_dataset("/x", DType::kFloat32, {rows, 4, 3}, {.chunk_rows = chunk_rows});
    d.write_all<float>(values<float>(d.size()));
    d.set("units", "W");
    f.set("tool", "h5_test");
    f.close();
    return p;
  }

};

using H5Dataset = H5Test;
using H5Attributes = H5Test;
using H5Errors = H5Test;
using H5Files = H5Test;

TEST(H5Names, DtypeNamesAreTheManifestNames) {
  EXPECT_STREQ(dtype_name(DType::kFloat32), "float32");
  EXPECT_STREQ(dtype_name(DType::kFloat64), "float64");
  EXPECT_STREQ(dtype_name(DType::kUInt16), "uint16");
  EXPECT_STREQ(dtype_name(DType::kUInt8), "uint8");
  EXPECT_STREQ(dtype_name(DType::kInt32), "int32");
  EXPECT_EQ(dtype_of<std::uint16_t>(), DType::kUInt16);
}

TEST(H5Names, ShapeStringListsExtents) {
  EXPECT_EQ(shape_string({128, 128, 39, 39, 3}), "[128, 128, 39, 39, 3]");
  EXPECT_EQ(shape_string({7}), "[7]");
  EXPECT_EQ(shape_string({}), "[]");
}

template <class T>
void round_trip(const fs::path& p) {
  const Shape shape = {6, 5, 3};
  {
    File f = File::create(p);
    Dataset d = f.create_dataset("/data", dtype_of<T>(), shape);
    d.write_all<T>(values<T>(90));
    f.close();
  }
  const File f = File::open(p);
  const Dataset d = f.dataset("/data");
  EXPECT_EQ(d.name(), "/data");
  EXPECT_EQ(d.dtype(), dtype_of<T>());
  EXPECT_EQ(d.shape(), shape);
  EXPECT_EQ(d.rows(), 6u);
  EXPECT_EQ(d.row_size(), 15u);
  EXPECT_EQ(d.size(), 90u);
  EXPECT_EQ(d.read_all<T>(), values<T>(90));
}

TEST_F(H5Dataset, RoundTripsEveryDtypeIn3d) {
  round_trip<float>(dir_ / "f32.h5");
  round_trip<double>(dir_ / "f64.h5");
  round_trip<std::uint16_t>(dir_ / "u16.h5");
  round_trip<std::uint8_t>(dir_ / "u8.h5");
  round_trip<std::int32_t>(dir_ / "i32.h5");
}

TEST_F(H5Dataset, RowBlocksOfOddSizesEqualWholeReads) {
  const fs::path p = dir_ / "blocks.h5";
  const Shape shape = {53, 7, 2};
  const std::size_t row = 14;
  {
    File f = File::create(p);
    Dataset d = f.create_dataset("/x", DType::kInt32, shape, {.chunk_rows = 4});
    for (std::size_t r = 0; r < shape[0]; r += 5) {
      const std::size_t n = std::min<std::size_t>(5, shape[0] - r);
      d.write_rows<std::int32_t>(r, n, values<std::int32_t>(n * row, r * row));
    }
    f.close();
  }
  const File f = File::open(p);
  const Dataset d = f.dataset("x");
  const std::vector<std::int32_t> all = d.read_all<std::int32_t>();
  EXPECT_EQ(all, values<std::int32_t>(53 * row));
  for (std::size_t block : {1, 3, 7, 11}) {
    std::vector<std::int32_t> joined;
    for (std::size_t r = 0; r < d.rows(); r += block) {
      const std::size_t n = std::min(block, d.rows() - r);
      std::vector<std::int32_t> part(n * row);
      d.read_rows<std::int32_t>(r, n, part);
      joined.insert(joined.end(), part.begin(), part.end());
    }
    EXPECT_EQ(joined, all) << "blocks of " << block << " rows";
  }
  std::vector<std::int32_t> none;
  d.read_rows<std::int32_t>(53, 0, none);
}

TEST_F(H5Dataset, ConvertsBetweenStoredAndMemoryTypes) {
  const fs::path p = dir_ / "convert.h5";
  {
    File f = File::create(p);
    f.create_dataset("/f32", DType::kFloat32, {4, 3}).write_all<float>(values<float>(12));
    f.create_dataset("/u8", DType::kUInt8, {4, 3})
        .write_all<std::uint8_t>(values<std::uint8_t>(12));
    // Written from doubles, stored as float32.
    f.create_dataset("/narrow", DType::kFloat32, {2}).write_all<double>(std::vector{0.5, -2.25});
    f.close();
  }
  const File f = File::open(p);
  EXPECT_EQ(f.dataset("/f32").read_all<double>(), values<double>(12));
  const std::vector<std::uint8_t> u8 = values<std::uint8_t>(12);
  EXPECT_EQ(f.dataset("/u8").read_all<float>(), std::vector<float>(u8.begin(), u8.end()));
  EXPECT_EQ(f.dataset("/narrow").read_all<float>(), (std::vector{0.5f, -2.25f}));
}

TEST_F(H5Dataset, NestedNamesCreateGroups) {
  const fs::path p = dir_ / "nested.h5";
  {
    File f = File::create(p);
    f.create_dataset("a/b/c", DType::kUInt16, {3})
        .write_all<std::uint16_t>(std::vector<std::uint16_t>{1, 2, 3});
    f.create_dataset("/a/d", DType::kUInt16, {1})
        .write_all<std::uint16_t>(std::vector<std::uint16_t>{4});
    f.close();
  }
  const File f = File::open(p);
  EXPECT_TRUE(f.has_dataset("/a/b/c"));
  EXPECT_TRUE(f.has_dataset("a/d"));
  EXPECT_FALSE(f.has_dataset("/a/b")) << "a group is not a dataset";
  EXPECT_FALSE(f.has_dataset("/a/x/c"));
  EXPECT_FALSE(f.has_dataset("/a/b/c/d"));
  EXPECT_FALSE(f.has_dataset("/"));
  EXPECT_EQ(f.dataset("a/b/c").name(), "/a/b/c");
  EXPECT_EQ(f.dataset("a/b/c").read_all<std::uint16_t>(), (std::vector<std::uint16_t>{1, 2, 3}));
}

TEST_F(H5Dataset, DatasetsListsEveryDatasetSortedButNotGroupsOrSoftLinks) {
  const fs::path p = dir_ / "listing.h5";
  {
    File f = File::create(p);
    EXPECT_TRUE(f.datasets().empty());
    for (const char* name : {"/z", "/a/y", "/a/b/c", "/a/x", "/a0"})
      f.create_dataset(name, DType::kUInt8, {1});
    f.close();
  }
  {
    const Handle file(H5Fopen(p.c_str(), H5F_ACC_RDWR, H5P_DEFAULT), H5Fclose);
    ASSERT_GE(H5Lcreate_soft("/z", file.get(), "/soft", H5P_DEFAULT, H5P_DEFAULT), 0);
    ASSERT_GE(H5Lcreate_hard(file.get(), "/z", file.get(), "/a/hard", H5P_DEFAULT, H5P_DEFAULT), 0);
  }
  const File f = File::open(p);
  EXPECT_EQ(f.datasets(),
            (std::vector<std::string>{"/a/b/c", "/a/hard", "/a/x", "/a/y", "/a0", "/z"}));
}

TEST_F(H5Dataset, ChunkRowsAreClampedAndCompressionIsOptional) {
  const fs::path p = dir_ / "options.h5";
  File f = File::create(p);
  Dataset big_chunks = f.create_dataset("/a", DType::kFloat64, {3, 2}, {.chunk_rows = 100});
  big_chunks.write_all<double>(values<double>(6));
  Dataset raw = f.create_dataset("/b", DType::kFloat64, {3, 2}, {.chunk_rows = 1, .deflate = 0});
  raw.write_all<double>(values<double>(6));
  EXPECT_EQ(big_chunks.read_all<double>(), values<double>(6));
  EXPECT_EQ(raw.read_all<double>(), values<double>(6));
  f.close();
}

TEST_F(H5Dataset, RejectsRowRangesAndBuffersThatDoNotFit) {
  const File f = File::open(write_small("small.h5", 10));
  const Dataset d = f.dataset("/x");
  std::vector<float> rows2(24), rows3(36);
  EXPECT_THAT(error_message([&] { d.read_rows<float>(9, 2, rows2); }),
              HasSubstr("'/x': rows [9, 11) are out of range; it has 10 rows"));
  EXPECT_THAT(error_message([&] { d.read_rows<float>(0, 2, rows3); }),
              HasSubstr("rows [0, 2) hold 24 elements but the buffer holds 36"));
  EXPECT_THAT(error_message([&] { d.read_rows<float>(SIZE_MAX, 2, rows2); }),
              HasSubstr("out of range"));
  EXPECT_THAT(error_message([&] { d.read_rows<float>(11, 0, {}); }), HasSubstr("out of range"));
}

TEST_F(H5Dataset, RejectsShapesItCannotStore) {
  File f = File::create(dir_ / "shapes.h5");
  const auto create = [&](const std::string& name, const Shape& shape, int deflate = 4) {
    return error_message(
        [&] { f.create_dataset(name, DType::kFloat32, shape, {.deflate = deflate}); });
  };
  EXPECT_THAT(create("/s", {}), HasSubstr("shapes.h5': cannot create dataset '/s' of shape []"));
  EXPECT_THAT(create("/z", {4, 0}), HasSubstr("of shape [4, 0]: every extent must be at least 1"));
  EXPECT_THAT(create("/d", {4}, 10), HasSubstr("deflate level 10"));
  EXPECT_THAT(create("/a//b", {4}), HasSubstr("not a valid dataset name"));
  f.create_dataset("/once", DType::kFloat32, {4});
  EXPECT_THAT(create("once", {4}), HasSubstr("already has '/once'"));
}

TEST_F(H5Dataset, RequireAcceptsMatchesAndWildcards) {
  const File f = File::open(write_small("req.h5", 10));
  const Dataset d = f.dataset("/x");
  EXPECT_NO_THROW(d.require(DType::kFloat32, {10, 4, 3}));
  EXPECT_NO_THROW(d.require(DType::kFloat32, {0, 4, 3}));
  EXPECT_NO_THROW(d.require(DType::kFloat32, {0, 0, 0}));
}

TEST_F(H5Dataset, RequireRejectsOtherDtypeRankOrExtent) {
  const File f = File::open(write_small("req.h5", 10));
  const Dataset d = f.dataset("/x");
  EXPECT_THROW(d.require(DType::kFloat64, {10, 4, 3}), tl::Error);
  const auto require = [&](DType dtype, const Shape& shape) {
    return error_message([&] { d.require(dtype, shape); });
  };
  EXPECT_THAT(require(DType::kUInt16, {0, 4, 3}),
              HasSubstr("req.h5' dataset '/x' is float32 [10, 4, 3], expected uint16 [0, 4, 3] "
                        "(0 = any)"));
  EXPECT_THAT(require(DType::kFloat32, {10, 12}), HasSubstr("expected float32 [10, 12];"));
  EXPECT_THAT(require(DType::kFloat32, {0, 4, 2}), HasSubstr("expected float32 [0, 4, 2]"));
}

TEST_F(H5Dataset, UnsupportedStoredTypeIsNamed) {
  const fs::path p = dir_ / "int64.h5";
  {
    const Handle file(H5Fcreate(p.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    const hsize_t dims[1] = {2};
    const Handle space(H5Screate_simple(1, dims, nullptr), H5Sclose);
    const Handle d(H5Dcreate2(file.get(), "/big", H5T_STD_I64LE, space.get(), H5P_DEFAULT,
                              H5P_DEFAULT, H5P_DEFAULT),
                   H5Dclose);
    ASSERT_TRUE(d);
  }
  const File f = File::open(p);
  EXPECT_THAT(error_message([&] { f.dataset("/big"); }),
              HasSubstr("int64.h5' dataset '/big' holds int64 elements, which are not supported"));
}

TEST_F(H5Dataset, LargerThanTheChunkCacheStreamsInRowBlocks) {
  // 64 MiB of float32 in 1 MiB chunks of 64 rows, through a 4 MiB chunk cache, in blocks
  // that straddle chunk boundaries.
  const fs::path p = dir_ / "big.h5";
  const Shape shape = {4096, 64, 64};
  const std::size_t row = 64 * 64;
  {
    File f = File::create(p);
    Dataset d = f.create_dataset("/big", DType::kFloat32, shape);
    for (std::size_t r = 0; r < shape[0]; r += 100) {
      const std::size_t n = std::min<std::size_t>(100, shape[0] - r);
      d.write_rows<float>(r, n, values<float>(n * row, r * row));
    }
    f.close();
  }
  const File f = File::open(p);
  const Dataset d = f.dataset("/big");
  ASSERT_EQ(d.shape(), shape);
  std::vector<float> part;
  for (std::size_t r = 0; r < d.rows(); r += 77) {
    const std::size_t n = std::min<std::size_t>(77, d.rows() - r);
    part.resize(n * row);
    d.read_rows<float>(r, n, part);
    ASSERT_EQ(part, values<float>(n * row, r * row)) << "rows from " << r;
  }
}

// The cache settings of the one dataset open in this process.
void open_dataset_cache(std::size_t* slots, std::size_t* bytes) {
  ASSERT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_DATASET), 1);
  hid_t id = H5I_INVALID_HID;
  ASSERT_EQ(H5Fget_obj_ids(H5F_OBJ_ALL, H5F_OBJ_DATASET, 1, &id), 1);
  const Handle dapl(H5Dget_access_plist(id), H5Pclose);
  double w0 = 0;
  ASSERT_GE(H5Pget_chunk_cache(dapl.get(), slots, bytes, &w0), 0);
}

TEST_F(H5Dataset, ChunkCacheHoldsFourChunks) {
  // 64 rows of 8 KiB: 512 KiB chunks, so the 1 MiB minimum does not hide the factor.
  const fs::path p = dir_ / "cache.h5";
  const std::size_t chunk_bytes = 64 * 2048 * 4;
  std::size_t slots = 0, bytes = 0;
  {
    File f = File::create(p);
    const Dataset d = f.create_dataset("/x", DType::kFloat32, {200, 2048}, {.chunk_rows = 64});
    open_dataset_cache(&slots, &bytes);
    EXPECT_EQ(bytes, 4 * chunk_bytes);
    EXPECT_EQ(slots, 12421u);
  }
  const File f = File::open(p);
  const Dataset d = f.dataset("/x");
  open_dataset_cache(&slots, &bytes);
  EXPECT_EQ(bytes, 4 * chunk_bytes);
  EXPECT_EQ(slots, 12421u);
}

// Attributes ------------------------------------------------------------------------------

void set_every_kind(Attributes& a) {
  a.set("text", "Grüße, 光");
  a.set("empty_text", "");
  a.set("literal", "c string");
  a.set("real", 0.1);
  a.set("integer", std::int64_t{-9007199254740993});
  a.set("small", 7);
  a.set("reals", std::vector{1.5, -2.0, 1e300});
  a.set("integers", std::vector<std::int64_t>{1, -2, INT64_MAX});
}

void expect_every_kind(const Attributes& a) {
  EXPECT_EQ(a.get_string("text"), "Grüße, 光");
  EXPECT_EQ(a.get_string("empty_text"), "");
  EXPECT_EQ(a.get_string("literal"), "c string");
  EXPECT_EQ(a.get_double("real"), 0.1);
  EXPECT_EQ(a.get_int("integer"), -9007199254740993);
  EXPECT_EQ(a.get_int("small"), 7);
  EXPECT_EQ(a.get_doubles("reals"), (std::vector{1.5, -2.0, 1e300}));
  EXPECT_EQ(a.get_ints("integers"), (std::vector<std::int64_t>{1, -2, INT64_MAX}));
  EXPECT_TRUE(a.has("text"));
  EXPECT_FALSE(a.has("nothing"));
}

TEST_F(H5Attributes, EveryKindRoundTripsOnFileAndDataset) {
  const fs::path p = dir_ / "attrs.h5";
  {
    File f = File::create(p);
    Dataset d = f.create_dataset("/x", DType::kUInt8, {2});
    set_every_kind(f);
    set_every_kind(d);
    f.close();
  }
  const File f = File::open(p);
  expect_every_kind(f);
  expect_every_kind(f.dataset("/x"));
}

TEST_F(H5Attributes, NamesListsEveryAttributeSorted) {
  const fs::path p = dir_ / "names.h5";
  {
    File f = File::create(p);
    Dataset d = f.create_dataset("/x", DType::kUInt8, {2});
    f.create_dataset("/bare", DType::kUInt8, {2});
    set_every_kind(f);
    d.set("zeta", 1);
    d.set("alpha", "a");
    f.close();
  }
  const File f = File::open(p);
  EXPECT_EQ(f.names(), (std::vector<std::string>{"empty_text", "integer", "integers", "literal",
                                                 "real", "reals", "small", "text"}));
  EXPECT_EQ(f.dataset("/x").names(), (std::vector<std::string>{"alpha", "zeta"}));
  EXPECT_TRUE(f.dataset("/bare").names().empty());
}

TEST_F(H5Attributes, LargeAndEmptyArrays) {
  const fs::path p = dir_ / "arrays.h5";
  // 160 KiB: more than fits in an object header, so it needs the 1.8 format's dense storage.
  const std::vector<double> large = values<double>(20000);
  {
    File f = File::create(p);
    f.set("large", large);
    f.set("no_reals", std::vector<double>{});
    f.set("no_ints", std::vector<std::int64_t>{});
    f.close();
  }
  const File f = File::open(p);
  EXPECT_EQ(f.get_doubles("large"), large);
  EXPECT_TRUE(f.get_doubles("no_reals").empty());
  EXPECT_TRUE(f.get_ints("no_ints").empty());
}

TEST_F(H5Attributes, SetReplacesAnExistingAttribute) {
  const fs::path p = dir_ / "replace.h5";
  {
    File f = File::create(p);
    f.set("v", 1.5);
    f.set("v", "now a string");
    f.set("w", std::vector<std::int64_t>{1, 2, 3});
    f.set("w", std::vector<std::int64_t>{4});
    f.close();
  }
  const File f = File::open(p);
  EXPECT_EQ(f.get_string("v"), "now a string");
  EXPECT_EQ(f.get_ints("w"), std::vector<std::int64_t>{4});
}

TEST_F(H5Attributes, AFileWrittenAtATemporaryIsNamedByItsDestination) {
  File f = File::create(dir_ / ".m.h5.tmp-1-abc", "out/m.h5");
  EXPECT_THAT(error_message([&] { f.get_int("terms"); }),
              HasSubstr("'out/m.h5' has no attribute 'terms'"));
  EXPECT_EQ(f.path(), dir_ / ".m.h5.tmp-1-abc");
  f.close();
}

TEST_F(H5Attributes, NarrowedIntegersAreCheckedAgainstTheirRange) {
  const fs::path p = dir_ / "narrow.h5";
  {
    File f = File::create(p);
    f.set("width", std::int64_t{1} << 40);
    f.set("depth", 12);
    f.set("roi", std::vector<std::int64_t>{0, -3, INT32_MAX, std::int64_t{INT32_MIN} - 1});
    f.set("whole", 7.0);
    f.close();
  }
  const File f = File::open(p);
  EXPECT_EQ(f.get_int32("depth", 1, 16), 12);
  EXPECT_EQ(f.get_int32("whole"), 7);
  EXPECT_THAT(error_message([&] { f.get_int32("width"); }),
              HasSubstr("attribute 'width' holds 1099511627776, outside -2147483648..2147483647"));
  EXPECT_THAT(error_message([&] { f.get_int32("depth", 1, 8); }),
              HasSubstr("attribute 'depth' holds 12, outside 1..8"));
  EXPECT_THAT(error_message([&] { f.get_int32s("roi"); }), HasSubstr("holds -2147483649"));
  EXPECT_THAT(error_message([&] { f.get_int32s("roi", 0); }), HasSubstr("holds -3, outside 0.."));
}

TEST_F(H5Attributes, MissingOrWrongKindThrowsNamingTheOwner) {
  const File f = File::open(write_small("kinds.h5"));
  const Dataset d = f.dataset("/x");
  EXPECT_THROW(f.get_string("nothing"), tl::Error);
  EXPECT_THAT(error_message([&] { f.get_double("nothing"); }),
              HasSubstr("kinds.h5' has no attribute 'nothing'"));
  EXPECT_THAT(error_message([&] { d.get_int("nothing"); }),
              HasSubstr("kinds.h5' dataset '/x' has no attribute 'nothing'"));
  EXPECT_THAT(error_message([&] { d.get_double("units"); }),
              HasSubstr("kinds.h5' dataset '/x' attribute 'units' is of type string, expected a "
                        "number"));
  EXPECT_THAT(error_message([&] { f.get_ints("tool"); }), HasSubstr("expected a number"));
}

TEST_F(H5Attributes, NumbersConvertBetweenKinds) {
  const fs::path p = dir_ / "numbers.h5";
  {
    File f = File::create(p);
    f.set("int", 3);
    f.set("whole", 3.0);
    f.set("half", 2.5);
    f.set("one", std::vector{4.5});
    f.set("three", std::vector{1.0, 2.0, 3.0});
    f.close();
  }
  const File f = File::open(p);
  EXPECT_EQ(f.get_double("int"), 3.0);
  EXPECT_EQ(f.get_int("whole"), 3);
  EXPECT_EQ(f.get_double("one"), 4.5);
  EXPECT_EQ(f.get_ints("three"), (std::vector<std::int64_t>{1, 2, 3}));
  EXPECT_EQ(f.get_doubles("int"), std::vector{3.0});
  EXPECT_THAT(error_message([&] { f.get_int("half"); }),
              HasSubstr("attribute 'half' holds 2.5, expected an integer"));
  EXPECT_THAT(error_message([&] { f.get_double("three"); }),
              HasSubstr("attribute 'three' holds 3 values, expected one"));
  EXPECT_THAT(error_message([&] { f.get_string("int"); }),
              HasSubstr("attribute 'int' is of type int64, expected a string"));
}

// As h5py (numpy "S" strings) and MATLAB write them.
void set_fixed_string(hid_t owner, const char* name, const std::string& bytes, H5T_str_t pad) {
  const Handle type(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(type.get(), bytes.size());
  H5Tset_strpad(type.get(), pad);
  const Handle space(H5Screate(H5S_SCALAR), H5Sclose);
  const Handle attr(H5Acreate2(owner, name, type.get(), space.get(), H5P_DEFAULT, H5P_DEFAULT),
                    H5Aclose);
  ASSERT_GE(H5Awrite(attr.get(), type.get(), bytes.data()), 0);
}

TEST_F(H5Attributes, ReadsFixedLengthStrings) {
  const fs::path p = dir_ / "fixed.h5";
  {
    const Handle file(H5Fcreate(p.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
    set_fixed_string(file.get(), "nullterm", std::string("abc\0\0", 5), H5T_STR_NULLTERM);
    set_fixed_string(file.get(), "nullpad", "exactly", H5T_STR_NULLPAD);
    set_fixed_string(file.get(), "spacepad", "matlab   ", H5T_STR_SPACEPAD);
  }
  const File f = File::open(p);
  EXPECT_EQ(f.get_string("nullterm"), "abc");
  EXPECT_EQ(f.get_string("nullpad"), "exactly");
  EXPECT_EQ(f.get_string("spacepad"), "matlab");
}

// Damaged and wrong files -----------------------------------------------------------------

TEST_F(H5Errors, MissingFile) {
  const fs::path p = dir_ / "missing.h5";
  EXPECT_THROW(File::open(p), tl::Error);
  EXPECT_THAT(error_message([&] { File::open(p); }), HasSubstr("missing.h5' does not exist"));
  EXPECT_THAT(error_message([&] { File::open(dir_); }), HasSubstr("is a folder"));
  EXPECT_THAT(error_message([&] { File::create(dir_ / "no" / "such" / "folder.h5"); }),
              HasSubstr("cannot create '" + (dir_ / "no/such/folder.h5").string() + "'"));
}

TEST_F(H5Errors, MissingDataset) {
  const File f = File::open(write_small("nodata.h5"));
  EXPECT_THROW(f.dataset("/responses"), tl::Error);
  const std::string m = error_message([&] { f.dataset("responses"); });
  EXPECT_THAT(m, HasSubstr("nodata.h5' has no dataset '/responses'"));
  EXPECT_THAT(m, HasSubstr("; check that this is the right file"));
  EXPECT_THAT(error_message([&] { f.dataset("/x/y"); }), HasSubstr("has no dataset '/x/y'"));
}

TEST_F(H5Errors, TruncatedFiles) {
  const fs::path good = write_small("whole.h5", 400);
  const auto size = fs::file_size(good);
  for (std::uintmax_t cut : {size / 2, std::uintmax_t{100}, size - 1, std::uintmax_t{8}}) {
    const fs::path p = dir_ / ("cut-" + std::to_string(cut) + ".h5");
    fs::copy_file(good, p);
    fs::resize_file(p, cut);
    const std::string m = error_message([&] {
      const File f = File::open(p);
      f.dataset("/x").read_all<float>();
    });
    EXPECT_THAT(m, HasSubstr(p.filename().string())) << cut << " bytes";
    // Once the superblock (48 bytes in the 1.8 format) is whole, HDF5 sees that the file is
    // shorter than it records.
    if (cut >= 100) {
      EXPECT_THAT(m, HasSubstr("is truncated")) << cut << " bytes";
    }
  }
}

TEST_F(H5Errors, CorruptedChunkFailsToReadButOtherChunksRead) {
  const fs::path p = write_small("chunk.h5", 40, 8);
  haddr_t addr = 0;
  hsize_t bytes = 0;
  {
    const Handle file(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    const Handle d(H5Dopen2(file.get(), "/x", H5P_DEFAULT), H5Dclose);
    const Handle space(H5Dget_space(d.get()), H5Sclose);
    hsize_t offset[3];
    unsigned filters = 0;
    ASSERT_GE(H5Dget_chunk_info(d.get(), space.get(), 2, offset, &filters, &addr, &bytes), 0);
    ASSERT_EQ(offset[0], 16u);
    ASSERT_GT(bytes, 32u);
  }
  overwrite(p, addr + bytes / 2 - 8, std::string(16, '\x5a'));

  const File f = File::open(p);
  const Dataset d = f.dataset("/x");
  std::vector<float> first(16 * 12);
  d.read_rows<float>(0, 16, first);
  EXPECT_EQ(first, values<float>(16 * 12));
  EXPECT_THROW(d.read_all<float>(), tl::Error);
  const std::string m =
      error_message([&] { d.read_rows<float>(10, 10, std::span(first).first(120)); });
  EXPECT_THAT(m, HasSubstr("chunk.h5' dataset '/x': cannot read rows [10, 20)"));
  EXPECT_THAT(m, HasSubstr("damaged"));
}

TEST_F(H5Errors, CorruptedMetadataIsReportedNotMisread) {
#if defined(__SANITIZE_ADDRESS__)
  // HDF5 1.10.8 leaks an object header whose checksum fails. It may reuse a block from its
  // free lists for it, so empty those first and ignore what this test allocates.
  H5garbage_collect();
  const __lsan::ScopedDisabler hdf5_leaks;
#endif
  const fs::path p = write_small("header.h5");
  haddr_t addr = 0;
  {
    const Handle file(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    H5O_info_t info;
    ASSERT_GE(H5Oget_info_by_name2(file.get(), "/x", &info, H5O_INFO_BASIC, H5P_DEFAULT), 0);
    addr = info.addr;
  }
  overwrite(p, addr + 8, std::string(8, '\x5a'));
  const std::string m = error_message([&] {
    const File f = File::open(p);
    f.dataset("/x");
  });
  EXPECT_THAT(m, HasSubstr("header.h5': cannot open '/x'"));
  EXPECT_THAT(m, HasSubstr("checksum"));
}

TEST_F(H5Errors, CorruptedMetadataStopsTheDatasetListing) {
#if defined(__SANITIZE_ADDRESS__)
  H5garbage_collect();  // as in CorruptedMetadataIsReportedNotMisread
  const __lsan::ScopedDisabler hdf5_leaks;
#endif
  const fs::path p = write_small("listing.h5");
  haddr_t addr = 0;
  {
    const Handle file(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    H5O_info_t info;
    ASSERT_GE(H5Oget_info_by_name2(file.get(), "/x", &info, H5O_INFO_BASIC, H5P_DEFAULT), 0);
    addr = info.addr;
  }
  overwrite(p, addr + 8, std::string(8, '\x5a'));
  const std::string m = error_message([&] { File::open(p).datasets(); });
  EXPECT_THAT(m, HasSubstr("listing.h5': cannot list its datasets"));
  EXPECT_THAT(m, HasSubstr("damaged"));
}

TEST_F(H5Errors, ZeroByteFile) {
  const fs::path p = dir_ / "zero.h5";
  write_text(p, "");
  EXPECT_THROW(File::open(p), tl::Error);
  EXPECT_THAT(error_message([&] { File::open(p); }), HasSubstr("zero.h5' is empty (0 bytes)"));
}

TEST_F(H5Errors, TextFile) {
  const fs::path p = dir_ / "notes.h5";
  write_text(p, "these are not the responses you are looking for\n");
  EXPECT_THROW(File::open(p), tl::Error);
  EXPECT_THAT(error_message([&] { File::open(p); }), HasSubstr("notes.h5' is not an HDF5 file"));
}

TEST_F(H5Errors, ReadOnlyFileRejectsWrites) {
  File f = File::open(write_small("ro.h5"));
  Dataset d = f.dataset("/x");
  EXPECT_THAT(error_message([&] { f.set("a", 1.0); }),
              HasSubstr("ro.h5': cannot write attribute 'a': the file is open read-only"));
  EXPECT_THAT(error_message([&] { d.set("a", 1.0); }), HasSubstr("open read-only"));
  EXPECT_THAT(error_message([&] { f.create_dataset("/y", DType::kUInt8, {1}); }),
              HasSubstr("ro.h5': cannot create dataset '/y': the file is open read-only"));
  EXPECT_THAT(error_message([&] { d.write_rows<float>(0, 1, values<float>(12)); }),
              HasSubstr("ro.h5' dataset '/x': cannot write rows [0, 1): the file is open "
                        "read-only"));
  f.close();
}

TEST_F(H5Errors, ClosedFileRejectsUse) {
  File f = File::create(dir_ / "closed.h5");
  f.close();
  f.close();
  EXPECT_THAT(error_message([&] { f.dataset("/x"); }), HasSubstr("closed.h5' is already closed"));
  EXPECT_THROW(f.get_double("a"), tl::Error);
}

TEST_F(H5Errors, OtherThreadsDoNotPrintHdf5Errors) {
  const fs::path p = write_small("thread.h5");
  fs::resize_file(p, fs::file_size(p) / 2);
  ::testing::internal::CaptureStderr();
  std::string m;
  std::thread([&] { m = error_message([&] { File::open(p); }); }).join();
  EXPECT_EQ(::testing::internal::GetCapturedStderr(), "");
  EXPECT_THAT(m, HasSubstr("is truncated"));
}

// Files -------------------------------------------------------------------------------------

void write_fixture(const fs::path& p, float offset) {
  File f = File::create(p);
  Dataset d = f.create_dataset("/group/sub/x", DType::kFloat32, {30, 5});
  std::vector<float> v = values<float>(150);
  for (float& x : v) x += offset;
  d.write_all<float>(v);
  d.set("units", "counts");
  f.set("tool", "h5_test");
  f.set("gains", std::vector{1.0, 2.0});
  f.close();
}

TEST_F(H5Files, SameDataGivesSameBytes) {
  write_fixture(dir_ / "a.h5", 0);
  write_fixture(dir_ / "other.h5", 1);
  write_fixture(dir_ / "b.h5", 0);
  EXPECT_TRUE(io::same_contents(dir_ / "a.h5", dir_ / "b.h5"));
  EXPECT_FALSE(io::same_contents(dir_ / "a.h5", dir_ / "other.h5"));
}

TEST_F(H5Files, NoObjectCarriesTimestamps) {
  // Checked directly, as two files written within the same second would match anyway.
  const fs::path p = dir_ / "times.h5";
  write_fixture(p, 0);
  const Handle file(H5Fopen(p.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  for (const char* name : {"/", "/group", "/group/sub", "/group/sub/x"}) {
    H5O_info_t info;
    ASSERT_GE(H5Oget_info_by_name2(file.get(), name, &info, H5O_INFO_TIME, H5P_DEFAULT), 0);
    EXPECT_EQ(info.ctime, 0) << name;
    EXPECT_EQ(info.mtime, 0) << name;
    EXPECT_EQ(info.atime, 0) << name;
    EXPECT_EQ(info.btime, 0) << name;
  }
}

TEST_F(H5Files, WritesThroughAtomicFile) {
  const fs::path dest = dir_ / "out.h5";
  for (int pass = 0; pass < 2; ++pass) {
    io::AtomicFile tmp(dest);
    {
      File f = File::create(tmp.temp_path());
      Dataset d = f.create_dataset("/x", DType::kUInt16, {4, 2});
      d.write_all<std::uint16_t>(values<std::uint16_t>(8));
      f.close();
      // `d` outlives f.close() but not this scope: HDF5 finishes the file when it closes.
    }
    EXPECT_EQ(tmp.commit(), pass == 0 ? io::CommitResult::kWritten : io::CommitResult::kUnchanged);
  }
  const File f = File::open(dest);
  EXPECT_EQ(f.dataset("/x").read_all<std::uint16_t>(), values<std::uint16_t>(8));
  EXPECT_THAT(f.path().string(), HasSubstr("out.h5"));
}

TEST_F(H5Files, MovedFilesAndDatasetsStayUsable) {
  File f = File::create(dir_ / "moved.h5");
  Dataset d = f.create_dataset("/x", DType::kFloat32, {2});
  File g = std::move(f);
  Dataset e = std::move(d);
  e.write_all<float>(std::vector{1.0f, 2.0f});
  e.set("k", 1);
  g.set("k", 2);
  EXPECT_EQ(g.get_int("k"), 2);
  EXPECT_EQ(e.get_int("k"), 1);
  g.close();
}

TEST(H5Handle, ClosesOnResetAndMoveAssignment) {
  Handle a(H5Screate(H5S_SCALAR), H5Sclose);
  const hid_t first = a.get();
  ASSERT_GT(H5Iis_valid(first), 0);
  a = Handle(H5Screate(H5S_SCALAR), H5Sclose);
  EXPECT_EQ(H5Iis_valid(first), 0);
  const hid_t second = a.get();
  a.reset();
  EXPECT_FALSE(a);
  EXPECT_EQ(H5Iis_valid(second), 0);
  a.reset();
}

// An image in memory opens by its name through the core driver, with the checks a file on disk
// gets, and only while it is registered.
TEST_F(H5Files, MemoryImagesOpenByNameWithTheChecksOfAFile) {
  auto open_error = [](const fs::path& p) -> std::string {
    try {
      File::open(p);
      return "opened";
    } catch (const Error& e) {
      return e.what();
    }
  };
  const fs::path disk = write_small("disk.h5");
  std::ifstream in(disk, std::ios::binary);
  const std::vector<std::uint8_t> bytes{std::istreambuf_iterator<char>(in), {}};
  {
    const MemoryImage image("in-memory.h5", bytes);
    const File f = File::open("in-memory.h5");
    EXPECT_EQ(f.get_string("tool"), "h5_test");
    const std::vector<float> x = f.dataset("/x").read_all<float>();
    EXPECT_EQ(x, values<float>(40 * 4 * 3));
  }
  EXPECT_EQ(MemoryImage::find("in-memory.h5"), nullptr);
  EXPECT_THAT(open_error("in-memory.h5"), HasSubstr("does not exist"));
  auto message = [&](std::vector<std::uint8_t> b) {
    const MemoryImage image("m.h5", b);
    return open_error("m.h5");
  };
  EXPECT_THAT(message({}), HasSubstr("'m.h5' is empty (0 bytes), not an HDF5 file"));
  EXPECT_THAT(message({'{', '}'}), HasSubstr("'m.h5' is not an HDF5 file"));
  EXPECT_THAT(message({bytes.begin(), bytes.begin() + std::ptrdiff_t(bytes.size() / 2)}),
              HasSubstr("is truncated"));
}

}  // namespace
}  // namespace tl::h5
