#include "factor/svdga.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/Dense>
#include <cmath>
#include <fstream>
#include <functional>
#include <iterator>
#include <limits>

#include "factor/svdga_model.h"
#include "factor/test_responses.h"
#include "util/error.h"
#include "util/rng.h"
#include "support/test_util.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::grid;
using testing::responses_of;

using test_support::error_message;

SvdGaData data_of(const responses::Info& info, const testing::ValueFn& value,
                  std::vector<std::uint8_t> valid = {}) {
  if (valid.empty()) valid.assign(std::size_t(info.width) * info.height, 1);
  return make_svdga_data(info, responses_of(info, value), valid);
}

// Rank 2 per channel: two spatial patterns times two kernels.
float rank2(int x, int y, int dx, int dy, int c) {
  const double r = std::sqrt(double(dx * dx + dy * dy));
  return float((1.0 + 0.5 * std::sin(0.7 * x + 0.3 * y)) * std::exp(-r / (1.5 + c)) +
               (0.5 + 0.4 * std::cos(0.4 * x - 0.9 * y)) * std::exp(-0.3 * r * r));
}

// ln(1 + R/a_s) of this is rank 1 in every channel: R = a_s (exp(f(x) v(d)) - 1).
constexpr double kAs = 0.02;
float exp_rank1(int x, int y, int dx, int dy, int c) {
  const double f = 0.5 + 0.15 * ((x * 7 + y * 3) % 11);
  const double v = std::exp(-std::sqrt(double(dx * dx + dy * dy)) / (1.0 + 0.5 * c));
  return float(kAs * std::expm1(f * v));
}

Transform transform(int id, std::vector<double> genes) {
  Transform t;
  t.id = id;
  t.genes = std::move(genes);
  t.channel_max = {2.0, 3.0, 4.0};
  return t;
}

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), {}};
}

struct TempDir {
  fs::path path = fs::temp_directory_path() / ("svdga_test_" + std::to_string(getpid()));
  TempDir() { fs::create_directories(path); }
  ~TempDir() { fs::remove_all(path); }
};

// ---- Transforms ----

TEST(SvdGaTransform, EachInverseUndoesItsTransform) {
  const std::vector<Transform> all = {transform(0, {}), transform(1, {0.01, 0.1, 2}),
                                      transform(2, {0.5, 0.03}),
                                      transform(3, {0.01, 0.2, 1.5, 0, 1.5, 2.9})};
  const int K = 5;
  for (const Transform& t : all) {
    std::string why;
    ASSERT_TRUE(t.IsValid(&why)) << why;
    for (int c = 0; c < 3; ++c) {
      const auto coef = t.coefficients(c, K);
      std::vector<float> row(K * K), back;
      for (int d = 0; d < K * K; ++d) row[d] = float(1e-6 * std::pow(10.0, d % 7));
      back = row;
      forward_row(coef, back);
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx) {
          const int d = (dy + 2) * K + dx + 2;
          const double r = row[d];
          EXPECT_NEAR(t.forward(r, c, dx, dy), back[d], 1e-6 * std::abs(back[d]) + 1e-12)
              << "ID" << t.id;
          EXPECT_NEAR(t.inverse(t.forward(r, c, dx, dy), c, dx, dy), r, 1e-12 * (1 + r));
        }
      // float32 keeps ~7 digits of the transformed value t; what that is worth in r is
      // eps(t) times the slope of the inverse (ID2's ln(a_d) offset costs the small values).
      std::vector<float> fwd = back;
      inverse_row(coef, back);
      for (int d = 0; d < K * K; ++d) {
        const double slope = std::abs(t.inverse(fwd[d] + 1e-3, c, 0, 0) - t.inverse(fwd[d], c, 0, 0)) / 1e-3;
        EXPECT_NEAR(back[d], row[d], 2e-6 * row[d] + 2.4e-7 * (1 + std::abs(fwd[d])) * slope)
            << "ID" << t.id << " d " << d;
      }
    }
  }
}

TEST(SvdGaTransform, Id3IsLinearWithinTheRangeAndLogarithmicOutside) {
  const Transform t = transform(3, {0.1, 0.1, 0.1, 1.0, 1.0, 1.0});
  EXPECT_DOUBLE_EQ(t.forward(1.0, 0, 1, 0), 0.5);  // |d| = 1 <= range: R / max
  EXPECT_DOUBLE_EQ(t.forward(1.0, 0, 1, 1), std::log1p(1.0 / (0.1 * 2.0)));  // sqrt 2 > 1
}

