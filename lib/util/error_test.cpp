#include "util/error.h"

#include <gtest/gtest.h>

TEST(Error, MessageJoinsWhatAndHint) {
  tl::Error e("file 'x' is missing", "create it");
  EXPECT_EQ(e.message(), "file 'x' is missing; create it");
  EXPECT_EQ(tl::Error("plain").message(), "plain");
  tl::UsageError u("bad", "fix");
  const tl::Error& base = u;
  EXPECT_EQ(base.hint(), "fix");
}
