// sss-info: describes translucent files (HDF5, OpenEXR, manifests) and checks them.
#include <filesystem>
#include <iostream>
#include <string>
#include <vector>

#include "cli/tool.h"
#include "io/atomic.h"
#include "io/inspect.h"
#include "util/error.h"

namespace fs = std::filesystem;
using namespace tl;

namespace {

const char* kExamples =
    "  sss-info responses.h5 patterns/patterns.json\n"
    "      the datasets of responses.h5 (type, shape, attributes) and what the pattern set's\n"
    "      manifest records\n"
    "  sss-info -q --expect responses --require /responses:float32:0,0,15,15,3 --verify \\\n"
    "      responses.h5\n"
    "      prints nothing; exit 0 only when responses.h5 has a responses manifest, its bytes\n"
    "      are those the manifest recorded, and /responses is float32 [any, any, 15, 15, 3]\n"
    "  sss-info --json patterns/patterns.json | jq '.[0].stats'\n"
    "      one JSON object per file, in an array\n";

// A manifest kind: "responses", not "responses/1" (read_manifest would never match that).
void check_kind(const std::string& kind) {
  const bool ok =
      !kind.empty() && kind.front() >= 'a' && kind.front() <= 'z' &&
      kind.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789-") == std::string::npos;
  if (!ok)
    throw UsageError("--expect: " + quote(kind) + " is not a manifest kind",
                     "give the kind without its version, e.g. --expect patterns");
}

}  // namespace

int main(int argc, char** argv) {
  cli::Tool tool("sss-info",
                 "Describe translucent files (HDF5 datasets, OpenEXR images, manifests) and check "
                 "them: the kind of their manifest, required datasets, content hashes.",
                 kExamples);
  tool.describe_output("Write the JSON description to this file instead of stdout", {},
                       /*required=*/false);
  std::vector<std::string> files;
  tool.app()
      .add_option("FILE", files, "Files to describe: HDF5 (.h5), OpenEXR (.exr), manifests (.json)")
      ->type_name("FILE")
      ->required();
  bool json = false, verify = false;
  std::string expect;
  std::vector<std::string> require;
  tool.flag("--json", json, "Print JSON (an array, one object per file) instead of text");
  tool.option("--expect", expect, "Each file's manifest (X.json beside X, or X) is of this kind")
      ->type_name("KIND");
  tool.app()
      .add_option("--require", require,
                  "The HDF5 file holds this dataset (0 = any extent); repeatable")
      ->type_name("NAME:DTYPE:SHAPE")
      ->allow_extra_args(false);
  tool.flag("--verify", verify,
            "Each file's hash is the one its manifest records (a manifest: each output's)");

  int failed = 0;
  const int rc = tool.run(argc, argv, [&] {
    io::InspectOptions opt;
    if (!expect.empty()) check_kind(expect);
    opt.expect_kind = expect;
    opt.verify = verify;
    for (const std::string& spec : require)
      opt.require.push_back(io::parse_requirement(spec, "--require"));
    const fs::path out = tool.standard().output;
    if (!out.empty()) {
      for (const std::string& f : files) io::check_not_input(out, {f});
      io::check_output(out, tool.standard().overwrite);
    }
    const bool text = !json && out.empty() && !tool.standard().quiet;

    io::Json described = io::Json::array();
    for (const std::string& f : files) {
      try {
        described.push_back(io::describe(f, opt));
        if (text) std::cout << io::describe_text(described.back()) << std::flush;
      } catch (const Error& e) {
        // One bad file must not hide what the others hold: report it and go on.
        std::cerr << tool.name() << ": error: " << e.message() << std::endl;
        ++failed;
      }
    }
    if (json && out.empty() && !tool.standard().quiet) std::cout << described.dump(2) << "\n";
    if (out.empty()) return;
    if (failed > 0)
      throw Error(std::to_string(failed) + " of " + std::to_string(files.size()) +
                      " files failed, so " + quote(out.string()) + " was not written",
                  "fix or leave out the files named above");
    io::write_file_atomic(out, described.dump(2) + "\n");
  });
  return rc == 0 && failed > 0 ? 1 : rc;
}