TEST(SvdGaTransform, UnknownIdsAndBadGenesAreClearErrors) {
  EXPECT_THAT(error_message([] { Transform::gene_count(4); }), HasSubstr("unknown transform ID 4"));
  std::string why;
  EXPECT_FALSE(transform(7, {}).IsValid(&why));
  EXPECT_THAT(why, HasSubstr("unknown transform ID 7"));
  EXPECT_FALSE(transform(1, {0.1, 0.1}).IsValid(&why));
  EXPECT_THAT(why, HasSubstr("takes 3 genes"));
  EXPECT_FALSE(transform(2, {0.0, 1}).IsValid(&why));
  EXPECT_THAT(why, HasSubstr("a_d must be finite and positive"));
  EXPECT_FALSE(transform(3, {1, 1, 1, 1, -1, 1}).IsValid(&why));
  EXPECT_THAT(why, HasSubstr("range[G]"));
}

// ---- Rank-K fit ----

TEST(SvdGaRank, BlockIterationGivesThePapersGreedyRankOneSteps) {
  // The paper: K times, the best rank-1 fit (exact SVD) of the residual. Here with Eigen's
  // JacobiSVD on the residual, step by step, against the block iteration's terms.
  const int M = 60, n = 25, K = 4;
  Rng rng(3);
  Eigen::MatrixXd A(M, n);
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < n; ++j)
      A(i, j) = std::exp(-0.1 * std::abs(i - 2 * j)) + 0.05 * rng.uniform();
  std::vector<float> Af(M * n);
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < n; ++j) Af[i * n + j] = float(A(i, j));
  const RankFit fit = fit_rank(Af, M, n, K, {});
  Eigen::MatrixXd residual = A;
  for (int j = 0; j < K; ++j) {
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(residual, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const double s = svd.singularValues()(0);
    EXPECT_NEAR(fit.s[j], s, 1e-5 * svd.singularValues()(0)) << "term " << j;
    // Same rank-1 term (the sign of u and v together is free).
    const Eigen::MatrixXd exact = s * svd.matrixU().col(0) * svd.matrixV().col(0).transpose();
    Eigen::MatrixXd ours(M, n);
    for (int i = 0; i < M; ++i)
      for (int k = 0; k < n; ++k) ours(i, k) = fit.s[j] * fit.f[j * M + i] * fit.v[j * n + k];
    EXPECT_LT((ours - exact).norm(), 1e-4 * A.norm()) << "term " << j;
    residual -= exact;
  }
}

TEST(SvdGaRank, WarmStartConvergesInFewIterations) {
  const responses::Info info = grid(12, 10, 5);
  const SvdGaData d = data_of(info, rank2);
  std::vector<double> basis;
  const RankFit cold = fit_rank(d.R[0], d.m(), d.n(), 2, {}, &basis);
  const RankFit warm = fit_rank(d.R[0], d.m(), d.n(), 2, {}, &basis);
  EXPECT_LE(warm.iterations, 3);
  EXPECT_NEAR(warm.s[0], cold.s[0], 1e-5 * cold.s[0]);
  EXPECT_NEAR(warm.s[1], cold.s[1], 1e-5 * cold.s[0]);
}

TEST(SvdGaRank, Id0WithKEqualToTheRankReproducesTheData) {
  const responses::Info info = grid(14, 11, 7);
  const SvdGaData d = data_of(info, rank2);
  SvdGaEvaluator e(d, 2);
  const SvdGaModelData m = e.model(transform(0, {}));
  double peak = *std::max_element(d.R[0].begin(), d.R[0].end());
  EXPECT_LT(m.rmse, 2e-7 * peak);
  // One term is not enough.
  SvdGaEvaluator one(d, 1);
  EXPECT_GT(one.rmse(transform(0, {})), 1e-3 * peak);
}

TEST(SvdGaRank, FastFitScoresAsAnExactSvdDoes) {
  const responses::Info info = grid(16, 12, 7);
  const SvdGaData d = data_of(info, exp_rank1);
  for (const Transform& t : {transform(0, {}), transform(1, {0.05, 0.05, 0.05}),
                             transform(3, {0.3, 0.3, 0.3, 1.5, 1.5, 1.5})}) {
    Transform u = t;
    u.channel_max = d.channel_max;
    SvdGaEvaluator e(d, 2);
    const double fast = e.rmse(u), exact = svdga_rmse_exact(d, u, 2);
    EXPECT_NEAR(fast, exact, 0.005 * exact) << "ID" << t.id;
  }
}

