#pragma once
// What every fuzz harness shares: the input as a file the readers open by name, and the rule
// for what counts as a finding.
//
// The readers are the tools' own, called by file name, with no disk in between. HDF5 inputs are
// an h5::MemoryImage, which h5::File::open reads through HDF5's core driver. Everything else
// (JSON, EXR, PNG) goes into a memfd, a file in memory, that readers open as
// /proc/self/fd/N through a symlink with the extension they expect: io::read_file, OpenEXR's
// file stream and OpenCV's imread see a file. (HDF5 cannot open a memfd: it resolves the
// file's real path, which a memfd has none of.)
//
// A tl::Error (a clear "<what>; <what to do>" message) is the expected answer to bad bytes.
// Anything else that escapes, a crash, a leak or undefined behaviour (under the sanitizers),
// or a run past libFuzzer's time or memory limits is a finding.

#include <hdf5.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "util/error.h"

namespace tl::fuzz {

class MemFile {
 public:
  // `name`: the file name readers see ("in.png"); empty: the /proc/self/fd path itself.
  explicit MemFile(const std::string& name = {}) {
    fd_ = memfd_create("tl-fuzz", 0);
    if (fd_ < 0) std::abort();
    path_ = "/proc/self/fd/" + std::to_string(fd_);
    if (!name.empty()) {
      const char* tmp = std::getenv("TMPDIR");
      dir_ = std::filesystem::path(tmp && *tmp ? tmp : "/tmp") /
             ("tl-fuzz-" + std::to_string(::getpid()));
      std::filesystem::create_directories(dir_);
      const std::filesystem::path link = dir_ / name;
      std::filesystem::remove(link);
      std::filesystem::create_symlink("/proc/" + std::to_string(::getpid()) + "/fd/" +
                                          std::to_string(fd_),
                                      link);
      path_ = link;
    }
  }
  ~MemFile() {
    if (!dir_.empty()) {
      std::error_code ec;
      std::filesystem::remove_all(dir_, ec);
    }
    ::close(fd_);
  }
  MemFile(const MemFile&) = delete;
  MemFile& operator=(const MemFile&) = delete;

  // Replaces the file's contents; returns the path to open.
  const std::filesystem::path& hold(const std::uint8_t* data, std::size_t size) {
    if (::ftruncate(fd_, 0) != 0) std::abort();
    std::size_t done = 0;
    while (done < size) {
      const ssize_t n = ::pwrite(fd_, data + done, size - done, off_t(done));
      if (n <= 0) std::abort();
      done += std::size_t(n);
    }
    return path_;
  }
  const std::filesystem::path& path() const { return path_; }

 private:
  int fd_ = -1;
  std::filesystem::path path_, dir_;
};

// Runs `read` on the input; a tl::Error is the expected answer to bad bytes. With
// TL_FUZZ_VERBOSE set, prints each one (to see how far the seeds reach).
template <class F>
void expect_clear_errors(F&& read) {
  try {
    read();
    if (std::getenv("TL_FUZZ_VERBOSE")) std::fprintf(stderr, "read\n");
  } catch (const tl::Error& e) {
    if (std::getenv("TL_FUZZ_VERBOSE")) std::fprintf(stderr, "error: %s\n", e.what());
  }
}

// The same for readers of HDF5 files, which must also have closed every HDF5 object they
// opened, whatever they threw: one left open is a finding (HDF5 keeps it until exit).
template <class F>
void expect_clear_errors_h5(F&& read) {
  expect_clear_errors(read);
  // HDF5 keeps freed memory on free lists; handing it back keeps libFuzzer's leak check (run
  // whenever an input leaves more mallocs than frees) for real leaks.
  H5garbage_collect();
  if (H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL) != 0) {
    std::fprintf(stderr, "finding: %zd HDF5 objects left open\n",
                 ssize_t(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL)));
    std::abort();
  }
}

}  // namespace tl::fuzz
