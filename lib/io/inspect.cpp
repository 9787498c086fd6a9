#include "io/inspect.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <charconv>
#include <fstream>
#include <limits>

#include "io/exr.h"
#include "io/hash.h"
#include "util/error.h"

namespace tl::io {
namespace {

constexpr const char* kRerun = "re-run the tool that wrote it";
constexpr std::string_view kHdf5Signature("\x89HDF\r\n\x1a\n", 8);
constexpr std::string_view kExrSignature("\x76\x2f\x31\x01", 4);

std::string lower(std::string s) {
  std::ranges::transform(s, s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

std::string first_bytes(const fs::path& path, std::size_t n) {
  std::ifstream in(path, std::ios::binary);
  std::string bytes(n, '\0');
  in.read(bytes.data(), static_cast<std::streamsize>(n));
  bytes.resize(static_cast<std::size_t>(std::max<std::streamsize>(in.gcount(), 0)));
  return bytes;
}

std::vector<std::string_view> split(std::string_view text, char sep) {
  std::vector<std::string_view> parts;
  for (std::size_t start = 0;;) {
    const std::size_t end = text.find(sep, start);
    parts.push_back(text.substr(start, end - start));
    if (end == std::string_view::npos) return parts;
    start = end + 1;
  }
}

// h5::Attributes reads by kind and says no by throwing, so try the kinds in turn: integers
// first, to keep int64 values exact (a float holding a whole number then reads as one).
// Null for kinds the library does not read (compound, arrays of strings, ...).
Json attribute_value(const h5::Attributes& owner, const std::string& name) {
  auto one_or_all = [](const auto& v) { return v.size() == 1 ? Json(v[0]) : Json(v); };
  try {
    return one_or_all(owner.get_ints(name));
  } catch (const Error&) {
  }
  try {
    return one_or_all(owner.get_doubles(name));
  } catch (const Error&) {
  }
  try {
    return owner.get_string(name);
  } catch (const Error&) {
  }
  return nullptr;
}

Json attributes_of(const h5::Attributes& owner) {
  Json out = Json::object();
  for (const std::string& name : owner.names()) out[name] = attribute_value(owner, name);
  return out;
}

void describe_hdf5(const fs::path& path, const InspectOptions& opt, Json& d) {
  const h5::File file = h5::File::open(path);
  d["attributes"] = attributes_of(file);
  d["datasets"] = Json::array();
  for (const std::string& name : file.datasets()) {
    const h5::Dataset ds = file.dataset(name);
    d["datasets"].push_back({{"name", name},
                             {"dtype", h5::dtype_name(ds.dtype())},
                             {"shape", ds.shape()},
                             {"attributes", attributes_of(ds)}});
  }
  for (const DatasetRequirement& r : opt.require) file.dataset(r.name).require(r.dtype, r.shape);
}

void describe_exr(const fs::path& path, Json& d) {
  const exr::Image image = exr::read(path);
  d["width"] = image.width;
  d["height"] = image.height;
  d["channels"] = image.channels == 1 ? Json{"Y"} : Json{"R", "G", "B"};
  d["attributes"] = image.attributes;
}

// A manifest of any kind, checked as read_manifest checks one. read_manifest wants the
// kind, so take it from the file; when that fails it reports why.
Json read_any_manifest(const fs::path& path) {
  std::string kind;
  try {
    const std::string schema = Json::parse(read_file(path)).at("schema").get<std::string>();
    kind = schema.substr(0, schema.rfind('/'));
  } catch (const std::exception&) {
  }
  return read_manifest(path, kind, std::numeric_limits<int>::max());
}

Json read_manifest_for(const fs::path& path, const InspectOptions& opt) {
  return opt.expect_kind.empty() ? read_any_manifest(path) : read_manifest(path, opt.expect_kind);
}

std::size_t count(const Json& m, const char* key) {
  return m.contains(key) && m[key].is_array() ? m[key].size() : 0;
}

std::string string_field(const Json& m, const char* key) {
  return m.contains(key) && m[key].is_string() ? m[key].get<std::string>() : std::string();
}

// The hash `manifest` records for the output named like `file`; throws when there is none.
std::string recorded_hash(const Json& manifest, const fs::path& manifest_file,
                          const fs::path& file) {
  if (manifest.contains("outputs") && manifest["outputs"].is_array())
    for (const Json& o : manifest["outputs"])
      if (o.is_object() && o.contains("path") && o["path"].is_string() &&
          fs::path(o["path"].get<std::string>()).filename() == file.filename())
        return string_field(o, "hash");
  throw Error(quote(file.string()) + " is not among the outputs of its manifest " +
                  quote(manifest_file.string()),
              "check that this is the right file, or " + std::string(kRerun));
}

std::string verify_hash(const fs::path& file, const std::string& recorded,
                        const fs::path& manifest_file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec))
    throw Error(quote(file.string()) + ", an output of manifest " + quote(manifest_file.string()) +
                    ", does not exist",
                kRerun);
  const std::string hash = hash_file(file);
  if (hash != recorded)
    throw Error(quote(file.string()) + " does not match its manifest " +
                    quote(manifest_file.string()) + " (hash differs)",
                kRerun);
  return hash;
}

void describe_manifest(const fs::path& path, const InspectOptions& opt, Json& d) {
  const Json m = read_manifest_for(path, opt);
  d["schema"] = m["schema"];
  d["tool"] = string_field(m, "tool");
  d["version"] = string_field(m, "version");
  d["inputs"] = count(m, "inputs");
  d["outputs"] = count(m, "outputs");
  d["stats"] = m.contains("stats") && m["stats"].is_object() ? m["stats"] : Json::object();
  if (!opt.verify) return;
  // Outputs are matched by file name in the manifest's folder, as for a data file.
  std::size_t verified = 0;
  for (const Json& o : m.value("outputs", Json::array())) {
    const fs::path name = fs::path(string_field(o, "path")).filename();
    if (name.empty()) continue;
    verify_hash(path.parent_path() / name, string_field(o, "hash"), path);
    ++verified;
  }
  d["verified"] = verified;
}

// The manifest X.json beside a data file X, read when it is there or a check needs it.
void describe_sidecar(const fs::path& path, const InspectOptions& opt, Json& d) {
  const fs::path sidecar = manifest_path(path);
  std::error_code ec;
  if (!fs::exists(sidecar, ec) && opt.expect_kind.empty() && !opt.verify) return;
  if (!fs::exists(sidecar, ec) && opt.verify)
    throw Error(quote(path.string()) + " has no manifest " + quote(sidecar.string()) +
                    " to verify it against",
                "pass the file its tool wrote, with its .json beside it");
  const Json m = read_manifest_for(sidecar, opt);
  d["manifest"] = {
      {"path", sidecar.string()}, {"schema", m["schema"]}, {"tool", string_field(m, "tool")}};
  if (opt.verify) d["hash"] = verify_hash(path, recorded_hash(m, sidecar, path), sidecar);
}

// Text ----------------------------------------------------------------------------------

std::string value_text(const Json& v) {
  return v.is_null() ? "(of a type translucent does not read)" : v.dump();
}

void attribute_lines(const Json& attributes, const std::string& indent, std::string& out) {
  for (const auto& [name, value] : attributes.items())
    out += indent + name + " = " + value_text(value) + "\n";
}

std::string shape_text(const Json& shape) {
  h5::Shape s;
  for (const Json& e : shape) s.push_back(e.get<std::size_t>());
  return h5::shape_string(s);
}

}  // namespace

const char* format_name(Format f) {
  switch (f) {
    case Format::kHdf5:
      return "hdf5";
    case Format::kExr:
      return "openexr";
    case Format::kManifest:
      return "manifest";
  }
  return "unknown";
}

Format detect_format(const fs::path& path) {
  const std::string name = quote(path.string());
  std::error_code ec;
  const fs::file_status status = fs::status(path, ec);
  if (!fs::exists(status)) throw Error(name + " does not exist", "check the path");
  if (fs::is_directory(status)) throw Error(name + " is a folder, not a file", "check the path");
  const std::string head = first_bytes(path, 8);
  if (head.starts_with(kHdf5Signature)) return Format::kHdf5;
  if (head.starts_with(kExrSignature)) return Format::kExr;
  const std::string ext = lower(path.extension().string());
  if (ext == ".h5" || ext == ".hdf5") return Format::kHdf5;
  if (ext == ".exr") return Format::kExr;
  if (ext == ".json") return Format::kManifest;
  const std::size_t first = head.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && head[first] == '{') return Format::kManifest;
  throw Error(name + " is neither an HDF5 file, an OpenEXR image nor a JSON manifest",
              "check that this is the right file (.h5, .exr or .json)");
}

