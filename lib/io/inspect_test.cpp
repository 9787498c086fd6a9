#include "io/inspect.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "io/exr.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::io {
namespace {

using ::testing::HasSubstr;

// The message of the tl::Error `f` throws; a failure when it throws none.
using test_support::error_message;

void write_text(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

class InspectTest : public test_support::TempDirTest {
 protected:

  // Root attributes, a nested float32 dataset with attributes, a bare uint8 one.
  fs::path write_h5(const std::string& name) {
    const fs::path p = dir_ / name;
    h5::File f = h5::File::create(p);
    f.set("tool", "inspect_test");
    f.set("gain", 2.5);
    f.set("frames", 12);
    f.set("sizes", std::vector<std::int64_t>{3, 4});
    h5::Dataset r = f.create_dataset("/group/responses", h5::DType::kFloat32, {4, 2, 3});
    r.write_all<float>(std::vector<float>(24, 0.5f));
    r.set("units", "W/sr");
    f.create_dataset("/mask", h5::DType::kUInt8, {7})
        .write_all<std::uint8_t>(std::vector<std::uint8_t>(7, 1));
    f.close();
    return p;
  }

  fs::path write_exr(const std::string& name) {
    exr::Image image(5, 3, 3);
    image.attributes["cfa"] = "RGGB";
    const fs::path p = dir_ / name;
    exr::write(p, image);
    return p;
  }

  // The manifest X.json of a data file X, recording X as its one output.
  fs::path write_sidecar(const fs::path& data, const std::string& schema = "responses/1") {
    Manifest m(schema, "inspect_test", {"inspect_test"});
    m.add_output(data, {}, {}, data.parent_path());
    m.stats()["frames"] = 12;
    m.write(manifest_path(data));
    return manifest_path(data);
  }

};

using InspectFormat = InspectTest;
using InspectHdf5 = InspectTest;
using InspectExr = InspectTest;
using InspectManifest = InspectTest;
using InspectSidecar = InspectTest;

TEST_F(InspectFormat, SignatureFirstThenExtension) {
  const fs::path h5 = write_h5("data.h5");
  fs::copy_file(h5, dir_ / "renamed.dat");
  fs::copy_file(write_exr("image.exr"), dir_ / "image.h5");
  write_text(dir_ / "m.json", "not json");
  write_text(dir_ / "object", "  {\"schema\": \"x/1\"}");
  write_text(dir_ / "empty.exr", "");
  EXPECT_EQ(detect_format(h5), Format::kHdf5);
  EXPECT_EQ(detect_format(dir_ / "renamed.dat"), Format::kHdf5);
  EXPECT_EQ(detect_format(dir_ / "image.h5"), Format::kExr);
  EXPECT_EQ(detect_format(dir_ / "m.json"), Format::kManifest);
  EXPECT_EQ(detect_format(dir_ / "object"), Format::kManifest);
  EXPECT_EQ(detect_format(dir_ / "empty.exr"), Format::kExr);
  EXPECT_STREQ(format_name(Format::kExr), "openexr");
}

TEST_F(InspectFormat, MissingFolderAndUnknownFilesThrow) {
  write_text(dir_ / "notes.txt", "hello");
  EXPECT_THAT(error_message([&] { detect_format(dir_ / "none.h5"); }),
              HasSubstr("none.h5' does not exist; check the path"));
  EXPECT_THAT(error_message([&] { detect_format(dir_); }), HasSubstr("is a folder"));
  EXPECT_THAT(error_message([&] { detect_format(dir_ / "notes.txt"); }),
              HasSubstr("notes.txt' is neither an HDF5 file, an OpenEXR image nor a JSON"));
}

TEST(InspectRequirement, ParsesNameDtypeAndShape) {
  const DatasetRequirement r = parse_requirement("/responses:float32:0,0,15,15,3", "--require");
  EXPECT_EQ(r.name, "/responses");
  EXPECT_EQ(r.dtype, h5::DType::kFloat32);
  EXPECT_EQ(r.shape, (h5::Shape{0, 0, 15, 15, 3}));
  const DatasetRequirement colon = parse_requirement("odd:name:uint8:7", "--require");
  EXPECT_EQ(colon.name, "odd:name");
  EXPECT_EQ(colon.dtype, h5::DType::kUInt8);
  EXPECT_EQ(colon.shape, h5::Shape{7});
}

TEST(InspectRequirement, RejectsMalformedSpecsAsUsageErrors) {
  for (const char* bad :
       {"", "/x", "/x:float32", ":float32:1", "/:float32:1", "/x:float33:1", "/x::1",
        "/x:float32:", "/x:float32:1,,2", "/x:float32:-1", "/x:float32:+1", "/x:float32: 1",
        "/x:float32:3x", "/x:float32:1.5", "/x:float32:99999999999999999999999",
        "/x:float32:1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1"}) {
    try {
      parse_requirement(bad, "--require");
      ADD_FAILURE() << "accepted " << bad;
    } catch (const UsageError& e) {
      EXPECT_THAT(e.message(), HasSubstr("--require: '" + std::string(bad) + "'"));
    }
  }
}

TEST_F(InspectHdf5, DescribesEveryDatasetWithShapeDtypeAndAttributes) {
  const Json d = describe(write_h5("data.h5"));
  EXPECT_EQ(d["format"], "hdf5");
  EXPECT_EQ(d["bytes"], fs::file_size(dir_ / "data.h5"));
  EXPECT_EQ(d["attributes"],
            Json::parse(R"({"frames": 12, "gain": 2.5, "sizes": [3, 4], "tool": "inspect_test"})"));
  ASSERT_EQ(d["datasets"].size(), 2u);
  EXPECT_EQ(d["datasets"][0], Json::parse(R"({"name": "/group/responses", "dtype": "float32",
                                              "shape": [4, 2, 3],
                                              "attributes": {"units": "W/sr"}})"));
  EXPECT_EQ(d["datasets"][1]["name"], "/mask");
  EXPECT_EQ(d["datasets"][1]["dtype"], "uint8");
  EXPECT_FALSE(d.contains("manifest")) << "there is none beside it";
}

TEST_F(InspectHdf5, RequireChecksPresenceDtypeAndShape) {
  const fs::path p = write_h5("data.h5");
  auto require = [&](const std::string& spec) {
    describe(p, {.require = {parse_requirement(spec, "--require")}});
  };
  EXPECT_NO_THROW(require("/group/responses:float32:4,2,3"));
  EXPECT_NO_THROW(require("group/responses:float32:0,0,3"));
  EXPECT_THAT(error_message([&] { require("/responses:float32:0,0,3"); }),
              HasSubstr("data.h5' has no dataset '/responses'"));
  EXPECT_THAT(error_message([&] { require("/mask:float32:7"); }),
              HasSubstr("dataset '/mask' is uint8 [7], expected float32 [7]"));
  EXPECT_THAT(error_message([&] { require("/mask:uint8:7,1"); }),
              HasSubstr("is uint8 [7], expected uint8 [7, 1]"));
  const fs::path exr = write_exr("image.exr");
  EXPECT_THAT(error_message([&] {
                describe(exr, {.require = {parse_requirement("/x:uint8:1", "--require")}});
              }),
              HasSubstr("image.exr' is an OpenEXR image, not an HDF5 file"));
}

TEST_F(InspectHdf5, DamagedFilesThrowNamingTheFile) {
  const fs::path good = write_h5("data.h5");
  const std::string bytes = read_file(good);
  write_text(dir_ / "cut.h5", bytes.substr(0, bytes.size() / 2));
  write_text(dir_ / "garbage.h5", std::string(4096, '\x5a'));
  write_text(dir_ / "empty.h5", "");
  EXPECT_THAT(error_message([&] { describe(dir_ / "cut.h5"); }), HasSubstr("cut.h5' is truncated"));
  EXPECT_THAT(error_message([&] { describe(dir_ / "garbage.h5"); }),
              HasSubstr("garbage.h5' is not an HDF5 file"));
  EXPECT_THAT(error_message([&] { describe(dir_ / "empty.h5"); }),
              HasSubstr("empty.h5' is empty (0 bytes)"));
}

TEST_F(InspectExr, DescribesSizeChannelsAndStringAttributes) {
  const Json d = describe(write_exr("image.exr"));
  EXPECT_EQ(d["format"], "openexr");
  EXPECT_EQ(d["width"], 5);
  EXPECT_EQ(d["height"], 3);
  EXPECT_EQ(d["channels"], Json::parse(R"(["R", "G", "B"])"));
  EXPECT_EQ(d["attributes"], Json::parse(R"({"cfa": "RGGB"})"));
}

TEST_F(InspectExr, TruncatedImageThrowsNamingTheFile) {
  const std::string bytes = read_file(write_exr("image.exr"));
  write_text(dir_ / "cut.exr", bytes.substr(0, bytes.size() - 20));
  EXPECT_THAT(error_message([&] { describe(dir_ / "cut.exr"); }), HasSubstr("cut.exr'"));
}

TEST_F(InspectManifest, DescribesTheEnvelope) {
  const fs::path data = write_h5("data.h5");
  const Json d = describe(write_sidecar(data));
  EXPECT_EQ(d["format"], "manifest");
  EXPECT_EQ(d["schema"], "responses/1");
  EXPECT_EQ(d["tool"], "inspect_test");
  EXPECT_EQ(d["inputs"], 0);
  EXPECT_EQ(d["outputs"], 1);
  EXPECT_EQ(d["stats"], Json::parse(R"({"frames": 12})"));
  EXPECT_FALSE(d.contains("manifest")) << "a manifest has no manifest beside it";
}

TEST_F(InspectManifest, ExpectChecksTheKind) {
  const fs::path m = write_sidecar(write_h5("data.h5"));
  EXPECT_NO_THROW(describe(m, {.expect_kind = "responses"}));
  EXPECT_THAT(error_message([&] { describe(m, {.expect_kind = "patterns"}); }),
              HasSubstr("is a 'responses/1' manifest, expected 'patterns/1'"));
}

TEST_F(InspectManifest, NonJsonAndSchemaLessFilesThrow) {
  write_text(dir_ / "broken.json", "{\"schema\": ");
  write_text(dir_ / "plain.json", "[1, 2]");
  write_text(dir_ / "newer.json", R"({"schema": "responses/9"})");
  EXPECT_THAT(error_message([&] { describe(dir_ / "broken.json"); }), HasSubstr("not valid JSON"));
  EXPECT_THAT(error_message([&] { describe(dir_ / "plain.json"); }),
              HasSubstr("has no \"schema\" field"));
  EXPECT_EQ(describe(dir_ / "newer.json")["schema"], "responses/9")
      << "any version without --expect";
  EXPECT_THAT(error_message([&] { describe(dir_ / "newer.json", {.expect_kind = "responses"}); }),
              HasSubstr("newer than this build reads"));
}

TEST_F(InspectManifest, VerifyChecksEveryOutputInItsFolder) {
  const fs::path a = write_h5("a.h5");
  const fs::path b = write_exr("b.exr");
  Manifest m("responses/1", "inspect_test", {"inspect_test"});
  m.add_output(a, {}, {}, dir_);
  m.add_output(b, {}, {}, dir_);
  m.write(dir_ / "set.json");
  EXPECT_EQ(describe(dir_ / "set.json", {.verify = true})["verified"], 2);
  write_text(b, "changed");
  EXPECT_EQ(error_message([&] { describe(dir_ / "set.json", {.verify = true}); }),
            "'" + b.string() + "' does not match its manifest '" + (dir_ / "set.json").string() +
                "' (hash differs); re-run the tool that wrote it");
  fs::remove(b);
  EXPECT_THAT(error_message([&] { describe(dir_ / "set.json", {.verify = true}); }),
              HasSubstr("b.exr', an output of manifest"));
}

TEST_F(InspectSidecar, ManifestBesideADataFileIsDescribed) {
  const fs::path data = write_h5("data.h5");
  write_sidecar(data);
  const Json d = describe(data);
  EXPECT_EQ(d["manifest"], Json::parse(R"({"path": ")" + manifest_path(data).string() +
                                       R"(", "schema": "responses/1", "tool": "inspect_test"})"));
  EXPECT_FALSE(d.contains("hash")) << "hashing only with verify";
  EXPECT_NO_THROW(describe(data, {.expect_kind = "responses"}));
  EXPECT_THAT(error_message([&] { describe(data, {.expect_kind = "patterns"}); }),
              HasSubstr("expected 'patterns/1'"));
  write_text(manifest_path(data), "garbage");
  EXPECT_THAT(error_message([&] { describe(data); }), HasSubstr("data.h5.json' is not valid JSON"));
}

TEST_F(InspectSidecar, VerifyComparesTheRecordedHash) {
  const fs::path data = write_exr("image.exr");
  write_sidecar(data);
  EXPECT_THAT(describe(data, {.verify = true})["hash"].get<std::string>(), HasSubstr("sha256:"));
  exr::Image other(5, 3, 3);
  other.pixels[0] = 1;
  exr::write(data, other);
  EXPECT_EQ(error_message([&] { describe(data, {.verify = true}); }),
            "'" + data.string() + "' does not match its manifest '" + manifest_path(data).string() +
                "' (hash differs); re-run the tool that wrote it");
}

TEST_F(InspectSidecar, VerifyAndExpectNeedTheManifest) {
  const fs::path data = write_h5("data.h5");
  EXPECT_THAT(error_message([&] { describe(data, {.verify = true}); }),
              HasSubstr("data.h5' has no manifest"));
  EXPECT_THAT(error_message([&] { describe(data, {.expect_kind = "responses"}); }),
              HasSubstr("data.h5.json' does not exist"));
  const fs::path other = write_h5("other.h5");
  fs::copy_file(write_sidecar(other), manifest_path(data));
  EXPECT_THAT(error_message([&] { describe(data, {.verify = true}); }),
              HasSubstr("data.h5' is not among the outputs of its manifest"));
}

TEST_F(InspectSidecar, TextNamesEverythingTheJsonHas) {
  const fs::path data = write_h5("data.h5");
  write_sidecar(data);
  const std::string h5 = describe_text(describe(data, {.verify = true}));
  EXPECT_THAT(h5, HasSubstr("data.h5: HDF5 file, "));
  EXPECT_THAT(h5, HasSubstr("\n    gain = 2.5\n"));
  EXPECT_THAT(h5, HasSubstr("\n    tool = \"inspect_test\"\n"));
  EXPECT_THAT(h5, HasSubstr("\n  /group/responses: float32 [4, 2, 3]\n    units = \"W/sr\"\n"));
  EXPECT_THAT(h5, HasSubstr("\n  /mask: uint8 [7]\n"));
  EXPECT_THAT(h5, HasSubstr("(responses/1, written by inspect_test)"));
  EXPECT_THAT(h5, HasSubstr("(matches the manifest)"));
  EXPECT_THAT(describe_text(describe(write_exr("image.exr"))),
              HasSubstr("size: 5x3\n  channels: R G B\n  attributes:\n    cfa = \"RGGB\"\n"));
  EXPECT_THAT(describe_text(describe(manifest_path(data))),
              HasSubstr("manifest responses/1 written by inspect_test"));
}

}  // namespace
}  // namespace tl::io
