#pragma once
// Manifests: the JSON sidecar `X.json` written beside every output file `X`.
//
// The envelope (schemas/manifest.schema.json) is the same for every tool:
//   schema   kind and version of what was written, e.g. "patterns/1"
//   tool, version, command (argv)
//   params   every option with its value, defaults included
//   inputs   [{path, hash}] of every file read
//   outputs  [{path, hash, shape, dtype}] of every file written
//   stats    tool-specific figures (errors, counts)
//   timing   seconds spent; the one volatile part, ignored when deciding whether a re-run
//            changed the manifest (restat)
// Kinds add their own top-level fields (schemas/<kind>.schema.json).

#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "io/atomic.h"

namespace tl::io {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

// `v` as an int when it is a JSON integer in [lo, hi], else nullopt (a fraction, a string, or
// a value out of range). nlohmann's get<int>() truncates 2.5 to 2 and wraps 2^40 to 0 without a
// word, so every integer a reader takes from a file goes through this.
std::optional<int> json_int(const Json& v, int lo = std::numeric_limits<int>::min(),
                            int hi = std::numeric_limits<int>::max());

// "X" -> "X.json".
fs::path manifest_path(const fs::path& data);

// The output paths an existing manifest of kind `kind` lists (those of the set a tool is about
// to replace, so that the files the new set no longer has are removed); empty when there is no
// such manifest or it cannot be read.
std::vector<std::string> manifest_outputs(const fs::path& manifest, const std::string& kind);

class Manifest {
 public:
  // A fresh manifest of kind `schema` ("patterns/1") written by `tool`.
  Manifest(std::string schema, std::string tool, std::vector<std::string> command = {},
           Json params = Json::object());

  // Records a file that was read: its path as given and its content hash.
  void add_input(const fs::path& path);
  // Records a file that was written (after it is committed): path, hash, shape and dtype
  // (empty shape/dtype for files without one, e.g. PNG). Paths are stored relative to
  // the manifest's folder when `relative_to` is given.
  void add_output(const fs::path& path, const std::vector<std::size_t>& shape = {},
                  const std::string& dtype = {}, const fs::path& relative_to = {});
  // The same for an output of `group` not yet committed: its temporary is hashed.
  void add_output(const FileGroup& group, const fs::path& path,
                  const std::vector<std::size_t>& shape = {}, const std::string& dtype = {});

  Json& stats() { return doc_["stats"]; }
  Json& timing() { return doc_["timing"]; }
  // Kind-specific top-level fields.
  Json& operator[](const std::string& key) { return doc_[key]; }
  const Json& json() const { return doc_; }

  // Atomic write with restat: when the file exists and equals this manifest up to `timing`,
  // it is kept as it is (kUnchanged).
  CommitResult write(const fs::path& path) const;
  // The same as the last file of `group`, committed with the rest: nothing is added when the
  // existing file equals this manifest up to `timing` (it is kept, kUnchanged).
  CommitResult stage(FileGroup& group, const fs::path& path) const;

 private:
  Json doc_;
};

// Parses JSON text. Every refusal is a tl::Error: "<what> is not valid JSON (at byte N)" for
// bad syntax, "<what> is not valid JSON: <why>" for the rest (a number too large for a double,
// invalid UTF-8), never one of nlohmann's own exception types.
Json parse_json(const std::string& text, const std::string& what, const std::string& hint);

// Reads the manifest `path` and checks that it is one: valid JSON, an object with a string
// `schema` whose kind is `expected_kind` ("responses") at a version this build reads
// (`max_version`). Throws tl::Error naming the file, what was found and what to do.
Json read_manifest(const fs::path& path, const std::string& expected_kind, int max_version = 1);

}  // namespace tl::io
