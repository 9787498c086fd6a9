#include "cli/parse.h"

#include <gtest/gtest.h>

#include "util/error.h"

namespace tl::cli {
namespace {

TEST(Parse, IntegersMustBeWholeStringsInRange) {
  EXPECT_EQ(parse_int("21", "--spacing", 1, 100), 21);
  EXPECT_EQ(parse_int("-3", "--x", -5, 5), -3);
  for (const char* bad : {"abc", "1.5", "21x", "", " 3", "3 ", "0x10", "+", "1e3"})
    EXPECT_THROW(parse_int(bad, "--spacing", -100, 100), UsageError) << bad;
  EXPECT_THROW(parse_int("101", "--spacing", 1, 100), UsageError);
  EXPECT_THROW(parse_int("99999999999999999999", "--spacing", 1, 100), UsageError);
}

TEST(Parse, ErrorsNameTheOptionAndTheText) {
  try {
    parse_int("1.5x", "--spacing", 1, 100);
    FAIL();
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("--spacing"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("'1.5x'"), std::string::npos);
  }
}

TEST(Parse, DoublesAreStrictAndFinite) {
  EXPECT_DOUBLE_EQ(parse_double("0.25", "--a"), 0.25);
  EXPECT_DOUBLE_EQ(parse_double("-1e-3", "--a"), -1e-3);
  for (const char* bad : {"abc", "1.5x", "", "nan", "inf", "-inf", "1,5", "1e999"})
    EXPECT_THROW(parse_double(bad, "--a"), UsageError) << bad;
}

TEST(Parse, Uint64AndBool) {
  EXPECT_EQ(parse_uint64("18446744073709551615", "--seed"), 18446744073709551615ull);
  EXPECT_THROW(parse_uint64("-1", "--seed"), UsageError);
  EXPECT_THROW(parse_uint64("18446744073709551616", "--seed"), UsageError);
  EXPECT_TRUE(parse_bool("true", "--f"));
  EXPECT_FALSE(parse_bool("0", "--f"));
  EXPECT_THROW(parse_bool("maybe", "--f"), UsageError);
}

TEST(Parse, SizesAndRects) {
  EXPECT_EQ(parse_size("1024x768", "--projector"), (Size{1024, 768}));
  for (const char* bad : {"1024", "1024x", "x768", "1024x768x2", "0x768", "-4x4", "ax4"})
    EXPECT_THROW(parse_size(bad, "--projector"), UsageError) << bad;
  EXPECT_EQ(parse_rect("1,2,30,40", "--roi"), (Rect{1, 2, 30, 40}));
  EXPECT_TRUE(parse_rect("all", "--roi").empty());
  for (const char* bad : {"1,2,3", "1,2,3,4,5", "1,2,0,4", "a,b,c,d", ""})
    EXPECT_THROW(parse_rect(bad, "--roi"), UsageError) << bad;
}

}  // namespace
}  // namespace tl::cli
