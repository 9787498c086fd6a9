#pragma once
// Describing and checking translucent files, for people and scripts (sss-info, tests).
//
// describe() looks at one file and returns what it holds as JSON: an HDF5 file (every
// dataset with its element type, shape and attributes, and the root attributes), an OpenEXR
// image (size, channels, string attributes) or a manifest (schema, tool, version, how many
// inputs and outputs, stats). Beside a data file X it reads the manifest X.json too, when
// there is one. It can also check what it reads: the manifest's kind, datasets of a given
// element type and shape, and that the bytes are those the manifest recorded. Only metadata
// is read from HDF5 files, so describing a multi-GB file is quick; --verify hashes it all.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "io/h5.h"
#include "io/manifest.h"

namespace tl::io {

namespace fs = std::filesystem;

enum class Format { kHdf5, kExr, kManifest };

// "hdf5", "openexr", "manifest": the `format` field of a description.
const char* format_name(Format f);

// By the first bytes (the HDF5 and OpenEXR signatures, a JSON object), else by the extension
// (.h5/.hdf5, .exr, .json), so that a damaged file still gets its format's own message.
// Throws tl::Error for a missing file or one that is none of these.
Format detect_format(const fs::path& path);

// A dataset an HDF5 file must hold.
struct DatasetRequirement {
  std::string name;  // "/responses"
  h5::DType dtype = h5::DType::kFloat32;
  h5::Shape shape;  // 0 = any extent
};

// Parses "NAME:DTYPE:SHAPE", e.g. "/responses:float32:0,0,15,15,3": SHAPE is 1 to 32 whole
// extents separated by commas, 0 meaning any. Strict: throws tl::UsageError naming `what`
// (the option) and the text when any part is missing, empty or not a number.
DatasetRequirement parse_requirement(std::string_view text, std::string_view what);

struct InspectOptions {
  std::string expect_kind = {};                  // the manifest must be of this kind; empty: any
  std::vector<DatasetRequirement> require = {};  // each must be in the (HDF5) file
  // The file's hash must be the one its manifest's `outputs` records for its name; for a
  // manifest, every output in its folder must match.
  bool verify = false;
};

// Describes the file `path` and makes the checks `opt` asks for.
// [out] a JSON object: `path` (as given), `format`, `bytes`, then per format
//   hdf5      `attributes` (root, {name: value}), `datasets` [{name, dtype, shape, attributes}]
//   openexr   `width`, `height`, `channels` (["Y"] or ["R", "G", "B"]), `attributes`
//   manifest  `schema`, `tool`, `version`, `inputs`, `outputs` (counts), `stats`
// and for a data file with a manifest beside it `manifest` {path, schema, tool}; with
// opt.verify, `hash` (data file) or `verified` (manifest: the outputs checked).
// Throws tl::Error naming the file for a missing, damaged or unreadable file and for every
// failed check.
Json describe(const fs::path& path, const InspectOptions& opt = {});

// The description as indented text for a terminal, ending in a newline.
std::string describe_text(const Json& description);

}  // namespace tl::io
