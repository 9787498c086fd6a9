#include "factor/knmf.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>

#include <cmath>

#include "factor/model.h"
#include "io/atomic.h"
#include "support/test_util.h"
#include "util/rng.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using test_support::error_message;
using ::testing::HasSubstr;

// Data of knmf's form and not of nmf's: two terms per channel whose kernels differ (one
// narrow, one wide) on top of one cluster kernel g, on a W x W grid.
struct ThreeWay {
  int W = 12, K = 7, T = 2;
  std::vector<float> F, H, V, g;  // [c][N][T], [c][T][N], [c][T][K*K], [K*K][3]

  ThreeWay() {
    const int N = W * W, r = K / 2;
    Rng rng(21);
    F.resize(3 * N * T);
    H.resize(3 * N * T);
    V.resize(3 * T * K * K);
    g.resize(K * K * 3);
    for (auto& v : F) v = float(0.2 + rng.uniform());
    for (auto& v : H) v = float(0.2 + rng.uniform());
    for (int c = 0; c < 3; ++c)
      for (int t = 0; t < T; ++t)
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx)
            V[(c * T + t) * K * K + (dy + r) * K + dx + r] =
                float(std::exp(-(t == 0 ? 1.0 : 0.15) * (dx * dx + dy * dy)));
    for (int dy = -r; dy <= r; ++dy)
      for (int dx = -r; dx <= r; ++dx)
        for (int c = 0; c < 3; ++c)
          g[responses::window_index(K, dx, dy, c)] =
              float(1e-3 * std::exp(-0.4 * std::sqrt(dx * dx + dy * dy)));
  }

  float value(int x, int y, int dx, int dy, int c) const {
    const int N = W * W, r = K / 2, xo = x + dx, yo = y + dy;
    if (xo < 0 || xo >= W || yo < 0 || yo >= W) return 1.0f;  // outside: ignored
    double s = 0;
    for (int t = 0; t < T; ++t)
      s += double(F[(c * N + y * W + x) * T + t]) * H[(c * T + t) * N + yo * W + xo] *
           V[(c * T + t) * K * K + (dy + r) * K + dx + r];
    return float(s * g[responses::window_index(K, dx, dy, c)]);
  }

  NmfKernels kernels() const {
    NmfKernels k;
    k.count = 1;
    k.labels.assign(W * W, 0);
    k.kernels = g;
    k.eps = 1e-4;
    return k;
  }
};

class KnmfTest : public test_support::TempDirTest {
 protected:
  void TearDown() override {
    omp_set_num_threads(threads_);
    TempDirTest::TearDown();
  }
  fs::path write(const ThreeWay& d, float noise = 0) {
    responses::Info info;
    info.width = info.height = d.W;
    info.kernel_size = d.K;
    info.roi = {0, 0, d.W, d.W};
    info.pixel_pitch_mm = 0.5;
    const fs::path p = dir_ / "r.h5";
    responses::Writer out(p, info);
    std::vector<float> rows(info.row_floats() * d.W);
    Rng rng(9);
    const int r = d.K / 2;
    for (int y = 0; y < d.W; ++y)
      for (int x = 0; x < d.W; ++x)
        for (int dy = -r; dy <= r; ++dy)
          for (int dx = -r; dx <= r; ++dx)
            for (int c = 0; c < 3; ++c)
              rows[(std::size_t(y) * d.W + x) * info.window() * 3 +
                   responses::window_index(d.K, dx, dy, c)] =
                  d.value(x, y, dx, dy, c) * float(1 + noise * (rng.uniform() - 0.5));
    out.write_rows(0, d.W, rows, std::vector<std::uint8_t>(std::size_t(d.W) * d.W, 1));
    out.commit();
    return p;
  }
  int threads_ = omp_get_max_threads();
};