// ---- The search ----

SvdGaOptions quick(int id) {
  SvdGaOptions o;
  o.terms = 1;
  o.transform = id;
  o.population = 10;
  o.generations = 12;
  o.stall = 5;
  o.refine_evaluations = 40;
  o.bounds.scale_lo = 1e-4;
  o.bounds.scale_hi = 10;
  return o;
}

TEST(SvdGaSearch, ExponentialOfRankOneIsFittedFarBetterUnderLogTransforms) {
  const responses::Info info = grid(16, 12, 7);
  const SvdGaData d = data_of(info, exp_rank1);
  const SvdGaResult id0 = factor_svdga(d, quick(0));
  const SvdGaResult id1 = factor_svdga(d, quick(1));
  const SvdGaResult id2 = factor_svdga(d, quick(2));
  EXPECT_LT(id1.summary.rmse, 0.05 * id0.summary.rmse);
  // ID2 is exact at (a_d, a_s) = (1, a_s); its genes are coupled (ln a_d + log1p(R/(a_s a_d)))
  // and the small search here stops in the valley short of it (RMSE ~0.27 of ID0's).
  EXPECT_LT(id2.summary.rmse, 0.4 * id0.summary.rmse);
  {
    SvdGaEvaluator e(d, 1);
    Transform exact = transform(2, {1.0, kAs});
    exact.channel_max = d.channel_max;
    EXPECT_LT(e.rmse(exact), 1e-4 * id0.summary.rmse);
  }
  // The GA (and its refinement) finds the generating a_s.
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(id1.model.transform.genes[c], kAs, 0.1 * kAs) << "channel " << c;
  EXPECT_EQ(id1.model.algorithm, "sga");
  EXPECT_GE(id1.model.history.size(), 1u);
  EXPECT_GT(id1.summary.evaluations, 10);
  EXPECT_EQ(id0.summary.stopped_by, "no search");
  // What the search bought is reported against ID0's fit of the same terms.
  EXPECT_EQ(id0.summary.gain_over_id0, 0.0);
  EXPECT_EQ(id0.summary.id0_rmse, id0.summary.rmse);
  EXPECT_NEAR(id1.summary.id0_rmse, id0.summary.rmse, 1e-4 * id0.summary.rmse);
  EXPECT_NEAR(id1.summary.gain_over_id0, 1 - id1.summary.rmse / id1.summary.id0_rmse, 1e-12);
  EXPECT_GT(id1.summary.gain_over_id0, 0.95);
}

TEST(SvdGaSearch, OtherAlgorithmsAndSubsampledFitnessWork) {
  const responses::Info info = grid(16, 12, 7);
  const SvdGaData d = data_of(info, exp_rank1);
  const double id0 = factor_svdga(d, quick(0)).summary.rmse;
  for (const char* algo : {"cmaes", "de"}) {
    SvdGaOptions o = quick(1);
    o.algorithm = algo;
    o.fitness_rows = 60;
    const SvdGaResult r = factor_svdga(d, o);
    EXPECT_EQ(r.summary.search_rows, 60u) << algo;
    EXPECT_EQ(r.summary.rows, d.m()) << algo;
    EXPECT_LT(r.summary.rmse, 0.2 * id0) << algo;
  }
}

TEST(SvdGaSearch, SameSeedSameModelBytes) {
  const TempDir tmp;
  const responses::Info info = grid(12, 10, 5);
  const SvdGaData d = data_of(info, exp_rank1);
  SvdGaOptions o = quick(3);
  o.fitness_rows = 50;
  write_svdga_model(tmp.path / "a.h5", factor_svdga(d, o).model);
  write_svdga_model(tmp.path / "b.h5", factor_svdga(d, o).model);
  EXPECT_EQ(bytes_of(tmp.path / "a.h5"), bytes_of(tmp.path / "b.h5"));
  o.seed = 2;
  write_svdga_model(tmp.path / "c.h5", factor_svdga(d, o).model);
  EXPECT_NE(bytes_of(tmp.path / "a.h5"), bytes_of(tmp.path / "c.h5"));
}

