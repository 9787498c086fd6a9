#include "factor/tsvd.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <Eigen/SVD>
#include <cmath>
#include <functional>

#include "factor/test_responses.h"
#include "io/h5.h"
#include "util/error.h"
#include "support/test_util.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using testing::grid;
using ::testing::HasSubstr;
using testing::write_responses;

using test_support::error_message;

// A response that varies with the point in more ways than a few ranks hold.
float value(int x, int y, int dx, int dy, int c) {
  const float r2 = float(dx * dx + dy * dy);
  return (1.0f + 0.3f * std::sin(0.7f * x + 0.4f * y)) * std::exp(-r2 / (2.0f + 0.15f * x)) *
             (1 + 0.2f * c) +
         0.05f * float(((x * 3 + y * 5 + dx * 7 + dy * 11 + c) % 4 + 4) % 4);
}

class TsvdTest : public test_support::TempDirTest {
 protected:
};

// A_c as tsvd sees it: 0 outside the support and on points that are not valid.
Eigen::MatrixXd matrix_of(const responses::Info& info, const std::vector<std::uint8_t>& valid,
                          int c) {
  const int K = info.kernel_size, h = K / 2;
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(info.width * info.height, K * K);
  for (int y = 0; y < info.height; ++y)
    for (int x = 0; x < info.width; ++x) {
      if (!valid[y * info.width + x]) continue;
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx)
          if (in_support(info, x, y, dx, dy))
            a(y * info.width + x, (dy + h) * K + dx + h) = value(x, y, dx, dy, c);
    }
  return a;
}

// Squared error of `m` against A_c over the support, per channel.
std::array<double, 3> squared_errors(const Model& m, const std::vector<std::uint8_t>& valid) {
  const responses::Info& info = m.info();
  const int K = info.kernel_size, h = K / 2;
  std::array<double, 3> e{0, 0, 0};
  std::vector<float> out(info.window() * 3);
  for (int y = 0; y < info.height; ++y)
    for (int x = 0; x < info.width; ++x) {
      m.response(x, y, out);
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx)
          for (int c = 0; c < 3; ++c) {
            const float got = out[responses::window_index(K, dx, dy, c)];
            if (!in_support(info, x, y, dx, dy) || !valid[y * info.width + x]) {
              EXPECT_EQ(got, 0.0f) << "(" << x << ", " << y << ") d = (" << dx << ", " << dy
                                   << ")";
              continue;
            }
            const double d = got - value(x, y, dx, dy, c);
            e[c] += d * d;
          }
    }
  return e;
}