TEST_F(KnmfTest, StartsAtNmfAndNeverRaisesTheError) {
  const ThreeWay d;
  const responses::Reader r(write(d, 0.3f));
  KnmfOptions opt;
  opt.terms = 2;
  opt.iterations = 30;
  opt.start_iterations = 20;
  opt.tolerance = 0;
  opt.alpha = 1;  // Peers' error, nmf's
  opt.normalise = false;
  const KnmfResult res = factor_knmf(r, d.kernels(), opt);
  for (int c = 0; c < 3; ++c)  // the same error, measured by the other engine
    EXPECT_NEAR(res.summary.initial_error[c] / res.start.final_error[c], 1.0, 1e-5) << c;
  ASSERT_EQ(res.model.error_history.size(), 50u);  // the start's 20, then knmf's 30
  std::array<double, 3> before = res.model.error_history[19];
  for (std::size_t i = 20; i < 50; ++i) {
    const auto& now = res.model.error_history[i];
    for (int c = 0; c < 3; ++c) EXPECT_LE(now[c], before[c] * (1 + 1e-5)) << i << " " << c;
    before = now;
  }
  EXPECT_EQ(res.summary.final_error, res.model.error_history.back());
  EXPECT_EQ(res.model.schema(), std::string("model-knmf/1"));
  for (float v : res.model.V) EXPECT_GE(v, 0.0f);
  // The default weights: its own error never increases either.
  opt.alpha = KnmfOptions().alpha;
  opt.normalise = true;
  const KnmfResult balanced = factor_knmf(r, d.kernels(), opt);
  for (std::size_t i = 21; i < 50; ++i)
    for (int c = 0; c < 3; ++c)
      EXPECT_LE(balanced.model.error_history[i][c],
                balanced.model.error_history[i - 1][c] * (1 + 1e-5))
          << i << " " << c;
}

// The extrapolated steps are kept often and buy sweeps: the error plain block coordinate
// descent reaches in 60 sweeps comes in at most 45 with them, and neither ever rises.
TEST_F(KnmfTest, ExtrapolationReachesPlainDescentsErrorInFewerSweeps) {
  const ThreeWay d;
  const responses::Reader r(write(d, 0.3f));
  KnmfOptions opt;
  opt.terms = 2;
  opt.iterations = 60;
  opt.start_iterations = 10;
  opt.tolerance = 0;
  opt.extrapolate = false;
  const KnmfResult plain = factor_knmf(r, d.kernels(), opt);
  opt.extrapolate = true;
  const KnmfResult fast = factor_knmf(r, d.kernels(), opt);
  EXPECT_EQ(plain.extrapolated, 0);
  EXPECT_GT(fast.extrapolated, 60);  // of 180 tries (60 sweeps x 3 channels)
  const auto total = [](const std::array<double, 3>& e) { return e[0] + e[1] + e[2]; };
  const double target = total(plain.summary.final_error);
  const auto& h = fast.model.error_history;
  std::size_t reached = h.size();
  for (std::size_t i = 10; i < h.size(); ++i)
    if (total(h[i]) <= target) {
      reached = i - 10 + 1;
      break;
    }
  EXPECT_LE(reached, 45u) << "plain: " << target << ", extrapolated: " << total(h.back());
  for (const KnmfResult* res : {&plain, &fast})
    for (std::size_t i = 11; i < res->model.error_history.size(); ++i)
      for (int c = 0; c < 3; ++c)
        EXPECT_LE(res->model.error_history[i][c], res->model.error_history[i - 1][c]) << i;
  std::printf("extrapolated knmf reaches plain's 60-sweep error in %zu sweeps (%d of 180 kept)\n",
              reached, fast.extrapolated);
}

TEST_F(KnmfTest, FitsDataOfItsFormThatNmfCannot) {
  const ThreeWay d;
  const responses::Reader r(write(d));
  KnmfOptions opt;
  opt.terms = 2;
  opt.iterations = 300;
  opt.start_iterations = 100;
  opt.tolerance = 0;
  const KnmfResult res = factor_knmf(r, d.kernels(), opt);
  // nmf with the same terms stalls well above (one kernel cannot be both narrow and wide).
  EXPECT_GT(res.start.relative_error_avg, 0.03) << res.start.BriefReport();
  EXPECT_LT(res.summary.relative_error_avg, 0.2 * res.start.relative_error_avg)
      << res.summary.BriefReport();
  std::printf("knmf on its own form: nmf %.4f, knmf %.4f average relative error\n",
              res.start.relative_error_avg, res.summary.relative_error_avg);
}

