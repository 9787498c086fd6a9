#include "io/atomic.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>

#include "util/error.h"

namespace tl::io {
namespace {

std::string errno_text() { return std::strerror(errno); }

// Opens, fsyncs and closes; directories too (that is how a rename is made durable).
void fsync_path(const fs::path& p, bool is_dir) {
  int fd = ::open(p.c_str(), (is_dir ? O_RDONLY | O_DIRECTORY : O_RDONLY) | O_CLOEXEC);
  if (fd < 0) throw Error("cannot open " + quote(p.string()) + " to sync it: " + errno_text());
  int rc = ::fsync(fd);
  int saved = errno;
  ::close(fd);
  if (rc != 0) {
    errno = saved;
    throw Error("cannot sync " + quote(p.string()) + " to disk: " + errno_text(),
                "check that the disk is not full or failing");
  }
}

fs::path parent_or_dot(const fs::path& p) {
  fs::path parent = p.parent_path();
  return parent.empty() ? fs::path(".") : parent;
}

// A name nobody else picks: the pid plus random bits, so parallel tools never collide.
fs::path unique_temp_beside(const fs::path& dest) {
  static thread_local std::mt19937_64 gen{std::random_device{}()};
  const char* digits = "abcdefghijklmnopqrstuvwxyz0123456789";
  std::string suffix;
  for (int i = 0; i < 8; ++i) suffix += digits[gen() % 36];
  return parent_or_dot(dest) /
         ("." + dest.filename().string() + ".tmp-" + std::to_string(::getpid()) + "-" + suffix);
}

// Removes temporaries that killed writers left beside `dest`: ".<name>.tmp-<pid>-..." whose
// process no longer runs. A live writer's temporary (another tool writing the same output)
// is left alone.
void sweep_stale_temporaries(const fs::path& dest) {
  const std::string prefix = "." + dest.filename().string() + ".tmp-";
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(parent_or_dot(dest), ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    const std::string rest = name.substr(prefix.size());
    const auto dash = rest.find('-');
    if (dash == std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::atol(rest.substr(0, dash).c_str()));
    if (pid > 0 && ::kill(pid, 0) != 0 && errno == ESRCH) fs::remove(entry.path(), ec);
  }
}

}  // namespace

AtomicFile::AtomicFile(fs::path destination) : destination_(std::move(destination)) {
  if (destination_.filename().empty())
    throw UsageError("output path " + quote(destination_.string()) + " names a folder",
                     "give a file name");
  const fs::path dir = parent_or_dot(destination_);
  std::error_code ec;
  if (!fs::is_directory(dir, ec))
    throw Error("output folder " + quote(dir.string()) + " does not exist",
                "create it first or choose another output path");
  if (::access(dir.c_str(), W_OK) != 0)
    throw Error("output folder " + quote(dir.string()) + " is not writable",
                "choose another output path or fix its permissions");
  sweep_stale_temporaries(destination_);
  temp_ = unique_temp_beside(destination_);
}

AtomicFile::~AtomicFile() {
  if (!done_) {
    std::error_code ec;
    fs::remove(temp_, ec);
  }
}

CommitResult AtomicFile::commit() {
  if (done_) throw Error("internal: " + quote(destination_.string()) + " committed twice");
  std::error_code ec;
  if (!fs::exists(temp_, ec))
    throw Error("internal: nothing was written to the temporary file for " +
                quote(destination_.string()));
  fsync_path(temp_, false);
  done_ = true;
  if (same_contents(temp_, destination_)) {
    fs::remove(temp_, ec);
    return CommitResult::kUnchanged;
  }
  if (::rename(temp_.c_str(), destination_.c_str()) != 0) {
    const std::string why = errno_text();
    fs::remove(temp_, ec);
    throw Error("cannot move the new " + quote(destination_.string()) + " into place: " + why,
                "check the output folder");
  }
  fsync_path(parent_or_dot(destination_), true);
  return CommitResult::kWritten;
}

CommitResult write_file_atomic(const fs::path& destination, std::string_view bytes) {
  AtomicFile out(destination);
  {
    std::ofstream f(out.temp_path(), std::ios::binary | std::ios::trunc);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    f.close();
    if (!f)
      throw Error("cannot write " + quote(destination.string()),
                  "check that the disk is not full and the folder is writable");
  }
  return out.commit();
}

bool same_contents(const fs::path& a, const fs::path& b) {
  std::error_code ec;
  if (!fs::is_regular_file(a, ec) || !fs::is_regular_file(b, ec)) return false;
  if (fs::file_size(a, ec) != fs::file_size(b, ec) || ec) return false;
  std::ifstream fa(a, std::ios::binary), fb(b, std::ios::binary);
  if (!fa || !fb) return false;
  std::array<char, 1 << 16> ba, bb;
  while (fa && fb) {
    fa.read(ba.data(), ba.size());
    fb.read(bb.data(), bb.size());
    if (fa.gcount() != fb.gcount()) return false;
    if (!std::equal(ba.begin(), ba.begin() + fa.gcount(), bb.begin())) return false;
  }
  return fa.eof() && fb.eof();
}

std::string read_file(const fs::path& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw Error("cannot read " + quote(path.string()), "check that the file exists");
  std::string s((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (f.bad()) throw Error("cannot read " + quote(path.string()) + ": read error");
  return s;
}

void check_not_input(const fs::path& output, const std::initializer_list<fs::path>& inputs) {
  for (const fs::path& in : inputs) {
    std::error_code e0, e1, e2;
    // Absolute first: for a relative path none of whose parts exist, weakly_canonical returns
    // it as it is, so "m.json" and "./m.json" (not yet written) would compare unequal.
    const fs::path a = fs::weakly_canonical(fs::absolute(in, e1), e1);
    const fs::path b = fs::weakly_canonical(fs::absolute(output, e2), e2);
    if (fs::equivalent(in, output, e0) || (!e1 && !e2 && a == b))
      throw UsageError("output " + quote(output.string()) + " is also an input",
                       "write the output somewhere else");
  }
}

void check_output(const fs::path& output, bool overwrite,
                  const std::initializer_list<fs::path>& inputs) {
  check_not_input(output, inputs);
  std::error_code ec;
  if (fs::exists(output, ec) && !overwrite)
    throw UsageError("output " + quote(output.string()) + " exists",
                     "pass --overwrite to replace it");
  const fs::path dir = parent_or_dot(output);
  if (!fs::is_directory(dir, ec))
    throw Error("output folder " + quote(dir.string()) + " does not exist",
                "create it first or choose another output path");
  if (::access(dir.c_str(), W_OK) != 0)
    throw Error("output folder " + quote(dir.string()) + " is not writable",
                "choose another output path or fix its permissions");
}

}  // namespace tl::io
