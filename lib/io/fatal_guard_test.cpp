#include "io/fatal_guard.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include "io/h5.h"
#include "util/error.h"

namespace tl::io {
namespace {

using namespace std::chrono_literals;

class FatalGuardDeathTest : public ::testing::Test {
 protected:
  // Each death test in a fresh process: the watchdog thread does not survive a fork.
  void SetUp() override { GTEST_FLAG_SET(death_test_style, "threadsafe"); }
};

TEST_F(FatalGuardDeathTest, ACrashInsideIsAClearError) {
  EXPECT_EXIT(
      {
        const FatalGuard guard("crashed reading 'x.h5'", "hung reading 'x.h5'", "re-create it",
                               10s);
        ::raise(SIGSEGV);
      },
      ::testing::ExitedWithCode(1), "^[a-z_]+: error: crashed reading 'x.h5'; re-create it\n$");
}

TEST_F(FatalGuardDeathTest, ACallPastItsLimitIsAClearError) {
  EXPECT_EXIT(
      {
        const FatalGuard guard("crashed", "did not finish reading 'x.h5' in 0.2 s", "", 200ms);
        std::this_thread::sleep_for(20s);
      },
      ::testing::ExitedWithCode(1), "error: did not finish reading 'x.h5' in 0.2 s\n$");
}

TEST_F(FatalGuardDeathTest, AfterItsEndNeitherFires) {
  EXPECT_EXIT(
      {
        { const FatalGuard guard("crashed", "hung", "", 100ms); }
        {
          const FatalGuard outer("crashed", "hung", "", 150ms);
          const FatalGuard nested("nested crashed", "nested hung", "", 1ms);
          std::this_thread::sleep_for(50ms);  // past the nested limit: the outer one holds
        }
        std::this_thread::sleep_for(400ms);  // past both limits, no guard alive
        std::exit(7);
      },
      ::testing::ExitedWithCode(7), "");
  // A crash after the guard is the crash it always was.
  EXPECT_EXIT(
      {
        { const FatalGuard guard("crashed", "hung", "", 10s); }
        ::signal(SIGSEGV, SIG_DFL);
        ::raise(SIGSEGV);
      },
      ::testing::KilledBySignal(SIGSEGV), "");
}

TEST(FatalGuard, LimitFromTheEnvironment) {
  ::setenv("TL_READ_TIMEOUT_SECONDS", "2.5", 1);
  EXPECT_EQ(damaged_read_limit(), 2500ms);
  ::setenv("TL_READ_TIMEOUT_SECONDS", "nonsense", 1);
  EXPECT_EQ(damaged_read_limit(), 60s);
  ::unsetenv("TL_READ_TIMEOUT_SECONDS");
  EXPECT_EQ(damaged_read_limit(), 60s);
}

// Files the fuzzer damaged so that HDF5 1.10.8 itself loops for ever or copies past its buffer
// reading a string attribute (tests/fuzz/upstream): the reader ends with a clear error.
std::filesystem::path upstream(const std::string& prefix) {
  const char* src = std::getenv("TL_SOURCE_DIR");
  const std::filesystem::path dir = std::filesystem::path(src ? src : ".") / "tests/fuzz/upstream";
  for (const auto& e : std::filesystem::directory_iterator(dir))
    if (e.path().filename().string().starts_with(prefix)) return e.path();
  return {};
}

std::string read_schema(const std::filesystem::path& p) {
  return h5::File::open(p).get_string("schema");
}

TEST_F(FatalGuardDeathTest, HdfFivesEndlessReadOfADamagedHeapIsAClearError) {
  const std::filesystem::path p = upstream("black-timeout-");
  ASSERT_FALSE(p.empty()) << "tests/fuzz/upstream/black-timeout-* is missing";
  ::setenv("TL_READ_TIMEOUT_SECONDS", "0.5", 1);
  EXPECT_EXIT(read_schema(p), ::testing::ExitedWithCode(1),
              "error: '.*' attribute 'schema': HDF5 did not finish reading it in 0.5 s \\(the "
              "file is damaged\\); re-create it with the tool that wrote it\n$");
  ::unsetenv("TL_READ_TIMEOUT_SECONDS");
}

TEST_F(FatalGuardDeathTest, HdfFivesCrashOnADamagedHeapIsAClearError) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer reports HDF5's overlapping memcpy before it faults";
#endif
  const std::filesystem::path p = upstream("clusters-crash-");
  ASSERT_FALSE(p.empty()) << "tests/fuzz/upstream/clusters-crash-* is missing";
  EXPECT_EXIT(read_schema(p), ::testing::ExitedWithCode(1),
              "error: '.*' attribute 'schema': HDF5 crashed reading it \\(the file is damaged\\)");
}

}  // namespace
}  // namespace tl::io