DatasetRequirement parse_requirement(std::string_view text, std::string_view what) {
  const std::string spec = std::string(what) + ": " + quote(std::string(text));
  const std::string example = "e.g. /responses:float32:0,0,15,15,3 (0 = any extent)";
  const std::size_t shape_colon = text.rfind(':');
  const std::size_t dtype_colon = shape_colon == 0 || shape_colon == std::string_view::npos
                                      ? std::string_view::npos
                                      : text.rfind(':', shape_colon - 1);
  if (dtype_colon == std::string_view::npos)
    throw UsageError(spec + " is not NAME:DTYPE:SHAPE", example);
  DatasetRequirement r;
  r.name = std::string(text.substr(0, dtype_colon));
  if (r.name.empty() || r.name == "/") throw UsageError(spec + " has no dataset name", example);

  const std::string_view dtype = text.substr(dtype_colon + 1, shape_colon - dtype_colon - 1);
  constexpr std::array kDTypes = {h5::DType::kFloat32, h5::DType::kFloat64, h5::DType::kUInt16,
                                  h5::DType::kUInt8, h5::DType::kInt32};
  const auto found =
      std::ranges::find_if(kDTypes, [&](h5::DType t) { return dtype == h5::dtype_name(t); });
  if (found == kDTypes.end())
    throw UsageError(spec + ": " + quote(std::string(dtype)) + " is not an element type",
                     "use float32, float64, uint16, uint8 or int32");
  r.dtype = *found;

  const std::vector<std::string_view> extents = split(text.substr(shape_colon + 1), ',');
  if (extents.size() > H5S_MAX_RANK)
    throw UsageError(spec + " has " + std::to_string(extents.size()) + " extents",
                     "HDF5 datasets have at most " + std::to_string(H5S_MAX_RANK));
  for (std::string_view e : extents) {
    std::size_t n = 0;
    const auto [end, err] = std::from_chars(e.data(), e.data() + e.size(), n);
    // from_chars takes no sign or space, but it would stop at "3x" having read 3.
    if (e.empty() || err != std::errc() || end != e.data() + e.size())
      throw UsageError(spec + ": extent " + quote(std::string(e)) + " is not a whole number",
                       example);
    r.shape.push_back(n);
  }
  return r;
}