TEST(SvdGaSearch, BadInputIsAClearError) {
  const responses::Info info = grid(8, 8, 3);
  const SvdGaData d = data_of(info, rank2);
  std::string why;
  SvdGaOptions o = quick(1);
  o.terms = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("terms must be at least 1"));
  o.terms = 10;  // K*K = 9
  EXPECT_THAT(error_message([&] { factor_svdga(d, o); }), HasSubstr("terms must be 1..K*K = 9"));
  o = quick(1);
  o.bounds.scale_lo = 1, o.bounds.scale_hi = 0.1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("scale bounds inverted"));
  o = quick(3);
  o.bounds.range_lo = 3, o.bounds.range_hi = 1;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("range bounds inverted"));
  o = quick(5);
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("unknown transform ID 5"));
  EXPECT_THAT(error_message([&] { factor_svdga(d, o); }), HasSubstr("unknown transform ID 5"));
  o = quick(1);
  o.algorithm = "pso";
  EXPECT_FALSE(o.IsValid(&why));
  std::vector<float> r = responses_of(info, rank2);
  r[17] = std::numeric_limits<float>::quiet_NaN();
  const std::vector<std::uint8_t> valid(64, 1);
  EXPECT_THAT(error_message([&] { make_svdga_data(info, r, valid); }), HasSubstr("NaN"));
  EXPECT_THAT(error_message([&] { make_svdga_data(info, responses_of(info, rank2),
                                                  std::vector<std::uint8_t>(64, 0)); }),
              HasSubstr("no measured point"));
}

// ---- The model file and the shared Model ----

TEST(SvdGaModelFile, RoundTripsAndEvaluatesThroughLoadModel) {
  const TempDir tmp;
  const responses::Info info = grid(10, 9, 5);
  std::vector<std::uint8_t> valid(90, 1);
  valid[13] = 0;
  const SvdGaData d = data_of(info, exp_rank1, valid);
  SvdGaOptions o = quick(1);
  o.terms = 2;
  const SvdGaModelData m = factor_svdga(d, o).model;
  const fs::path path = tmp.path / "m.h5";
  write_svdga_model(path, m);
  const SvdGaModelData back = read_svdga_model(path);
  EXPECT_EQ(back.f, m.f);
  EXPECT_EQ(back.s, m.s);
  EXPECT_EQ(back.v, m.v);
  EXPECT_EQ(back.transform.genes, m.transform.genes);
  EXPECT_EQ(back.history, m.history);
  const auto model = load_model(path);
  EXPECT_EQ(model->method(), "svd-ga");
  EXPECT_EQ(model->factored_bytes(), 3u * 2 * (90 + 1 + 25) * 4);
  // The model reproduces the data on the support, 0 outside it and at unmeasured points.
  const std::vector<float> truth = responses_of(info, exp_rank1);
  std::vector<float> out(25 * 3);
  double sum = 0;
  std::size_t entries = 0;
  for (int y = 0; y < 9; ++y)
    for (int x = 0; x < 10; ++x) {
      model->response(x, y, out);
      for (int dy = -2; dy <= 2; ++dy)
        for (int dx = -2; dx <= 2; ++dx)
          for (int c = 0; c < 3; ++c) {
            const float v = out[responses::window_index(5, dx, dy, c)];
            if (y * 10 + x == 13 || !in_support(info, x, y, dx, dy)) {
              EXPECT_EQ(v, 0.0f);
              continue;
            }
            const double e =
                v - truth[(std::size_t(y) * 10 + x) * 75 + responses::window_index(5, dx, dy, c)];
            sum += e * e, ++entries;
          }
    }
  EXPECT_NEAR(std::sqrt(sum / entries), m.rmse, 1e-3 * m.rmse + 1e-9);
}

TEST(SvdGaModelFile, Id0ModelHasNoChromosomeAndLoads) {
  const TempDir tmp;
  const responses::Info info = grid(6, 6, 3);
  const SvdGaModelData m = factor_svdga(data_of(info, rank2), quick(0)).model;
  write_svdga_model(tmp.path / "m.h5", m);
  const SvdGaModelData back = read_svdga_model(tmp.path / "m.h5");
  EXPECT_TRUE(back.transform.genes.empty());
  EXPECT_TRUE(back.history.empty());
  EXPECT_EQ(back.algorithm, "none");
}

}  // namespace
}  // namespace tl::factor
