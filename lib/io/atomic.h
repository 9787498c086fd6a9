#pragma once
// Atomic, restat-aware output files.
//
// Every file a tool writes goes through AtomicFile: the data is written to a temporary file in
// the destination's folder, flushed to disk (fsync), and renamed over the destination, then
// the folder is fsynced. A tool killed at any moment leaves the old file or none, never a torn
// one. Restat: when the new bytes equal the existing file's, the temporary is dropped and the
// old file keeps its mtime, so make does not rebuild what depends on it.

#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

namespace tl::io {

namespace fs = std::filesystem;

enum class CommitResult { kWritten, kUnchanged };

class AtomicFile {
 public:
  // Reserves a temporary path beside `destination` (".<name>.tmp-XXXXXX"). Throws tl::Error
  // when the folder does not exist or is not writable.
  explicit AtomicFile(fs::path destination);
  // Removes the temporary file when commit() was not reached.
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  const fs::path& destination() const { return destination_; }
  // Where a writer library (HDF5, OpenEXR) writes before commit().
  const fs::path& temp_path() const { return temp_; }

  // fsyncs the temporary, then either drops it (destination byte-identical: kUnchanged) or
  // renames it over the destination and fsyncs the folder (kWritten).
  CommitResult commit();

 private:
  fs::path destination_;
  fs::path temp_;
  bool done_ = false;
};

// Writes `bytes` to `destination` atomically, with restat.
CommitResult write_file_atomic(const fs::path& destination, std::string_view bytes);

// True when both files exist and hold the same bytes. Streams; any size.
bool same_contents(const fs::path& a, const fs::path& b);

// Reads a whole (small) file. Throws tl::Error naming the file.
std::string read_file(const fs::path& path);

// Checks, before any work, that `output` may be written: its folder exists and is writable,
// it is not one of `inputs`, and it does not exist unless `overwrite`. Throws tl::UsageError
// for an existing output without --overwrite or an output equal to an input, tl::Error for
// an unwritable folder.
void check_output(const fs::path& output, bool overwrite,
                  const std::initializer_list<fs::path>& inputs = {});

// Throws tl::UsageError when `output` names the same file as one of `inputs`.
void check_not_input(const fs::path& output, const std::initializer_list<fs::path>& inputs);

}  // namespace tl::io
