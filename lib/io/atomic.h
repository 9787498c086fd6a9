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
#include <memory>
#include <string>
#include <string_view>
#include <vector>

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
  friend class FileGroup;
  // commit()'s halves, apart for FileGroup, whose renames follow one another with nothing in
  // between: prepare() syncs and compares (true: the destination holds the same bytes);
  // finish() drops the temporary or renames it, syncing the folder when `sync_folder`.
  bool prepare() const;
  CommitResult finish(bool unchanged, bool sync_folder);

  fs::path destination_;
  fs::path temp_;
  bool done_ = false;
};

// Outputs at paths of the user's choosing that belong together (sss-eval's error map, JSON row,
// Markdown table, relit images and manifest; relight's image, preview and manifest), replaced
// together: each is written and synced to its temporary first (add() gives the path to write;
// io::Manifest::stage adds the manifest, hashing the temporaries), and commit() then renames
// them all into place in one pass with no sync between the renames, the manifest last. A kill
// before the pass leaves every old file; the pass is a few renames (microseconds), and only a
// kill inside it could leave new files beside the old manifest, whose hashes would then
// disagree (sss-info --verify). Files in one folder of their own have a strict swap:
// AtomicFolder.
class FileGroup {
 public:
  // Reserves a temporary for `destination` (as AtomicFile) and returns it, to be written.
  const fs::path& add(const fs::path& destination);
  // The temporary add() gave for `destination` (what a manifest hashes before the commit).
  const fs::path& temp(const fs::path& destination) const;
  // Commits every file in the order added (restat: an identical one keeps its old file), then
  // syncs each folder once.
  void commit();

 private:
  std::vector<std::unique_ptr<AtomicFile>> files_;
};

// A folder of files that belong together (export-textures' textures and material.json,
// proj-pattern's PNGs and patterns.json), replaced as one. The files are written into a
// staging folder beside `destination` (".<name>.tmp-<pid>-XXXXXXXX"); commit() swaps it with
// the destination in one rename (renameat2 with RENAME_EXCHANGE), so that a kill at any moment
// leaves the old folder or the new one, never a mix. Before the swap, each file of the old
// folder that the new set does not write is carried over (a hard link) unless `drop` names it
// (the previous set's files), and a new file byte-identical to the old one is replaced by a
// hard link to the old, so that it keeps its mtime (restat). The destination may hold files
// only: a subfolder could not be carried over in the same step, so it is refused.
class AtomicFolder {
 public:
  // Creates the destination's parent folders when missing and the staging folder. Throws
  // tl::Error when the destination is a file or the parent is not writable. Holds an exclusive
  // lock (flock) on the parent folder until it is destroyed: two writers of one folder take
  // turns, so that each reads the old set it replaces (a second export waits for the first).
  // flock is per open file: two at once in one process, in one parent, would wait forever.
  explicit AtomicFolder(fs::path destination);
  // Removes the staging folder when commit() was not reached.
  ~AtomicFolder();
  AtomicFolder(const AtomicFolder&) = delete;
  AtomicFolder& operator=(const AtomicFolder&) = delete;

  const fs::path& destination() const { return destination_; }
  // Where the files are written before commit(): stage() / name.
  const fs::path& stage() const { return stage_; }
  // Hard-links the destination's file `name`, when there is one, into the stage, so that a
  // writer with restat of its own (io::Manifest::write, which ignores `timing`) compares with
  // it. The writer must replace it (AtomicFile does) and never modify it in place: the old
  // folder shares its bytes until the swap.
  void carry(const std::string& name);

  // Whether stage() / name holds the same bytes as the destination's `name` (restat: such a
  // file keeps the old one's mtime).
  bool unchanged(const std::string& name) const;
  // The names of `previous` (the old set's files, from its manifest) that the destination
  // holds and the new set did not write: what commit(stale(previous)) drops. Plain names of
  // the folder only: a doctored manifest must not delete elsewhere.
  std::vector<std::string> stale(const std::vector<std::string>& previous) const;

  // Carries over the old folder's files that `drop` does not name and the stage lacks, links
  // the unchanged, syncs, swaps, and removes the old folder.
  void commit(const std::vector<std::string>& drop = {});

 private:
  fs::path destination_;
  fs::path stage_;
  int lock_ = -1;  // the parent folder, flock'ed from construction to the end
  bool done_ = false;
};

// Removes the temporaries that killed writers left beside `destination` (".<name>.tmp-<pid>-..."
// whose process no longer runs, and their own temporaries); a live writer's are left alone.
// Every AtomicFile and AtomicFolder does this for its destination; a writer that finds its
// output unchanged and so makes none (io::Manifest) calls it itself.
void sweep_stale_temporaries(const fs::path& destination);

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
