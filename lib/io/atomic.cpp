#include "io/atomic.h"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/file.h>
#include <sys/stat.h>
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

// AtomicFolder carries files over in one swap; a subfolder it could not.
void refuse_subfolders(const fs::path& dir) {
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(dir, ec))
    if (entry.is_directory(ec) && !entry.is_symlink(ec))
      throw Error("output folder " + quote(dir.string()) + " holds a folder " +
                      quote(entry.path().filename().string()) +
                      ", which would not be replaced with the rest",
                  "write into a folder of its own");
}

}  // namespace

// Collected first, removed after: some filesystems skip entries of a folder read while others
// are removed from it.
void sweep_stale_temporaries(const fs::path& dest) {
  const std::string prefix = "." + dest.filename().string() + ".tmp-";
  std::vector<fs::path> stale;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(parent_or_dot(dest), ec)) {
    const std::string name = entry.path().filename().string();
    // Also a temporary's own temporary (a writer's AtomicFile over a FileGroup's temporary).
    const std::size_t at = name.rfind(prefix, 0) == 0         ? prefix.size()
                           : name.rfind("." + prefix, 0) == 0 ? prefix.size() + 1
                                                              : std::string::npos;
    if (at == std::string::npos) continue;
    const std::string rest = name.substr(at);
    const auto dash = rest.find('-');
    if (dash == std::string::npos) continue;
    const pid_t pid = static_cast<pid_t>(std::atol(rest.substr(0, dash).c_str()));
    // A staging folder (AtomicFolder) as well as a file.
    if (pid > 0 && ::kill(pid, 0) != 0 && errno == ESRCH) stale.push_back(entry.path());
  }
  for (const fs::path& p : stale) fs::remove_all(p, ec);
}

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

bool AtomicFile::prepare() const {
  if (done_) throw Error("internal: " + quote(destination_.string()) + " committed twice");
  std::error_code ec;
  if (!fs::exists(temp_, ec))
    throw Error("internal: nothing was written to the temporary file for " +
                quote(destination_.string()));
  fsync_path(temp_, false);
  return same_contents(temp_, destination_);
}

CommitResult AtomicFile::finish(bool unchanged, bool sync_folder) {
  std::error_code ec;
  done_ = true;
  if (unchanged) {
    fs::remove(temp_, ec);
    return CommitResult::kUnchanged;
  }
  if (::rename(temp_.c_str(), destination_.c_str()) != 0) {
    const std::string why = errno_text();
    fs::remove(temp_, ec);
    throw Error("cannot move the new " + quote(destination_.string()) + " into place: " + why,
                "check the output folder");
  }
  if (sync_folder) fsync_path(parent_or_dot(destination_), true);
  return CommitResult::kWritten;
}

CommitResult AtomicFile::commit() { return finish(prepare(), /*sync_folder=*/true); }

const fs::path& FileGroup::add(const fs::path& destination) {
  for (const auto& f : files_)
    if (f->destination() == destination)
      throw Error("internal: " + quote(destination.string()) + " added twice");
  files_.push_back(std::make_unique<AtomicFile>(destination));
  return files_.back()->temp_path();
}

const fs::path& FileGroup::temp(const fs::path& destination) const {
  for (const auto& f : files_)
    if (f->destination() == destination) return f->temp_path();
  throw Error("internal: " + quote(destination.string()) + " is not in the group");
}

void FileGroup::commit() {
  // Everything that takes time (syncs, comparisons) first, then the renames one after another.
  std::vector<bool> unchanged;
  for (const auto& f : files_) unchanged.push_back(f->prepare());
  std::vector<fs::path> folders;
  for (std::size_t i = 0; i < files_.size(); ++i) {
    if (unchanged[i]) continue;
    files_[i]->finish(false, /*sync_folder=*/false);
    const fs::path folder = parent_or_dot(files_[i]->destination());
    if (std::find(folders.begin(), folders.end(), folder) == folders.end())
      folders.push_back(folder);
  }
  for (std::size_t i = 0; i < files_.size(); ++i)
    if (unchanged[i]) files_[i]->finish(true, false);
  for (const fs::path& folder : folders) fsync_path(folder, true);
}