// Over the support the model is the best rank-r approximation of the zero-filled matrix
// (Eckart-Young); outside it the model gives 0, which only lowers the error against A there.
TEST_F(TsvdTest, IsTheBestRankRApproximationOverTheSupport) {
  const responses::Info info = grid(10, 8, 5);
  std::vector<std::uint8_t> valid(80, 1);
  valid[13] = valid[40] = 0;
  write_responses(dir_ / "r.h5", info, value, valid);
  const responses::Reader r(dir_ / "r.h5");
  TsvdOptions opt;
  opt.rank = 4;
  opt.block_bytes = 1;  // one grid row per block: the sums run over several blocks
  const TsvdModelData d = factor_tsvd(r, opt);
  EXPECT_EQ(d.factored_bytes(), tsvd_bytes(info, 4));
  EXPECT_EQ(d.factored_bytes(), 3u * (4 * (80 + 25) + 4) * 4);
  const auto m = make_tsvd_model(d);
  EXPECT_EQ(m->method(), "tsvd");
  const auto e = squared_errors(*m, valid);
  std::vector<float> out(info.window() * 3);
  for (int c = 0; c < 3; ++c) {
    const Eigen::MatrixXd a = matrix_of(info, valid, c);
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(a, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::VectorXd s = svd.singularValues();
    const Eigen::MatrixXd best_r = svd.matrixU().leftCols(4) * s.head(4).asDiagonal() *
                                   svd.matrixV().leftCols(4).transpose();
    double worst = 0;
    for (int y = 0; y < info.height; ++y)
      for (int x = 0; x < info.width; ++x) {
        m->response(x, y, out);
        for (int dy = -2; dy <= 2; ++dy)
          for (int dx = -2; dx <= 2; ++dx)
            if (in_support(info, x, y, dx, dy))
              worst = std::max(worst, std::abs(out[responses::window_index(5, dx, dy, c)] -
                                               best_r(y * 10 + x, (dy + 2) * 5 + dx + 2)));
      }
    EXPECT_LT(worst, 1e-5 * s(0)) << "channel " << c;
    const double discarded = s.tail(s.size() - 4).squaredNorm();
    EXPECT_LE(e[c], discarded * (1 + 1e-6)) << "channel " << c;
    EXPECT_GT(e[c], 0.3 * discarded) << "channel " << c;
    EXPECT_NEAR(d.S[c * 4], s(0), 1e-5 * s(0));
    EXPECT_NEAR(d.S[c * 4 + 3], s(3), 1e-5 * s(0));
    EXPECT_NEAR(d.captured[c], 1 - discarded / s.squaredNorm(), 1e-6);
  }
}

TEST_F(TsvdTest, FullRankReproducesTheSupport) {
  const responses::Info info = grid(6, 6, 3);
  const std::vector<std::uint8_t> valid(36, 1);
  write_responses(dir_ / "r.h5", info, value);
  TsvdOptions opt;
  opt.rank = 9;
  const auto m = make_tsvd_model(factor_tsvd(responses::Reader(dir_ / "r.h5"), opt));
  for (double e : squared_errors(*m, valid)) EXPECT_LT(e, 1e-9);
}

TEST_F(TsvdTest, RankForBytesIsTheLargestThatFits) {
  const responses::Info info = grid(128, 128, 39);
  // Peers' marble at T = 16, C = 1: 3 (2 N T + K^2) float32.
  const std::size_t nmf = 3 * (2 * 16384 * 16 + 1521) * 4;
  const int r = tsvd_rank_for_bytes(info, nmf);
  EXPECT_EQ(r, 29);
  EXPECT_LE(tsvd_bytes(info, r), nmf);
  EXPECT_GT(tsvd_bytes(info, r + 1), nmf);
  EXPECT_EQ(tsvd_rank_for_bytes(info, 100), 0);
  EXPECT_EQ(tsvd_rank_for_bytes(grid(4, 4, 3), std::size_t(1) << 30), 9);  // min(N, K^2)
}

TEST_F(TsvdTest, FileRoundTripsAndLoadModelOpensIt) {
  const responses::Info info = grid(8, 6, 5);
  write_responses(dir_ / "r.h5", info, value);
  TsvdOptions opt;
  opt.rank = 3;
  const TsvdModelData d = factor_tsvd(responses::Reader(dir_ / "r.h5"), opt);
  write_tsvd_model(dir_ / "m.h5", d);
  const TsvdModelData back = read_tsvd_model(dir_ / "m.h5");
  EXPECT_EQ(back.rank, 3);
  EXPECT_EQ(back.U, d.U);
  EXPECT_EQ(back.S, d.S);
  EXPECT_EQ(back.V, d.V);
  EXPECT_EQ(back.captured, d.captured);
  const auto m = load_model(dir_ / "m.h5");
  EXPECT_EQ(m->method(), "tsvd");
  EXPECT_EQ(m->factored_bytes(), d.factored_bytes());
  EXPECT_EQ(m->info().width, 8);
  // A file that is not one names itself.
  EXPECT_THAT(error_message([&] { read_tsvd_model(dir_ / "r.h5"); }),
              HasSubstr("r.h5' is not a tsvd model"));
  {
    h5::File f = h5::File::create(dir_ / "bare.h5");
    f.set("schema", "model-tsvd/1");
  }
  EXPECT_THAT(error_message([&] { load_model(dir_ / "bare.h5"); }), HasSubstr("bare.h5"));
}

TEST_F(TsvdTest, SameBytesForAnyNumberOfThreads) {
  const responses::Info info = grid(12, 12, 7);
  write_responses(dir_ / "r.h5", info, value);
  TsvdOptions opt;
  opt.rank = 5;
  opt.block_bytes = 1;
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const TsvdModelData one = factor_tsvd(responses::Reader(dir_ / "r.h5"), opt);
  omp_set_num_threads(std::max(2, threads));
  const TsvdModelData many = factor_tsvd(responses::Reader(dir_ / "r.h5"), opt);
  omp_set_num_threads(threads);
  EXPECT_EQ(one.U, many.U);
  EXPECT_EQ(one.S, many.S);
  EXPECT_EQ(one.V, many.V);
}

TEST_F(TsvdTest, RanksOutsideTheMatrixAreRefused) {
  const responses::Info info = grid(4, 4, 3);
  write_responses(dir_ / "r.h5", info, value);
  const responses::Reader r(dir_ / "r.h5");
  TsvdOptions opt;
  opt.rank = 10;
  EXPECT_THAT(error_message([&] { factor_tsvd(r, opt); }),
              HasSubstr("rank 10 is outside 1..9"));
  opt.rank = 0;
  EXPECT_THAT(error_message([&] { factor_tsvd(r, opt); }), HasSubstr("rank 0 is outside"));
}

}  // namespace
}  // namespace tl::factor
