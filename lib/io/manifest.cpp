#include "io/manifest.h"

#include <charconv>

#include "io/hash.h"
#include "util/error.h"
#include "util/load.h"
#include "util/version.h"

namespace tl::io {

std::optional<int> json_int(const Json& v, int lo, int hi) {
  std::int64_t x = 0;
  if (v.is_number_unsigned()) {
    const std::uint64_t u = v.get<std::uint64_t>();
    if (u > static_cast<std::uint64_t>(hi < 0 ? 0 : hi)) return std::nullopt;
    x = static_cast<std::int64_t>(u);
  } else if (v.is_number_integer()) {
    x = v.get<std::int64_t>();
  } else {
    return std::nullopt;
  }
  if (x < lo || x > hi) return std::nullopt;
  return static_cast<int>(x);
}

fs::path manifest_path(const fs::path& data) { return fs::path(data.string() + ".json"); }

std::vector<std::string> manifest_outputs(const fs::path& manifest, const std::string& kind) {
  std::vector<std::string> files;
  try {
    const Json old = read_manifest(manifest, kind);
    for (const auto& o : old.at("outputs")) files.push_back(o.at("path").get<std::string>());
  } catch (const std::exception&) {
    // No usable earlier set: nothing to clean up.
  }
  return files;
}

Manifest::Manifest(std::string schema, std::string tool, std::vector<std::string> command,
                   Json params) {
  doc_["schema"] = std::move(schema);
  doc_["tool"] = std::move(tool);
  doc_["version"] = kVersion;
  doc_["command"] = std::move(command);
  doc_["params"] = std::move(params);
  doc_["inputs"] = Json::array();
  doc_["outputs"] = Json::array();
  doc_["stats"] = Json::object();
  doc_["timing"] = Json::object();
}

void Manifest::add_input(const fs::path& path) {
  doc_["inputs"].push_back({{"path", path.string()}, {"hash", hash_file(path)}});
}

namespace {

Json output_entry(const std::string& path, const fs::path& contents,
                  const std::vector<std::size_t>& shape, const std::string& dtype) {
  Json o;
  o["path"] = path;
  o["hash"] = hash_file(contents);
  if (!shape.empty()) o["shape"] = shape;
  if (!dtype.empty()) o["dtype"] = dtype;
  return o;
}

// The bytes of the manifest `doc` for `path`, or nullopt when the file there already equals
// it up to `timing` (restat); then no AtomicFile is made for it, so this sweeps the temporaries
// a killed writer left beside it.
std::optional<std::string> manifest_bytes(Json doc, const fs::path& path) {
  // What the process has used by now, whichever tool writes: the figures docs/performance.md
  // sums per stage. Timing, so a re-run that differs only here rewrites nothing.
  doc["timing"]["process_seconds"] = process_seconds();
  doc["timing"]["cpu_seconds"] = cpu_seconds();
  doc["timing"]["peak_rss_mb"] = peak_rss_mb();
  std::error_code ec;
  if (fs::is_regular_file(path, ec)) {
    try {
      Json old = Json::parse(read_file(path));
      Json now = doc;
      if (old.is_object()) old.erase("timing");
      now.erase("timing");
      if (old == now) {
        sweep_stale_temporaries(path);
        return std::nullopt;
      }
    } catch (const std::exception&) {
      // An unreadable old manifest is simply replaced.
    }
  }
  return doc.dump(2) + "\n";
}

}  // namespace

void Manifest::add_output(const fs::path& path, const std::vector<std::size_t>& shape,
                          const std::string& dtype, const fs::path& relative_to) {
  doc_["outputs"].push_back(output_entry(
      relative_to.empty() ? path.string() : path.lexically_relative(relative_to).string(), path,
      shape, dtype));
}

void Manifest::add_output(const FileGroup& group, const fs::path& path,
                          const std::vector<std::size_t>& shape, const std::string& dtype) {
  doc_["outputs"].push_back(output_entry(path.string(), group.temp(path), shape, dtype));
}

CommitResult Manifest::write(const fs::path& path) const {
  const std::optional<std::string> bytes = manifest_bytes(doc_, path);
  return bytes ? write_file_atomic(path, *bytes) : CommitResult::kUnchanged;
}

CommitResult Manifest::stage(FileGroup& group, const fs::path& path) const {
  const std::optional<std::string> bytes = manifest_bytes(doc_, path);
  if (!bytes) return CommitResult::kUnchanged;
  write_file_atomic(group.add(path), *bytes);
  return CommitResult::kWritten;
}

Json parse_json(const std::string& text, const std::string& what, const std::string& hint) {
  try {
    return Json::parse(text);
  } catch (const Json::parse_error& e) {
    throw Error(what + " is not valid JSON (at byte " + std::to_string(e.byte) + ")", hint);
  } catch (const Json::exception& e) {
    // "[json.exception.out_of_range.406] number overflow parsing '1e999'": the reason only.
    std::string why = e.what();
    if (const auto end = why.find("] "); why.starts_with("[json.") && end != std::string::npos)
      why.erase(0, end + 2);
    throw Error(what + " is not valid JSON: " + why, hint);
  }
}

Json read_manifest(const fs::path& path, const std::string& expected_kind, int max_version) {
  std::error_code ec;
  if (!fs::exists(path, ec))
    throw Error("manifest " + quote(path.string()) + " does not exist",
                "every input needs the .json manifest its tool wrote beside it; re-run that tool");
  Json doc =
      parse_json(read_file(path), "manifest " + quote(path.string()), "re-run the tool that wrote it");
  if (!doc.is_object() || !doc.contains("schema") || !doc["schema"].is_string())
    throw Error("manifest " + quote(path.string()) + " has no \"schema\" field",
                "this is not a translucent manifest; re-run the tool that wrote it");
  const std::string schema = doc["schema"];
  const auto slash = schema.rfind('/');
  int version = 0;
  const std::string kind = schema.substr(0, slash);
  const char* vbeg = schema.data() + (slash == std::string::npos ? schema.size() : slash + 1);
  const auto [ptr, err] = std::from_chars(vbeg, schema.data() + schema.size(), version);
  if (slash == std::string::npos || err != std::errc() || ptr != schema.data() + schema.size())
    throw Error("manifest " + quote(path.string()) + " has a malformed schema id " +
                    quote(schema),
                "expected '<kind>/<version>'");
  if (kind != expected_kind)
    throw Error("manifest " + quote(path.string()) + " is a " + quote(schema) +
                    " manifest, expected " + quote(expected_kind + "/" + std::to_string(max_version)),
                "check that you passed the right file");
  if (version < 1 || version > max_version)
    throw Error("manifest " + quote(path.string()) + " is " + quote(schema) +
                    ", newer than this build reads (" + expected_kind + "/" +
                    std::to_string(max_version) + ")",
                "upgrade translucent or re-run the tool that wrote it");
  return doc;
}

}  // namespace tl::io
