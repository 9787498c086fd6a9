#include "io/manifest.h"

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>

#include "io/hash.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::io {
namespace {

class ManifestTest : public test_support::TempDirTest {
 protected:
};

TEST(Hash, KnownSha256) {
  EXPECT_EQ(hash_bytes("abc"),
            "sha256:ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(hash_bytes(""),
            "sha256:e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST_F(ManifestTest, FileHashStreamsAndMatchesBytes) {
  std::string big(3 << 20, 'q');  // several read buffers
  big[12345] = 'z';
  write_file_atomic(dir_ / "big", big);
  EXPECT_EQ(hash_file(dir_ / "big"), hash_bytes(big));
  EXPECT_THROW(hash_file(dir_ / "missing"), Error);
}

TEST_F(ManifestTest, EnvelopeAndRoundTrip) {
  write_file_atomic(dir_ / "in.bin", "input");
  write_file_atomic(dir_ / "out.bin", "output");
  Manifest m("responses/1", "rig-sim", {"rig-sim", "truth"}, {{"kernel", 15}});
  m.add_input(dir_ / "in.bin");
  m.add_output(dir_ / "out.bin", {4, 5}, "float32", dir_);
  m.stats()["n"] = 3;
  m.timing()["seconds"] = 0.5;
  m.write(dir_ / "out.bin.json");
  const Json doc = read_manifest(dir_ / "out.bin.json", "responses");
  EXPECT_EQ(doc["tool"], "rig-sim");
  EXPECT_EQ(doc["params"]["kernel"], 15);
  EXPECT_EQ(doc["inputs"][0]["hash"], hash_bytes("input"));
  EXPECT_EQ(doc["outputs"][0]["path"], "out.bin");
  EXPECT_EQ(doc["outputs"][0]["shape"], Json({4, 5}));
  EXPECT_EQ(manifest_path("a/b.h5"), fs::path("a/b.h5.json"));
}

TEST_F(ManifestTest, RestatIgnoresTimingOnly) {
  const fs::path p = dir_ / "x.json";
  Manifest m("patterns/1", "proj-pattern");
  m.timing()["seconds"] = 1.0;
  EXPECT_EQ(m.write(p), CommitResult::kWritten);
  m.timing()["seconds"] = 2.0;
  EXPECT_EQ(m.write(p), CommitResult::kUnchanged);
  m.stats()["count"] = 1;
  EXPECT_EQ(m.write(p), CommitResult::kWritten);
}

TEST_F(ManifestTest, StagedInAGroupHashesTheTemporariesAndKeepsRestat) {
  const fs::path data = dir_ / "e.exr", sidecar = dir_ / "e.exr.json";
  {
    FileGroup g;
    write_file_atomic(g.add(data), "pixels");
    Manifest m("evaluation/1", "sss-eval");
    m.add_output(g, data);
    EXPECT_EQ(m.stage(g, sidecar), CommitResult::kWritten);
    EXPECT_FALSE(fs::exists(sidecar));  // nothing in place before the commit
    g.commit();
  }
  const Json written = read_manifest(sidecar, "evaluation");
  EXPECT_EQ(written["outputs"][0]["path"], data.string());
  EXPECT_EQ(written["outputs"][0]["hash"], hash_file(data));
  FileGroup g;
  write_file_atomic(g.add(data), "pixels");
  Manifest m("evaluation/1", "sss-eval");
  m.add_output(g, data);
  m.timing()["seconds"] = 3.0;
  EXPECT_EQ(m.stage(g, sidecar), CommitResult::kUnchanged);  // equal up to timing: kept
  EXPECT_THROW(g.temp(sidecar), Error);
}

TEST_F(ManifestTest, UnchangedStillSweepsADeadWritersTemporary) {
  // A writer killed while it staged the manifest leaves its temporary; the next run, finding
  // the manifest unchanged, makes no AtomicFile for it and must sweep it all the same.
  const fs::path p = dir_ / "x.json";
  Manifest m("patterns/1", "proj-pattern");
  ASSERT_EQ(m.write(p), CommitResult::kWritten);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    FileGroup g;
    std::ofstream(g.add(p)) << "{\"torn";
    ::_exit(0);  // dies before the commit, skipping destructors like SIGKILL would
  }
  ::waitpid(child, nullptr, 0);
  const auto temporaries = [&] {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir_))
      n += e.path().filename().string().starts_with(".x.json.tmp-");
    return n;
  };
  ASSERT_EQ(temporaries(), 1);
  EXPECT_EQ(m.write(p), CommitResult::kUnchanged);
  EXPECT_EQ(temporaries(), 0);
}

