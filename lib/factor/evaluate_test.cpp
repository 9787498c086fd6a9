#include "factor/evaluate.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <functional>

#include "factor/responses_model.h"
#include "factor/test_responses.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using testing::grid;
using ::testing::HasSubstr;
using testing::write_responses;

using test_support::error_message;

float value(int x, int y, int dx, int dy, int c) {
  return (1.0f + 0.1f * float((x * 7 + y * 3) % 5)) * std::exp(-0.5f * float(dx * dx + dy * dy)) *
         (1 + 0.2f * c);
}

// A model that is the reference with every value passed through `edit`.
class Edited : public Model {
 public:
  using Edit = std::function<float(int x, int y, int dx, int dy, int c, float v)>;
  Edited(const fs::path& reference, Edit edit, std::size_t bytes = 1000)
      : base_(reference), edit_(std::move(edit)), bytes_(bytes) {}
  std::string method() const override { return "edited"; }
  const responses::Info& info() const override { return base_.info(); }
  void response(int x, int y, std::span<float> out) const override {
    base_.response(x, y, out);
    const int k = info().kernel_size, h = k / 2;
    for (int dy = -h; dy <= h; ++dy)
      for (int dx = -h; dx <= h; ++dx)
        for (int c = 0; c < 3; ++c) {
          float& v = out[responses::window_index(k, dx, dy, c)];
          v = edit_(x, y, dx, dy, c, v);
        }
  }
  std::size_t factored_bytes() const override { return bytes_; }

 private:
  ResponsesModel base_;
  Edit edit_;
  std::size_t bytes_;
};

class EvaluateTest : public test_support::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    ref_ = dir_ / "ref.h5";
  }
  fs::path ref_;
};

TEST_F(EvaluateTest, TheReferenceAsItsOwnModelHasNoErrorAndRatioOne) {
  write_responses(ref_, grid(9, 7, 5), value);
  const ResponsesModel model(ref_);
  const responses::Reader rd(ref_);
  const Evaluation e = evaluate(model, "ref.h5", rd);
  EXPECT_EQ(e.method, "responses");
  EXPECT_EQ(e.evaluated, 63);
  EXPECT_EQ(e.relative_min, 0.0);
  EXPECT_EQ(e.relative_avg, 0.0);
  EXPECT_EQ(e.relative_max, 0.0);
  EXPECT_EQ(e.rmse, 0.0);
  EXPECT_FALSE(e.psnr.has_value());
  EXPECT_EQ(e.original_bytes, std::size_t(63) * 25 * 3 * 4);
  EXPECT_EQ(e.factored_bytes, e.original_bytes);
  EXPECT_EQ(e.ratio, 1.0);
  EXPECT_EQ(ratio_string(e.ratio), "1/1");
  for (float v : e.error_map) EXPECT_EQ(v, 0.0f);
}

TEST_F(EvaluateTest, AScaledModelHasThatRelativeErrorEverywhere) {
  const auto info = grid(8, 6, 5);
  write_responses(ref_, info, value);
  const Edited model(ref_, [](int, int, int, int, int, float v) { return v * 1.25f; });
  const responses::Reader rd(ref_);
  const Evaluation e = evaluate(model, "m", rd);
  EXPECT_NEAR(e.relative_min, 0.25, 1e-6);
  EXPECT_NEAR(e.relative_avg, 0.25, 1e-6);
  EXPECT_NEAR(e.relative_max, 0.25, 1e-6);
  // The squared reading: 0.25^2.
  EXPECT_NEAR(e.squared_min, 0.0625, 1e-6);
  EXPECT_NEAR(e.squared_avg, 0.0625, 1e-6);
  EXPECT_NEAR(e.squared_max, 0.0625, 1e-6);
  EXPECT_EQ(e.negative_count, 0);
  EXPECT_EQ(e.negative_share, 0.0);
  for (float v : e.error_map) EXPECT_NEAR(v, 0.25f, 1e-6f);
  // RMSE = 0.25 * sqrt(mean of R^2 over the support); the peak is R at d = 0 in blue.
  double sum = 0, peak = 0;
  long n = 0;
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 8; ++x)
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx)
          for (int c = 0; c < 3; ++c) {
            if (!in_support(info, x, y, dx, dy)) continue;
            const double r = value(x, y, dx, dy, c);
            sum += r * r;
            peak = std::max(peak, r);
            ++n;
          }
  EXPECT_NEAR(e.rmse, 0.25 * std::sqrt(sum / n), 1e-6);
  EXPECT_NEAR(e.peak, peak, 1e-6);
  ASSERT_TRUE(e.psnr.has_value());
  EXPECT_NEAR(*e.psnr, 20 * std::log10(peak / (0.25 * std::sqrt(sum / n))), 1e-4);
  EXPECT_EQ(e.factored_bytes, 1000u);
  EXPECT_NEAR(e.ratio, 1000.0 / (48 * 25 * 12), 1e-12);
}

