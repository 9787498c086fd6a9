#include "factor/model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <functional>

#include "factor/clusters.h"
#include "factor/responses_model.h"
#include "factor/test_responses.h"
#include "io/h5.h"
#include "util/error.h"
#include "util/rng.h"
#include "support/test_util.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using testing::grid;
using ::testing::HasSubstr;
using testing::write_responses;

using test_support::error_message;

float value(int x, int y, int dx, int dy, int c) {
  return 0.001f * float(1 + x + 10 * y) + 0.1f * float(dx * dx + dy * dy) + 0.01f * c;
}

class ModelTest : public test_support::TempDirTest {
 protected:
};

TEST_F(ModelTest, AResponsesFileIsAnExactModelOfItself) {
  const auto info = grid(7, 5, 3);
  write_responses(dir_ / "r.h5", info, value);
  const auto model = load_model(dir_ / "r.h5");
  EXPECT_EQ(model->method(), "responses");
  EXPECT_EQ(model->info().width, 7);
  EXPECT_EQ(model->factored_bytes(), info.bytes());
  std::vector<float> rows(info.row_floats() * 3);
  model->rows(1, 3, rows);
  const auto expected = testing::responses_of(info, value);
  EXPECT_TRUE(std::equal(rows.begin(), rows.end(), expected.begin() + info.row_floats()));
}

TEST_F(ModelTest, ResponsesModelAnswersInAnyOrderWithASmallCache) {
  const auto info = grid(6, 9, 5);
  write_responses(dir_ / "r.h5", info, value);
  const ResponsesModel model(dir_ / "r.h5", /*cache_bytes=*/1);  // two rows
  const auto all = testing::responses_of(info, value);
  Rng r(5);
  std::vector<float> one(info.window() * 3);
  for (int i = 0; i < 200; ++i) {
    const int x = int(r.below(6)), y = int(r.below(9));
    model.response(x, y, one);
    ASSERT_TRUE(
        std::equal(one.begin(), one.end(), all.begin() + (std::size_t(y) * 6 + x) * one.size()));
  }
  EXPECT_THAT(error_message([&] { model.response(6, 0, one); }), HasSubstr("outside the grid"));
}

// A model that fails at some points: rows() reports the first of them, whatever the threads.
class Failing : public Model {
 public:
  explicit Failing(responses::Info info) : info_(info) {}
  std::string method() const override { return "failing"; }
  const responses::Info& info() const override { return info_; }
  void response(int x, int y, std::span<float> out) const override {
    if ((x + y) % 5 == 3)
      throw Error("bad point (" + std::to_string(x) + ", " + std::to_string(y) + ")");
    std::fill(out.begin(), out.end(), 1.0f);
  }
  std::size_t factored_bytes() const override { return 0; }

 private:
  responses::Info info_;
};

TEST(Model, RowsRethrowsTheFirstFailingPoint) {
  const Failing m(grid(8, 8, 3));
  std::vector<float> rows(m.info().row_floats() * 4);
  EXPECT_THAT(error_message([&] { m.rows(2, 4, rows); }), HasSubstr("bad point (1, 2)"));
  EXPECT_THAT(error_message([&] { m.rows(6, 4, rows); }), HasSubstr("outside the grid"));
}

TEST_F(ModelTest, LoadModelNamesTheKindItCannotRead) {
  {
    h5::File f = h5::File::create(dir_ / "future.h5");
    f.set("schema", "model-future/1");
  }
  EXPECT_THAT(error_message([&] { load_model(dir_ / "future.h5"); }),
              HasSubstr("future.h5' is a model-future/1 file; this build reads responses/1, "
                        "model-nmf/1, model-knmf/1, model-svdga/1 and model-tsvd/1 models"));
  {
    h5::File f = h5::File::create(dir_ / "svdga.h5");
    f.set("schema", "model-svdga/1");
  }
  // model-svdga/1 goes to its reader too.
  EXPECT_THAT(error_message([&] { load_model(dir_ / "svdga.h5"); }), HasSubstr("width"));
  {
    h5::File f = h5::File::create(dir_ / "nmf.h5");
    f.set("schema", "model-nmf/1");
  }
  // model-nmf/1 goes to its reader, which names what the file lacks.
  EXPECT_THAT(error_message([&] { load_model(dir_ / "nmf.h5"); }), HasSubstr("nmf.h5"));
  EXPECT_THAT(error_message([&] { load_model(dir_ / "nmf.h5"); }), HasSubstr("width"));
  Clusters c;
  c.count = 1;
  c.width = c.height = 2;
  c.kernel_size = 1;
  c.feature_size = 1;
  c.labels = {0, 0, 0, 0};
  c.kernels = {1, 1, 1};
  c.features = {0, 0, 0, 0};
  write_clusters(dir_ / "c.h5", c);
  EXPECT_THAT(error_message([&] { load_model(dir_ / "c.h5"); }),
              HasSubstr("c.h5' is a clusters/1 file, not a model; pass a responses.h5"));
  { h5::File f = h5::File::create(dir_ / "bare.h5"); }
  EXPECT_THAT(error_message([&] { load_model(dir_ / "bare.h5"); }),
              HasSubstr("has no 'schema' attribute"));
  EXPECT_THAT(error_message([&] { load_model(dir_ / "missing.h5"); }), HasSubstr("missing.h5"));
}

}  // namespace
}  // namespace tl::factor