Json describe(const fs::path& path, const InspectOptions& opt) {
  const Format format = detect_format(path);
  Json d;
  d["path"] = path.string();
  d["format"] = format_name(format);
  std::error_code ec;
  d["bytes"] = fs::file_size(path, ec);
  if (ec)
    throw Error("cannot read " + quote(path.string()) + ": " + ec.message(),
                "check that it is readable");
  if (!opt.require.empty() && format != Format::kHdf5)
    throw Error(quote(path.string()) + " is " +
                    (format == Format::kExr ? "an OpenEXR image" : "a manifest") +
                    ", not an HDF5 file, so it has no datasets to require",
                "check that this is the right file");
  switch (format) {
    case Format::kHdf5:
      describe_hdf5(path, opt, d);
      break;
    case Format::kExr:
      describe_exr(path, d);
      break;
    case Format::kManifest:
      describe_manifest(path, opt, d);
      return d;
  }
  describe_sidecar(path, opt, d);
  return d;
}

std::string describe_text(const Json& d) {
  const std::string format = d.at("format");
  std::string out = d.at("path").get<std::string>() + ": ";
  const std::string bytes = std::to_string(d.at("bytes").get<std::uintmax_t>()) + " bytes\n";
  if (format == "hdf5") {
    out += "HDF5 file, " + bytes;
    if (!d.at("attributes").empty()) out += "  attributes:\n";
    attribute_lines(d.at("attributes"), "    ", out);
    for (const Json& ds : d.at("datasets")) {
      out += "  " + ds.at("name").get<std::string>() + ": " + ds.at("dtype").get<std::string>() +
             " " + shape_text(ds.at("shape")) + "\n";
      attribute_lines(ds.at("attributes"), "    ", out);
    }
  } else if (format == "openexr") {
    out += "OpenEXR image, " + bytes;
    out += "  size: " + std::to_string(d.at("width").get<int>()) + "x" +
           std::to_string(d.at("height").get<int>()) + "\n  channels:";
    for (const Json& c : d.at("channels")) out += " " + c.get<std::string>();
    out += "\n";
    if (!d.at("attributes").empty()) out += "  attributes:\n";
    attribute_lines(d.at("attributes"), "    ", out);
  } else {
    out += "manifest " + d.at("schema").get<std::string>() + " written by " +
           d.at("tool").get<std::string>() + " " + d.at("version").get<std::string>() + ", " +
           bytes;
    out += "  inputs: " + d.at("inputs").dump() + "\n  outputs: " + d.at("outputs").dump() + "\n";
    if (!d.at("stats").empty()) out += "  stats:\n";
    attribute_lines(d.at("stats"), "    ", out);
    if (d.contains("verified"))
      out += "  verified: " + d.at("verified").dump() + " outputs match their hashes\n";
  }
  if (d.contains("manifest"))
    out += "  manifest: " + d.at("manifest").at("path").get<std::string>() + " (" +
           d.at("manifest").at("schema").get<std::string>() + ", written by " +
           d.at("manifest").at("tool").get<std::string>() + ")\n";
  if (d.contains("hash"))
    out += "  hash: " + d.at("hash").get<std::string>() + " (matches the manifest)\n";
  return out;
}

}  // namespace tl::io