TEST_F(EvaluateTest, NegativeValuesAreCountedWithTheirShare) {
  const auto info = grid(6, 5, 3);
  write_responses(ref_, info, [](int, int, int, int, int) { return 1.0f; });
  // The model: -0.5 at the window's centre of point (2, 2), red only; 1 elsewhere.
  const Edited model(ref_, [](int x, int y, int dx, int dy, int c, float v) {
    return x == 2 && y == 2 && dx == 0 && dy == 0 && c == 0 ? -0.5f : v;
  });
  const responses::Reader rd(ref_);
  const Evaluation e = evaluate(model, "m", rd);
  EXPECT_EQ(e.negative_count, 1);
  EXPECT_EQ(e.negative_min, -0.5);
  // Every support entry is 1 but the one at -0.5.
  EXPECT_NEAR(e.negative_share, 0.5 / (double(e.entries) - 1 + 0.5), 1e-12);
  const io::Json j = evaluation_json(e, "m", "m.h5", "r.h5");
  EXPECT_EQ(j["negative"]["count"], 1);
  EXPECT_NEAR(j["negative"]["fraction"].get<double>(), 1.0 / double(e.entries), 1e-12);
  EXPECT_NEAR(j["relative_error_squared"]["max"].get<double>(), e.squared_max, 1e-15);
}

TEST_F(EvaluateTest, OnlyTheSupportAndValidPointsCount) {
  const auto info = grid(6, 6, 5);
  std::vector<std::uint8_t> valid(36, 1);
  valid[14] = 0;  // (2, 2): not measured
  write_responses(
      ref_, info,
      [](int x, int y, int dx, int dy, int c) {
        return x == 4 && y == 0 ? 0.0f : value(x, y, dx, dy, c);  // (4, 0): dark
      },
      valid);
  // Wrong everywhere outside the grid, at the unmeasured point and at one entry of (1, 1).
  const Edited model(ref_, [&](int x, int y, int dx, int dy, int c, float v) {
    if (!in_support(info, x, y, dx, dy)) return 100.0f;
    if (x == 2 && y == 2) return 100.0f;
    if (x == 1 && y == 1 && dx == 1 && dy == 0 && c == 2) return v + 0.5f;
    return v;
  });
  const responses::Reader rd(ref_);
  const Evaluation e = evaluate(model, "m", rd);
  EXPECT_EQ(e.unmeasured, 1);
  EXPECT_EQ(e.dark, 1);
  EXPECT_EQ(e.evaluated, 34);
  double norm = 0;
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx)
      for (int c = 0; c < 3; ++c)
        if (in_support(info, 1, 1, dx, dy)) norm += std::pow(value(1, 1, dx, dy, c), 2);
  EXPECT_NEAR(e.error_map[7], 0.5 / std::sqrt(norm), 1e-6);
  EXPECT_EQ(e.relative_min, 0.0);
  EXPECT_NEAR(e.relative_max, 0.5 / std::sqrt(norm), 1e-6);
  EXPECT_NEAR(e.relative_avg, 0.5 / std::sqrt(norm) / 34, 1e-7);
  EXPECT_EQ(e.error_map[14], 0.0f);
  EXPECT_EQ(e.error_map[4], 0.0f);
}

TEST_F(EvaluateTest, FiguresDoNotDependOnBlocksOrThreads) {
  write_responses(ref_, grid(11, 13, 7), value);
  const Edited model(ref_, [](int x, int y, int dx, int, int c, float v) {
    return v * (1 + 0.01f * float((x + 2 * y + dx + c) % 7));
  });
  const responses::Reader rd(ref_);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  EvaluateOptions one_row;
  one_row.block_bytes = 1;
  const Evaluation a = evaluate(model, "m", rd, one_row);
  omp_set_num_threads(2);
  const Evaluation b = evaluate(model, "m", rd);
  omp_set_num_threads(threads);
  EXPECT_EQ(a.relative_avg, b.relative_avg);
  EXPECT_EQ(a.rmse, b.rmse);
  EXPECT_EQ(a.error_map, b.error_map);
}