TEST_F(KnmfTest, TheFileEvaluatesToWhatTheFitMeasured) {
  const ThreeWay d;
  const fs::path path = write(d, 0.2f);
  const responses::Reader r(path);
  KnmfOptions opt;
  opt.terms = 2;
  opt.iterations = 5;
  opt.start_iterations = 5;
  const KnmfResult res = factor_knmf(r, d.kernels(), opt);
  write_nmf_model(dir_ / "m.h5", res.model);
  const auto model = load_model(dir_ / "m.h5");
  EXPECT_EQ(model->method(), "knmf");
  EXPECT_EQ(model->factored_bytes(), (2 * 3 * 144 * 2 + 3 * 2 * 49 + 49 * 3) * 4u);
  std::vector<float> data(r.info().row_floats() * d.W), out(r.info().window() * 3);
  r.read_rows(0, d.W, data);
  double rel = 0;
  for (int y = 0; y < d.W; ++y)
    for (int x = 0; x < d.W; ++x) {
      model->response(x, y, out);
      double e2 = 0, n2 = 0;
      for (int dy = -3; dy <= 3; ++dy)
        for (int dx = -3; dx <= 3; ++dx)
          for (int c = 0; c < 3; ++c) {
            const std::size_t k = responses::window_index(7, dx, dy, c);
            if (!in_support(r.info(), x, y, dx, dy)) {
              EXPECT_EQ(out[k], 0.0f);
              continue;
            }
            const double v = data[(y * d.W + x) * 147 + k];
            e2 += (v - out[k]) * (v - out[k]);
            n2 += v * v;
          }
      rel += std::sqrt(e2 / n2);
    }
  EXPECT_NEAR(rel / 144 / res.summary.relative_error_avg, 1.0, 1e-4);
  const NmfModelData back = read_nmf_model(dir_ / "m.h5");
  EXPECT_EQ(back.V, res.model.V);
  EXPECT_EQ(back.F, res.model.F);
}

TEST_F(KnmfTest, SameBytesForAnyThreadCount) {
  const ThreeWay d;
  const responses::Reader r(write(d, 0.2f));
  KnmfOptions opt;
  opt.terms = 2;
  opt.iterations = 4;
  opt.start_iterations = 12;
  omp_set_num_threads(1);
  const KnmfResult one = factor_knmf(r, d.kernels(), opt);
  omp_set_num_threads(2);
  const KnmfResult two = factor_knmf(r, d.kernels(), opt);
  write_nmf_model(dir_ / "a.h5", one.model);
  write_nmf_model(dir_ / "b.h5", two.model);
  EXPECT_TRUE(io::same_contents(dir_ / "a.h5", dir_ / "b.h5"));
}

TEST_F(KnmfTest, BadOptionsAndBudgetsAreErrorsWithHints) {
  const ThreeWay d;
  const responses::Reader r(write(d));
  KnmfOptions opt;
  opt.terms = 0;
  EXPECT_THAT(error_message([&] { factor_knmf(r, d.kernels(), opt); }),
              HasSubstr("the number of terms T must be at least 1"));
  opt.terms = 2;
  opt.start_iterations = 0;
  EXPECT_THAT(error_message([&] { factor_knmf(r, d.kernels(), opt); }),
              HasSubstr("the number of iterations must be at least 1"));
  opt.start_iterations = 5;
  opt.alpha = -1;
  EXPECT_THAT(error_message([&] { factor_knmf(r, d.kernels(), opt); }),
              HasSubstr("alpha must be between 0 and 2"));
  opt.alpha = 0.5;
  opt.memory_budget = 1000;
  EXPECT_THAT(error_message([&] { factor_knmf(r, d.kernels(), opt); }),
              HasSubstr("knmf holds the responses in memory and needs"));
}

}  // namespace
}  // namespace tl::factor
