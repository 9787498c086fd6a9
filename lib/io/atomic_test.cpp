#include "io/atomic.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <thread>

#include "util/error.h"
#include "support/test_util.h"

namespace tl::io {
namespace {

class AtomicTest : public test_support::TempDirTest {
 protected:
  // Files in the folder, temporaries included.
  int entries() const {
    return static_cast<int>(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()));
  }
};

TEST_F(AtomicTest, WritesAndReplaces) {
  const fs::path p = dir_ / "a.txt";
  EXPECT_EQ(write_file_atomic(p, "one"), CommitResult::kWritten);
  EXPECT_EQ(read_file(p), "one");
  EXPECT_EQ(write_file_atomic(p, "two"), CommitResult::kWritten);
  EXPECT_EQ(read_file(p), "two");
  EXPECT_EQ(entries(), 1);
}

TEST_F(AtomicTest, RestatKeepsIdenticalFileAndItsMtime) {
  const fs::path p = dir_ / "a.txt";
  write_file_atomic(p, "same");
  const auto old = fs::last_write_time(p) - std::chrono::hours(1);
  fs::last_write_time(p, old);
  EXPECT_EQ(write_file_atomic(p, "same"), CommitResult::kUnchanged);
  EXPECT_EQ(fs::last_write_time(p), old);
  EXPECT_EQ(entries(), 1);
  EXPECT_EQ(write_file_atomic(p, "other"), CommitResult::kWritten);
  EXPECT_NE(fs::last_write_time(p), old);
}

TEST_F(AtomicTest, AbandonedWriteLeavesOldFileAndNoTemporary) {
  const fs::path p = dir_ / "a.txt";
  write_file_atomic(p, "old");
  {
    AtomicFile f(p);
    std::ofstream(f.temp_path()) << "half-writ";
  }  // no commit: as if the writer threw
  EXPECT_EQ(read_file(p), "old");
  EXPECT_EQ(entries(), 1);
}

TEST_F(AtomicTest, KilledWriterLeavesOldFileWhole) {
  const fs::path p = dir_ / "a.txt";
  write_file_atomic(p, "old contents");
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    AtomicFile f(p);
    std::ofstream out(f.temp_path());
    out << "partial";
    out.flush();
    ::_exit(0);  // dies before commit, skipping destructors like SIGKILL would
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_EQ(read_file(p), "old contents");
  EXPECT_EQ(entries(), 2);  // the dead writer's temporary
  write_file_atomic(p, "new");
  EXPECT_EQ(entries(), 1);  // swept by the next writer
  EXPECT_EQ(read_file(p), "new");
}

TEST_F(AtomicTest, MissingOrUnusableFolderIsAClearError) {
  EXPECT_THROW(AtomicFile(dir_ / "nope" / "a.txt"), Error);
  write_file_atomic(dir_ / "file", "x");
  try {
    AtomicFile f(dir_ / "file" / "a.txt");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos);
    EXPECT_FALSE(e.hint().empty());
  }
}

TEST_F(AtomicTest, SameContents) {
  write_file_atomic(dir_ / "a", std::string(200000, 'x'));
  write_file_atomic(dir_ / "b", std::string(200000, 'x'));
  std::string c(200000, 'x');
  c[150000] = 'y';
  write_file_atomic(dir_ / "c", c);
  EXPECT_TRUE(same_contents(dir_ / "a", dir_ / "b"));
  EXPECT_FALSE(same_contents(dir_ / "a", dir_ / "c"));
  EXPECT_FALSE(same_contents(dir_ / "a", dir_ / "missing"));
}

TEST_F(AtomicTest, CheckOutput) {
  const fs::path in = dir_ / "in.h5", out = dir_ / "out.h5";
  write_file_atomic(in, "x");
  EXPECT_NO_THROW(check_output(out, false, {in}));
  EXPECT_THROW(check_output(in, true, {in}), UsageError);
  EXPECT_THROW(check_output(dir_ / "." / "in.h5", true, {in}), UsageError);
  write_file_atomic(out, "y");
  EXPECT_THROW(check_output(out, false, {in}), UsageError);
  EXPECT_NO_THROW(check_output(out, true, {in}));
  EXPECT_THROW(check_output(dir_ / "missing" / "o.h5", true), Error);
  // Files that do not exist yet, named relatively in two ways, are still the same file.
  EXPECT_THROW(check_not_input("tl-not-there.json", {"./tl-not-there.json"}), UsageError);
  EXPECT_NO_THROW(check_not_input("tl-not-there.json", {"tl-other.json", {}}));
}

}  // namespace
}  // namespace tl::io