TEST_F(ManifestTest, RejectsNonJsonWrongKindAndNewerVersion) {
  write_file_atomic(dir_ / "text.json", "not json {");
  write_file_atomic(dir_ / "array.json", "[1, 2]");
  Manifest("clusters/1", "cluster").write(dir_ / "clusters.json");
  Manifest("responses/7", "future").write(dir_ / "future.json");
  Manifest("responses", "bad").write(dir_ / "malformed.json");
  auto message = [&](const char* file) {
    try {
      read_manifest(dir_ / file, "responses");
    } catch (const Error& e) {
      return e.message();
    }
    return std::string("no error");
  };
  EXPECT_NE(message("text.json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(message("array.json").find("no \"schema\""), std::string::npos);
  EXPECT_NE(message("clusters.json").find("'clusters/1' manifest, expected 'responses/1'"),
            std::string::npos);
  EXPECT_NE(message("future.json").find("newer than this build reads"), std::string::npos);
  EXPECT_NE(message("malformed.json").find("malformed schema id"), std::string::npos);
  EXPECT_NE(message("missing.json").find("does not exist"), std::string::npos);
  EXPECT_NE(message("text.json").find("text.json"), std::string::npos);
}

// Found by fuzzing: a number past a double's range made nlohmann throw out_of_range, which
// no reader caught. Every refusal is now a tl::Error.
TEST(ParseJson, EveryRefusalIsAClearError) {
  auto message = [](const std::string& text) -> std::string {
    try {
      parse_json(text, "'x.json'", "fix it");
      return "parsed";
    } catch (const Error& e) {
      return std::string(e.what()) + "; " + e.hint();
    }
  };
  EXPECT_EQ(message("{\"a\": 2e4991116}"),
            "'x.json' is not valid JSON: number overflow parsing '2e4991116'; fix it");
  EXPECT_EQ(message("{\"a\": }"), "'x.json' is not valid JSON (at byte 7); fix it");
  EXPECT_EQ(message("\"\xff\""), "'x.json' is not valid JSON (at byte 2); fix it");
  EXPECT_EQ(message("[1, 2]"), "parsed");
}

TEST(JsonInt, TakesOnlyWholeNumbersInRange) {
  const Json doc = Json::parse(
      R"({"a": 7, "neg": -3, "half": 2.5, "whole": 3.0, "wide": 1099511627776,
          "huge": 18446744073709551615, "text": "7", "none": null})");
  EXPECT_EQ(json_int(doc["a"]), 7);
  EXPECT_EQ(json_int(doc["neg"]), -3);
  EXPECT_EQ(json_int(doc["a"], 1, 7), 7);
  EXPECT_EQ(json_int(doc["a"], 8, 9), std::nullopt);
  EXPECT_EQ(json_int(doc["neg"], 0), std::nullopt);
  EXPECT_EQ(json_int(doc["half"]), std::nullopt);
  EXPECT_EQ(json_int(doc["whole"]), std::nullopt);  // written as a fraction: not an integer
  EXPECT_EQ(json_int(doc["wide"]), std::nullopt);
  EXPECT_EQ(json_int(doc["huge"]), std::nullopt);
  EXPECT_EQ(json_int(doc["text"]), std::nullopt);
  EXPECT_EQ(json_int(doc["none"]), std::nullopt);
}

}  // namespace
}  // namespace tl::io
