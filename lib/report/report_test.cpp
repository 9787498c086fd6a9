#include "report/report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <functional>

#include "io/atomic.h"
#include "io/hash.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::reports {
namespace {

using ::testing::HasSubstr;

using test_support::error_message;

class ReportTest : public test_support::TempDirTest {
 protected:

  void write_json(const fs::path& path, const io::Json& doc) { io::write_file_atomic(path, doc.dump(2)); }

  // A model file and its manifest, as nmf writes them.
  fs::path model(const std::string& name, const std::string& bytes, int terms) {
    const fs::path p = dir_ / name;
    io::write_file_atomic(p, bytes);
    write_json(io::manifest_path(p), {{"schema", "model-nmf/1"},
                                      {"terms", terms},
                                      {"clusters", 2},
                                      {"timing", {{"seconds", 12.5}}}});
    return p;
  }

  // An evaluation manifest of `model` with the given average relative error.
  fs::path evaluation(const std::string& name, const fs::path& model, double avg, int w = 32) {
    const fs::path p = dir_ / (name + ".exr.json");
    write_json(p, {{"schema", "evaluation/1"},
                   {"inputs", {{{"path", model.string()}, {"hash", io::hash_file(model)}}}},
                   {"method", "nmf"},
                   {"grid", {w, 32}},
                   {"kernel_size", 15},
                   {"stats",
                    {{"relative_error", {{"min", avg / 2}, {"avg", avg}, {"max", avg * 3}}},
                     {"rmse", avg / 10},
                     {"psnr_db", 40.0},
                     {"original_bytes", 2764800},
                     {"factored_bytes", 55296},
                     {"ratio", 0.02},
                     {"ratio_text", "1/50"}}}});
    return p;
  }

};

TEST_F(ReportTest, GathersAcquisitionAndMethodFigures) {
  write_json(dir_ / "homography.json",
             {{"schema", "homography/1"}, {"stats", {{"rms_px", 0.2}, {"truth", {{"rms_px", 0.004}, {"max_px", 0.01}}}}}});
  write_json(dir_ / "responses-error.json",
             {{"schema", "responses-error/1"},
              {"error", {{"median", 0.021}, {"p95", 0.06}, {"mean", 0.03}, {"points", 1024}}}});
  const fs::path m = model("model-nmf.h5", "model bytes", 16);
  ReportInputs in{dir_ / "homography.json", dir_ / "responses-error.json",
                  {{"nmf", m, evaluation("measured", m, 0.03), evaluation("truth", m, 0.05)}}};
  const io::Json r = build_report(in);
  EXPECT_DOUBLE_EQ(r["acquisition"]["homography_rms_px"].get<double>(), 0.004);
  EXPECT_DOUBLE_EQ(r["acquisition"]["homography_fit_rms_px"].get<double>(), 0.2);
  EXPECT_DOUBLE_EQ(r["acquisition"]["responses_vs_truth"]["median"].get<double>(), 0.021);
  EXPECT_DOUBLE_EQ(r["acquisition"]["responses_vs_truth"]["p95"].get<double>(), 0.06);
  ASSERT_EQ(r["methods"].size(), 1u);
  const io::Json& e = r["methods"][0];
  EXPECT_EQ(e["name"], "nmf");
  EXPECT_EQ(e["terms"], 16);
  EXPECT_EQ(e["clusters"], 2);
  EXPECT_EQ(e["resolution"], io::Json({32, 32}));
  EXPECT_EQ(e["kernel_size"], 15);
  EXPECT_DOUBLE_EQ(e["rel_error"]["avg"].get<double>(), 0.03);
  EXPECT_DOUBLE_EQ(e["rel_error_vs_truth"]["max"].get<double>(), 0.15);
  EXPECT_DOUBLE_EQ(e["seconds"].get<double>(), 12.5);
  EXPECT_EQ(e["ratio_text"], "1/50");
  const std::string md = report_markdown(r);
  EXPECT_THAT(md, HasSubstr("RMS 0.0040 px"));
  EXPECT_THAT(md, HasSubstr("median 0.0210, p95 0.0600"));
  EXPECT_THAT(md, HasSubstr("| nmf | 16 | 2 | 32x32 | 15 |"));
  EXPECT_THAT(md, HasSubstr("0.0250 / 0.0500 / 0.1500"));
}

TEST_F(ReportTest, TheSquaredReadingNegativesAndRelightingReachTheReport) {
  write_json(dir_ / "homography.json", {{"schema", "homography/1"}, {"stats", {{"rms_px", 0.2}}}});
  const fs::path m = model("model-nmf.h5", "model bytes", 8);
  const fs::path ev = evaluation("measured", m, 0.03);
  io::Json doc = io::Json::parse(io::read_file(ev));
  doc["stats"]["relative_error_squared"] = {{"min", 0.0002}, {"avg", 0.0012}, {"max", 0.008}};
  doc["stats"]["negative"] = {{"count", 3}, {"fraction", 0.00125}, {"min", -0.01}, {"share", 0.0001}};
  doc["stats"]["relighting"] = {
      {"projections",
       {{{"name", "white"}, {"relative_error", 0.004}, {"rmse", 0.001}, {"peak", 0.3}},
        {{"name", "natural"}, {"relative_error", 0.008}, {"rmse", 0.001}, {"peak", 0.2}}}},
      {"mean", 0.006}};
  write_json(ev, doc);
  const fs::path old = model("model-old.h5", "old bytes", 8);
  const io::Json r = build_report({dir_ / "homography.json", {},
                                   {{"nmf", m, ev, {}}, {"old", old, evaluation("older", old, 0.04), {}}}});
  const io::Json& e = r["methods"][0];
  EXPECT_DOUBLE_EQ(e["rel_error_squared"]["avg"].get<double>(), 0.0012);
  EXPECT_EQ(e["negative"]["count"], 3);
  EXPECT_DOUBLE_EQ(e["relight"]["mean"].get<double>(), 0.006);
  // An evaluation from before these figures: null, "n/a" in the tables.
  EXPECT_TRUE(r["methods"][1]["relight"].is_null());
  EXPECT_TRUE(r["methods"][1]["negative"].is_null());
  const std::string md = report_markdown(r);
  EXPECT_THAT(md, HasSubstr("| 0.00120 |"));
  EXPECT_THAT(md, HasSubstr("| 0.0013 | 0.0060 |"));
  EXPECT_THAT(md, HasSubstr("## Relighting"));
  EXPECT_THAT(md, HasSubstr("| name | white | natural | mean |"));
  EXPECT_THAT(md, HasSubstr("| nmf | 0.0040 | 0.0080 | 0.0060 |"));
}

TEST_F(ReportTest, WhatSvdGasSearchBoughtIsReported) {
  write_json(dir_ / "homography.json", {{"schema", "homography/1"}, {"stats", {{"rms_px", 0.2}}}});
  const fs::path m = model("model-svdga.h5", "ga bytes", 5);
  write_json(io::manifest_path(m), {{"schema", "model-svdga/1"},
                                     {"terms", 5},
                                     {"transform_id", 3},
                                     {"stats", {{"rmse", 0.0001}, {"id0_rmse", 0.0002}, {"gain_over_id0", 0.5},
                                                {"generations", 10}}},
                                     {"timing", {{"seconds", 8.0}, {"search_seconds", 7.5}}}});
  const fs::path n = model("model-nmf.h5", "nmf bytes", 8);
  const io::Json r = build_report({dir_ / "homography.json", {},
                                   {{"svd-ga", m, evaluation("ga", m, 0.02), {}}, {"nmf", n, evaluation("nmf", n, 0.03), {}}}});
  const io::Json& g = r["methods"][0]["search"];
  EXPECT_EQ(g["transform_id"], 3);
  EXPECT_DOUBLE_EQ(g["gain_over_id0"].get<double>(), 0.5);
  EXPECT_DOUBLE_EQ(g["search_seconds"].get<double>(), 7.5);
  EXPECT_TRUE(r["methods"][1]["search"].is_null());
  EXPECT_THAT(report_markdown(r), HasSubstr("svd-ga: the search of transform ID3 (10 generations, 7.5 s) lowered "
                                            "the RMSE by 50% against ID0's"));
}

TEST_F(ReportTest, WithoutTruthTheTruthFieldsAreNull) {
  write_json(dir_ / "homography.json", {{"schema", "homography/1"}, {"stats", {{"rms_px", 0.2}}}});
  const fs::path m = model("model-nmf.h5", "model bytes", 8);
  const io::Json r = build_report({dir_ / "homography.json", {}, {{"nmf", m, evaluation("measured", m, 0.03), {}}}});
  EXPECT_TRUE(r["acquisition"]["homography_rms_px"].is_null());
  EXPECT_TRUE(r["acquisition"]["responses_vs_truth"].is_null());
  EXPECT_TRUE(r["methods"][0]["rel_error_vs_truth"].is_null());
  EXPECT_THAT(report_markdown(r), HasSubstr("n/a (no ground truth)"));
}

TEST_F(ReportTest, AnEvaluationOfAnotherVersionOfTheModelIsRefused) {
  const fs::path m = model("model-nmf.h5", "model bytes", 8);
  const fs::path eval = evaluation("measured", m, 0.03);
  model("model-nmf.h5", "re-fitted model bytes", 8);
  EXPECT_THAT(error_message([&] { build_report({{}, {}, {{"nmf", m, eval, {}}}}); }),
              HasSubstr("scored another version of"));
}

TEST_F(ReportTest, MissingOrWrongManifestsAreClearErrors) {
  const fs::path m = model("model-nmf.h5", "model bytes", 8);
  const fs::path eval = evaluation("measured", m, 0.03);
  io::write_file_atomic(dir_ / "bare.h5", "x");
  EXPECT_THAT(error_message([&] { build_report({{}, {}, {{"nmf", dir_ / "bare.h5", eval, {}}}}); }),
              HasSubstr("has no manifest"));
  write_json(dir_ / "clusters.h5.json", {{"schema", "clusters/1"}});
  io::write_file_atomic(dir_ / "clusters.h5", "x");
  EXPECT_THAT(error_message([&] { build_report({{}, {}, {{"nmf", dir_ / "clusters.h5", eval, {}}}}); }),
              HasSubstr("is not the manifest of a model"));
  EXPECT_THAT(error_message([&] { build_report({{}, {}, {{"nmf", m, m, {}}}}); }), HasSubstr("evaluation"));
  const fs::path other = evaluation("other", m, 0.03, 24);
  EXPECT_THAT(error_message([&] { build_report({{}, {}, {{"nmf", m, eval, other}}}); }),
              HasSubstr("score different grids"));
  write_json(dir_ / "nostats.exr.json", {{"schema", "evaluation/1"},
                                          {"inputs", {{{"path", m.string()}, {"hash", io::hash_file(m)}}}},
                                          {"method", "nmf"}, {"grid", {32, 32}}, {"kernel_size", 15},
                                          {"stats", io::Json::object()}});
  EXPECT_THAT(error_message([&] { build_report({{}, {}, {{"nmf", m, dir_ / "nostats.exr.json", {}}}}); }),
              HasSubstr("lack a field"));
}

}  // namespace
}  // namespace tl::reports
