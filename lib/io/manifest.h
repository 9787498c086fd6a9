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
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "io/atomic.h"

namespace tl::io {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;

// "X" -> "X.json".
fs::path manifest_path(const fs::path& data);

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

  Json& stats() { return doc_["stats"]; }
  Json& timing() { return doc_["timing"]; }
  // Kind-specific top-level fields.
  Json& operator[](const std::string& key) { return doc_[key]; }
  const Json& json() const { return doc_; }

  // Atomic write with restat: when the file exists and equals this manifest up to `timing`,
  // it is kept as it is (kUnchanged).
  CommitResult write(const fs::path& path) const;

 private:
  Json doc_;
};

// Reads the manifest `path` and checks that it is one: valid JSON, an object with a string
// `schema` whose kind is `expected_kind` ("responses") at a version this build reads
// (`max_version`). Throws tl::Error naming the file, what was found and what to do.
Json read_manifest(const fs::path& path, const std::string& expected_kind, int max_version = 1);

}  // namespace tl::io
