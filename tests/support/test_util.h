#pragma once
// What the unit tests share: the message of the tl::Error a call throws, and a fixture that
// gives each test a fresh temporary folder of its own.

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <string>
#include <system_error>

#include "util/error.h"

namespace tl::test_support {

// The message (what and what to do) of the tl::Error `f` throws; a test failure, and an empty
// string, when it throws none.
inline std::string error_message(const std::function<void()>& f) {
  try {
    f();
  } catch (const tl::Error& e) {
    return e.message();
  }
  ADD_FAILURE() << "expected a tl::Error";
  return {};
}

// dir_: an empty folder made for the test (named by its suite, test and process, so parallel
// CTest entries never share one), removed after it.
class TempDirTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = std::filesystem::temp_directory_path() /
           ("tl-" + std::string(info->test_suite_name()) + "-" + info->name() + "-" +
            std::to_string(::getpid()));
    std::filesystem::remove_all(dir_);
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override {
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
  }
  std::filesystem::path dir_;
};

}  // namespace tl::test_support