TEST_F(EvaluateTest, MismatchedGridsOrKernelsAreRefused) {
  write_responses(ref_, grid(8, 6, 5), value);
  write_responses(dir_ / "other.h5", grid(8, 6, 7), value);
  write_responses(dir_ / "wide.h5", grid(9, 6, 5), value);
  const responses::Reader rd(ref_);
  EXPECT_THAT(
      error_message([&] { evaluate(ResponsesModel(dir_ / "other.h5"), "other.h5", rd); }),
      HasSubstr("model 'other.h5' covers a 8x6 grid with K = 7, reference '" + ref_.string() +
                "' a 8x6 grid with K = 5; compare a model with the "
                "responses it was fitted to"));
  EXPECT_THAT(error_message([&] { evaluate(ResponsesModel(dir_ / "wide.h5"), "wide.h5", rd); }),
              HasSubstr("covers a 9x6 grid"));
}

TEST_F(EvaluateTest, AllDarkReferencesHaveNothingToCompare) {
  write_responses(ref_, grid(3, 3, 3), [](int, int, int, int, int) { return 0.0f; });
  const responses::Reader rd(ref_);
  EXPECT_THAT(error_message([&] { evaluate(ResponsesModel(ref_), "m", rd); }),
              HasSubstr("no valid, non-zero response"));
}

TEST(EvaluateReport, RatiosBytesAndRows) {
  EXPECT_EQ(ratio_string(1.0 / 69.2), "1/69");
  EXPECT_EQ(ratio_string(2.5), "2.50");
  EXPECT_EQ(bytes_string(898'000'000), "898.00 MB");
  EXPECT_EQ(bytes_string(1'600'000'000), "1.60 GB");
  EXPECT_EQ(bytes_string(13'400), "13.4 kB");
  Evaluation e;
  e.method = "nmf";
  e.width = e.height = 32;
  e.kernel_size = 15;
  e.relative_min = 0.002;
  e.relative_avg = 0.031;
  e.relative_max = 0.05;
  e.rmse = 0.001;
  e.psnr = 40.0;
  e.original_bytes = 2'764'800;
  e.factored_bytes = 40'000;
  e.ratio = 40'000.0 / 2'764'800;
  e.squared_avg = 0.00125;
  e.entries = 1000;
  e.negative_count = 25;
  EXPECT_EQ(markdown_row(e, "a|b"),
            "| a\\|b | nmf | 32x32 | 15 | 2.76 MB | 40.0 kB | 1/69 | 0.002 / 0.031 / 0.050 | "
            "0.00125 | 0.001000 | 40.00 | 2.5% | - |\n");
  EXPECT_THAT(markdown_row(e, "a", 0.0472), ::testing::EndsWith("| 2.5% | 0.0472 |\n"));
  const io::Json j = evaluation_json(e, "a", "m.h5", "r.h5");
  EXPECT_EQ(j["relative_error"]["avg"], 0.031);
  EXPECT_EQ(j["ratio_text"], "1/69");
  e.psnr.reset();
  EXPECT_TRUE(evaluation_json(e, "a", "m.h5", "r.h5")["psnr_db"].is_null());
}

TEST(EvaluateReport, TablesGainRowsAndReplaceRowsOfTheSameName) {
  const std::string a = "| a | x |\n", b = "| b | y |\n", a2 = "| a | z |\n";
  std::string t = upsert_markdown_row("", "t.md", "a", a);
  EXPECT_EQ(t, markdown_header() + a);
  t = upsert_markdown_row(t, "t.md", "b", b);
  EXPECT_EQ(t, markdown_header() + a + b);
  t = upsert_markdown_row(t, "t.md", "a", a2);
  EXPECT_EQ(t, markdown_header() + a2 + b);
  EXPECT_THAT(error_message([] { upsert_markdown_row("# notes\n", "t.md", "a", "| a |\n"); }),
              HasSubstr("'t.md' is not a table that sss-eval writes"));
}

}  // namespace
}  // namespace tl::factor