AtomicFolder::AtomicFolder(fs::path destination) : destination_(std::move(destination)) {
  while (!destination_.empty() && destination_.filename().empty())
    destination_ = destination_.parent_path();  // "out/material/" -> "out/material"
  if (destination_.empty() || destination_ == "." || destination_ == "..")
    throw UsageError("output folder " + quote(destination_.string()) + " has no name of its own",
                     "give a folder name, e.g. out/material");
  std::error_code ec;
  if (fs::exists(destination_, ec) && !fs::is_directory(destination_, ec))
    throw Error("output " + quote(destination_.string()) + " exists and is not a folder",
                "choose another output path");
  const fs::path parent = parent_or_dot(destination_);
  fs::create_directories(parent, ec);
  if (ec)
    throw Error("cannot create output folder " + quote(destination_.string()) + ": " +
                    ec.message(),
                "choose another output path");
  if (::access(parent.c_str(), W_OK) != 0)
    throw Error("folder " + quote(parent.string()) + " is not writable",
                "choose another output path or fix its permissions");
  lock_ = ::open(parent.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (lock_ < 0 || ::flock(lock_, LOCK_EX) != 0) {
    const std::string why = errno_text();
    if (lock_ >= 0) ::close(lock_);  // no destructor runs for a constructor that throws
    throw Error("cannot lock folder " + quote(parent.string()) + ": " + why,
                "choose another output path");
  }
  try {
    if (fs::is_directory(destination_, ec)) refuse_subfolders(destination_);
    sweep_stale_temporaries(destination_);
    stage_ = unique_temp_beside(destination_);
    if (::mkdir(stage_.c_str(), 0777) != 0)
      throw Error("cannot create a folder in " + quote(parent.string()) + ": " + errno_text(),
                  "check that the disk is not full and the folder is writable");
  } catch (...) {
    ::close(lock_);  // no destructor runs for a constructor that throws
    throw;
  }
}

AtomicFolder::~AtomicFolder() {
  if (!done_) {
    std::error_code ec;
    fs::remove_all(stage_, ec);
  }
  if (lock_ >= 0) ::close(lock_);  // releases the lock
}

void AtomicFolder::carry(const std::string& name) {
  std::error_code ec;
  const fs::path old = destination_ / name;
  if (fs::is_regular_file(old, ec) && ::link(old.c_str(), (stage_ / name).c_str()) != 0)
    fs::copy_file(old, stage_ / name, fs::copy_options::overwrite_existing, ec);
}

bool AtomicFolder::unchanged(const std::string& name) const {
  return same_contents(stage_ / name, destination_ / name);
}

std::vector<std::string> AtomicFolder::stale(const std::vector<std::string>& previous) const {
  std::vector<std::string> out;
  std::error_code ec;
  for (const std::string& name : previous) {
    if (name.empty() || name[0] == '.' || name.find('/') != std::string::npos) continue;
    if (!fs::exists(fs::symlink_status(stage_ / name, ec)) &&
        fs::exists(fs::symlink_status(destination_ / name, ec)) &&
        std::find(out.begin(), out.end(), name) == out.end())
      out.push_back(name);
  }
  return out;
}

void AtomicFolder::commit(const std::vector<std::string>& drop) {
  if (done_) throw Error("internal: " + quote(destination_.string()) + " committed twice");
  const std::string check = "check that the disk is not full and the folder is writable";
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(stage_)) {
    if (!entry.is_regular_file(ec))
      throw Error("internal: " + quote(entry.path().string()) + " is not a file");
    fsync_path(entry.path(), false);
  }
  const bool replace = fs::is_directory(destination_, ec);
  if (replace) {
    // Hard links, not copies: a carried-over or unchanged file keeps its inode and mtime.
    const auto link_into_stage = [&](const fs::path& old, const fs::path& staged) {
      if (fs::equivalent(old, staged, ec)) return;  // carried already (carry())
      const fs::path tmp = stage_ / ".link";
      fs::remove(tmp, ec);
      if (::link(old.c_str(), tmp.c_str()) != 0) {
        fs::copy_file(old, tmp, fs::copy_options::overwrite_existing, ec);  // no hard links
        if (ec)
          throw Error("cannot carry " + quote(old.string()) + " over: " + ec.message(), check);
      }
      if (::rename(tmp.c_str(), staged.c_str()) != 0)
        throw Error("cannot carry " + quote(old.string()) + " over: " + errno_text(), check);
    };
    refuse_subfolders(destination_);
    for (const auto& entry : fs::directory_iterator(destination_)) {
      const std::string name = entry.path().filename().string();
      const fs::path staged = stage_ / name;
      if (fs::exists(fs::symlink_status(staged, ec))) {
        if (same_contents(staged, entry.path())) link_into_stage(entry.path(), staged);
      } else if (std::find(drop.begin(), drop.end(), name) == drop.end()) {
        link_into_stage(entry.path(), staged);
      }
    }
    fs::permissions(stage_, fs::status(destination_).permissions(), ec);
  }
  fsync_path(stage_, true);
  done_ = true;
  if (!replace) {
    if (::rename(stage_.c_str(), destination_.c_str()) != 0) {
      const std::string why = errno_text();
      fs::remove_all(stage_, ec);
      throw Error("cannot move the new " + quote(destination_.string()) + " into place: " + why,
                  "check the output folder");
    }
  } else if (::renameat2(AT_FDCWD, stage_.c_str(), AT_FDCWD, destination_.c_str(),
                         RENAME_EXCHANGE) != 0) {
    const std::string why = errno_text();
    fs::remove_all(stage_, ec);
    throw Error("cannot swap the new " + quote(destination_.string()) + " into place: " + why,
                "write to a local filesystem (one that can exchange two folders in one rename)");
  }
  fsync_path(parent_or_dot(destination_), true);
  fs::remove_all(stage_, ec);  // after the swap it holds the old folder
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
