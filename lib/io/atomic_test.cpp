#include "io/atomic.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <fstream>
#include <thread>
#include <vector>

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

TEST_F(AtomicTest, FileGroupRenamesOnlyWhenEveryFileIsWritten) {
  fs::create_directory(dir_ / "sub");
  write_file_atomic(dir_ / "a.exr", "old a");
  write_file_atomic(dir_ / "sub" / "b.json", "old b");
  {
    FileGroup g;
    write_file_atomic(g.add(dir_ / "a.exr"), "new a");
    g.add(dir_ / "sub" / "b.json");  // the writer fails before writing this one
    EXPECT_THROW(g.commit(), Error);
  }
  EXPECT_EQ(read_file(dir_ / "a.exr"), "old a");  // nothing renamed: every temporary is gone
  EXPECT_EQ(read_file(dir_ / "sub" / "b.json"), "old b");
  EXPECT_EQ(entries(), 2);
  const auto old = fs::last_write_time(dir_ / "a.exr") - std::chrono::hours(1);
  fs::last_write_time(dir_ / "a.exr", old);
  FileGroup g;
  write_file_atomic(g.add(dir_ / "a.exr"), "old a");
  write_file_atomic(g.add(dir_ / "sub" / "b.json"), "new b");
  EXPECT_THROW(g.add(dir_ / "a.exr"), Error);
  g.commit();
  EXPECT_EQ(fs::last_write_time(dir_ / "a.exr"), old);  // restat
  EXPECT_EQ(read_file(dir_ / "sub" / "b.json"), "new b");
  EXPECT_EQ(entries(), 2);
}

// The names in `dir`, sorted, hidden ones (staging folders) included.
std::vector<std::string> names_in(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

TEST_F(AtomicTest, FolderIsCreatedWhole) {
  const fs::path out = dir_ / "sets" / "material";
  {
    AtomicFolder f(out);
    write_file_atomic(f.stage() / "a.exr", "A");
    write_file_atomic(f.stage() / "material.json", "{}");
    EXPECT_FALSE(fs::exists(out));
    f.commit();
  }
  EXPECT_EQ(names_in(out), (std::vector<std::string>{"a.exr", "material.json"}));
  EXPECT_EQ(names_in(dir_ / "sets"), std::vector<std::string>{"material"});
}

TEST_F(AtomicTest, FolderReplacesTheOldSetKeepsOtherFilesAndUnchangedMtimes) {
  const fs::path out = dir_ / "material";
  fs::create_directory(out);
  write_file_atomic(out / "same.exr", "S");
  write_file_atomic(out / "changed.exr", "old");
  write_file_atomic(out / "gone.exr", "G");
  write_file_atomic(out / "notes.txt", "the user's");
  const auto old = fs::last_write_time(out / "same.exr") - std::chrono::hours(1);
  fs::last_write_time(out / "same.exr", old);
  {
    AtomicFolder f(out);
    f.carry("notes.txt");  // as a manifest's writer does, to compare with the old one
    f.carry("not-there.txt");
    write_file_atomic(f.stage() / "same.exr", "S");
    write_file_atomic(f.stage() / "changed.exr", "new");
    write_file_atomic(f.stage() / "added.exr", "N");
    EXPECT_EQ(read_file(out / "changed.exr"), "old");  // nothing moves before commit
    EXPECT_TRUE(f.unchanged("same.exr"));
    EXPECT_FALSE(f.unchanged("changed.exr"));
    EXPECT_FALSE(f.unchanged("added.exr"));
    const std::vector<std::string> stale = f.stale(
        {"gone.exr", "changed.exr", "never-there.exr", "../material/notes.txt", ".hidden", ""});
    EXPECT_EQ(stale, std::vector<std::string>{"gone.exr"});
    f.commit(stale);
  }
  EXPECT_EQ(names_in(out),
            (std::vector<std::string>{"added.exr", "changed.exr", "notes.txt", "same.exr"}));
  EXPECT_EQ(read_file(out / "changed.exr"), "new");
  EXPECT_EQ(read_file(out / "notes.txt"), "the user's");
  EXPECT_EQ(fs::last_write_time(out / "same.exr"), old);
  EXPECT_EQ(names_in(dir_), std::vector<std::string>{"material"});  // no staging folder left
}

TEST_F(AtomicTest, FolderAbandonedOrRefusedLeavesTheOldSet) {
  const fs::path out = dir_ / "material";
  fs::create_directories(out);
  write_file_atomic(out / "a.exr", "old");
  {
    AtomicFolder f(out);
    write_file_atomic(f.stage() / "a.exr", "half");
  }  // no commit: as if the writer threw
  EXPECT_EQ(read_file(out / "a.exr"), "old");
  EXPECT_EQ(names_in(dir_), std::vector<std::string>{"material"});
  {
    AtomicFolder f(out);
    write_file_atomic(f.stage() / "a.exr", "new");
    fs::create_directory(out / "sub");  // appears while the new set is written
    try {
      f.commit();
      FAIL();
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("holds a folder 'sub'"), std::string::npos);
    }
  }
  EXPECT_EQ(read_file(out / "a.exr"), "old");
  EXPECT_EQ(names_in(dir_), std::vector<std::string>{"material"});
  try {
    AtomicFolder f(out);  // refused before any work
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("holds a folder 'sub'"), std::string::npos);
    EXPECT_EQ(e.hint(), "write into a folder of its own");
  }
  write_file_atomic(dir_ / "file", "x");
  EXPECT_THROW(AtomicFolder(dir_ / "file"), Error);
  EXPECT_THROW(AtomicFolder("."), UsageError);
}

TEST_F(AtomicTest, FolderOfAKilledWriterIsSweptByTheNext) {
  const fs::path out = dir_ / "material";
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    AtomicFolder f(out);
    write_file_atomic(f.stage() / "a.exr", "partial");
    ::_exit(0);  // dies before commit, skipping destructors like SIGKILL would
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_EQ(names_in(dir_).size(), 1u);  // the dead writer's staging folder, hidden
  EXPECT_FALSE(fs::exists(out));
  AtomicFolder f(out);
  write_file_atomic(f.stage() / "a.exr", "whole");
  f.commit();
  EXPECT_EQ(names_in(dir_), std::vector<std::string>{"material"});
  EXPECT_EQ(read_file(out / "a.exr"), "whole");
}

TEST_F(AtomicTest, TwoWritersOfOneFolderTakeTurns) {
  const fs::path out = dir_ / "material";
  int ready[2];
  ASSERT_EQ(::pipe(ready), 0);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    AtomicFolder f(out);
    if (::write(ready[1], "x", 1) != 1) ::_exit(1);  // holds the lock from here
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    write_file_atomic(f.stage() / "a.exr", "first");
    f.commit();
    ::_exit(0);
  }
  char c = 0;
  ASSERT_EQ(::read(ready[0], &c, 1), 1);
  {
    AtomicFolder f(out);  // waits for the first writer's commit
    EXPECT_EQ(read_file(out / "a.exr"), "first");
    write_file_atomic(f.stage() / "a.exr", "second");
    f.commit();
  }
  int status = 0;
  ::waitpid(child, &status, 0);
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(read_file(out / "a.exr"), "second");
  ::close(ready[0]);
  ::close(ready[1]);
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
