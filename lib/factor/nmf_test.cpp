#include "factor/nmf.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <omp.h>
#include <unistd.h>

#include <cmath>
#include <functional>
#include <limits>

#include "io/atomic.h"
#include "support/test_util.h"
#include "util/error.h"
#include "util/rng.h"

namespace tl::factor {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using test_support::error_message;

// Data of exactly the model's form: known non-negative F (N x T), H (T x N) per channel and
// two clusters (left and right half) with exponential kernels, on a W x W grid.
struct Exact {
  int W = 16, K = 7, T = 3;
  std::vector<float> F, H;  // [3][N][T], [3][T][N]
  NmfKernels k;

  explicit Exact(int w = 16, int kernel = 7, int terms = 3) : W(w), K(kernel), T(terms) {
    const int N = W * W;
    Rng rng(11);
    F.resize(3 * N * T);
    H.resize(3 * N * T);
    // Parts, as Peers' basis materials: term t of F is strong on the t-th vertical stripe of
    // the grid and weak elsewhere; H is random and positive.
    for (int c = 0; c < 3; ++c)
      for (int t = 0; t < T; ++t)
        for (int p = 0; p < N; ++p) {
          F[(c * N + p) * T + t] = (p % W) * T / W == t ? 1.1f : 0.1f;
          H[(c * T + t) * N + p] = float(0.5 + rng.uniform());
        }
    k.count = 2;
    k.labels.resize(N);
    for (int p = 0; p < N; ++p) k.labels[p] = p % W < W / 2 ? 0 : 1;
    const int h = K / 2;
    k.kernels.resize(2 * K * K * 3);
    for (int l = 0; l < 2; ++l)
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx)
          for (int c = 0; c < 3; ++c)
            k.kernels[l * K * K * 3 + responses::window_index(K, dx, dy, c)] = float(
                1e-3 * std::exp(-0.3 * std::sqrt(dx * dx + dy * dy) * (0.6 + 0.3 * l + 0.2 * c)));
  }

  float value(int x, int y, int dx, int dy, int c) const {
    const int N = W * W, xo = x + dx, yo = y + dy;
    const int l = k.labels[y * W + x];
    const float g = k.kernels[l * K * K * 3 + responses::window_index(K, dx, dy, c)];
    // Outside the grid the model says nothing; a value there must be ignored.
    if (xo < 0 || xo >= W || yo < 0 || yo >= W) return 5 * g;
    double fh = 0;
    for (int t = 0; t < T; ++t)
      fh += double(F[(c * N + y * W + x) * T + t]) * H[(c * T + t) * N + yo * W + xo];
    return float(fh * g);
  }
};

class NmfTest : public test_support::TempDirTest {
 protected:
  void SetUp() override {
    TempDirTest::SetUp();
    threads_ = omp_get_max_threads();
  }
  void TearDown() override {
    omp_set_num_threads(threads_);
    TempDirTest::TearDown();
  }

  fs::path write(const std::string& name, int w, int h, int k,
                 const std::function<float(int, int, int, int, int)>& value,
                 std::vector<std::uint8_t> valid = {}) {
    responses::Info info;
    info.width = w;
    info.height = h;
    info.kernel_size = k;
    info.roi = {10, 20, w, h};
    info.pixel_pitch_mm = 0.25;
    const fs::path p = dir_ / name;
    responses::Writer out(p, info);
    std::vector<float> rows(info.row_floats() * h);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int dy = -k / 2; dy <= k / 2; ++dy)
          for (int dx = -k / 2; dx <= k / 2; ++dx)
            for (int c = 0; c < 3; ++c)
              rows[(std::size_t(y) * w + x) * info.window() * 3 +
                   responses::window_index(k, dx, dy, c)] = value(x, y, dx, dy, c);
    if (valid.empty()) valid.assign(std::size_t(w) * h, 1);
    out.write_rows(0, h, rows, valid);
    out.commit();
    return p;
  }

  fs::path write_exact(const Exact& e, const std::string& name = "exact.h5") {
    return write(name, e.W, e.W, e.K,
                 [&](int x, int y, int dx, int dy, int c) { return e.value(x, y, dx, dy, c); });
  }

  // The responses of `e` times noise in [0.5, 1.5) (seed `seed`), the points of `valid` only.
  fs::path write_noisy(const Exact& e, std::uint64_t seed, std::vector<std::uint8_t> valid) {
    Rng rng(seed);
    return write(
        "r.h5", e.W, e.W, e.K,
        [&](int x, int y, int dx, int dy, int c) {
          return e.value(x, y, dx, dy, c) * float(0.5 + rng.uniform());
        },
        std::move(valid));
  }

  int threads_ = 1;
};

// Channel c of `data` (the responses of r, all rows) and of the kernels as dense N x N matrices
// R and G over the support, 0 elsewhere: the dense references' view of the problem.
void dense_support(const responses::Info& info, const std::vector<float>& data,
                   const std::vector<std::uint8_t>& valid, const NmfKernels& k, int c,
                   std::vector<double>& R, std::vector<double>& G) {
  const int W = info.width, K = info.kernel_size, h = K / 2, N = W * info.height;
  const std::size_t per = info.window() * 3;
  R.assign(std::size_t(N) * N, 0);
  G.assign(std::size_t(N) * N, 0);
  for (int i = 0; i < N; ++i) {
    if (!valid[i]) continue;
    const int x = i % W, y = i / W;
    for (int dy = -h; dy <= h; ++dy)
      for (int dx = -h; dx <= h; ++dx) {
        if (!in_support(info, x, y, dx, dy)) continue;
        const int o = (y + dy) * W + x + dx;
        const std::size_t j = responses::window_index(K, dx, dy, c);
        R[std::size_t(i) * N + o] = data[i * per + j];
        G[std::size_t(i) * N + o] = k.kernels[k.labels[i] * per + j];
      }
  }
}

constexpr NmfScheme kSchemes[] = {NmfScheme::kMultiplicative, NmfScheme::kCoordinate};

TEST_F(NmfTest, RecoversDataOfTheModelsForm) {
  const Exact e;  // 16 x 16 points, K = 7, T = 3, two clusters
  const fs::path path = write_exact(e);
  const responses::Reader r(path);
  for (NmfScheme scheme : kSchemes) {
    SCOPED_TRACE(scheme_name(scheme));
    NmfOptions opt;
    opt.terms = 3;
    // Multiplicative updates converge sublinearly: the slowest responses (beside the stripes'
    // edges) are at ~2e-3 after 4000 iterations. Coordinate descent gets there in far fewer.
    opt.iterations = 4000;
    opt.tolerance = 0;
    opt.tile = 5;
    opt.scheme = scheme;
    const NmfResult res = factor_nmf(r, e.k, opt);
    EXPECT_EQ(res.summary.responses, 256u);
    EXPECT_FALSE(res.summary.streamed);
    // The whole data set and the average response to 1e-3.
    double err = 0, ref = 0;
    std::vector<float> data(r.info().row_floats() * 16), out(r.info().window() * 3);
    r.read_rows(0, 16, data);
    const auto model = make_nmf_model(res.model);
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 16; ++x) {
        model->response(x, y, out);
        for (int dy = -3; dy <= 3; ++dy)
          for (int dx = -3; dx <= 3; ++dx)
            for (int c = 0; c < 3; ++c) {
              if (!in_support(r.info(), x, y, dx, dy)) continue;
              const std::size_t k = responses::window_index(7, dx, dy, c);
              const double v = data[(y * 16 + x) * 147 + k];
              err += (v - out[k]) * (v - out[k]);
              ref += v * v;
            }
      }
    EXPECT_LT(std::sqrt(err / ref), 1e-3) << res.summary.BriefReport();
    EXPECT_LT(res.summary.relative_error_avg, 1e-3) << res.summary.BriefReport();
    EXPECT_LT(res.summary.relative_error_max, 5e-3) << res.summary.BriefReport();
    EXPECT_LT(res.model.error_history.back()[0], 1e-5 * res.summary.initial_error[0]);
    std::printf(
        "recovery (%s): %s, overall %.2e, E %.3g of %.3g\n", scheme_name(scheme),
        res.summary.BriefReport().c_str(), std::sqrt(err / ref),
        res.summary.final_error[0] + res.summary.final_error[1] + res.summary.final_error[2],
        res.summary.initial_error[0]);
  }
}

TEST_F(NmfTest, WeightedErrorNeverIncreases) {
  const Exact e(12, 5, 4);
  // Not of the model's form (noise on top), so the error stays well above rounding.
  Rng rng(5);
  const responses::Reader r(write("noisy.h5", 12, 12, 5, [&](int x, int y, int dx, int dy, int c) {
    return e.value(x, y, dx, dy, c) * float(0.5 + rng.uniform());
  }));
  std::array<double, 3> last{};
  for (NmfScheme scheme : kSchemes) {
    SCOPED_TRACE(scheme_name(scheme));
    NmfOptions opt;
    opt.terms = 2;
    opt.iterations = 60;
    opt.tolerance = 0;
    opt.tile = 4;
    opt.scheme = scheme;
    const NmfResult res = factor_nmf(r, e.k, opt);
    ASSERT_EQ(res.model.error_history.size(), 60u);
    std::array<double, 3> before = res.summary.initial_error;
    for (const auto& now : res.model.error_history) {
      for (int c = 0; c < 3; ++c) EXPECT_LE(now[c], before[c] * (1 + 1e-5)) << c;
      before = now;
    }
    EXPECT_LT(res.model.error_history.back()[0], 0.5 * res.summary.initial_error[0]);
    for (float v : res.model.F) EXPECT_GE(v, 0.0f);
    for (float v : res.model.H) EXPECT_GE(v, 0.0f);
    // From the same start, 60 iterations of coordinate descent end lower than 60
    // multiplicative ones.
    if (scheme == NmfScheme::kCoordinate) {
      for (int c = 0; c < 3; ++c) EXPECT_LT(before[c], last[c]) << c;
    }
    last = before;
  }
}

TEST_F(NmfTest, TiledErrorsMatchADirectEvaluationOfTheModel) {
  // Some points unmeasured, every tile size from 1 to beyond the grid.
  const Exact e(11, 5, 3);
  Rng rng(8);
  std::vector<std::uint8_t> valid(121, 1);
  valid[0] = valid[17] = valid[60] = 0;
  const fs::path path = write(
      "r.h5", 11, 11, 5,
      [&](int x, int y, int dx, int dy, int c) {
        return e.value(x, y, dx, dy, c) * float(0.8 + 0.4 * rng.uniform());
      },
      valid);
  const responses::Reader r(path);
  std::vector<float> data(r.info().row_floats() * 11);
  r.read_rows(0, 11, data);
  for (NmfScheme scheme : kSchemes)
    for (int tile : {1, 3, 4, 16}) {
      SCOPED_TRACE(scheme_name(scheme));
      NmfOptions opt;
      opt.terms = 2;
      opt.iterations = 5;
      opt.tile = tile;
      opt.scheme = scheme;
      const NmfResult res = factor_nmf(r, e.k, opt);
      const auto model = make_nmf_model(res.model);
      std::array<double, 3> E{};
      double rel_max = 0, sq = 0;
      std::size_t entries = 0;
      std::vector<float> out(r.info().window() * 3);
      for (int y = 0; y < 11; ++y)
        for (int x = 0; x < 11; ++x) {
          model->response(x, y, out);
          const std::size_t p = std::size_t(y) * 11 + x;
          if (!valid[p]) {
            for (float v : out) EXPECT_EQ(v, 0.0f);
            continue;
          }
          double err = 0, ref = 0;
          for (int dy = -2; dy <= 2; ++dy)
            for (int dx = -2; dx <= 2; ++dx)
              for (int c = 0; c < 3; ++c) {
                const std::size_t k = responses::window_index(5, dx, dy, c);
                if (!in_support(r.info(), x, y, dx, dy)) {
                  EXPECT_EQ(out[k], 0.0f);
                  continue;
                }
                const double d = double(data[p * 75 + k]) - out[k];
                E[c] += d * d / e.k.kernels[e.k.labels[p] * 75 + k];
                err += d * d;
                ref += double(data[p * 75 + k]) * data[p * 75 + k];
                ++entries;
              }
          rel_max = std::max(rel_max, std::sqrt(err / ref));
          sq += err;
        }
      for (int c = 0; c < 3; ++c) EXPECT_NEAR(res.summary.final_error[c] / E[c], 1.0, 1e-4) << tile;
      EXPECT_NEAR(res.summary.relative_error_max / rel_max, 1.0, 1e-4) << tile;
      EXPECT_NEAR(res.summary.rmse / std::sqrt(sq / entries), 1.0, 1e-4) << tile;
      EXPECT_EQ(res.summary.responses, 118u);
    }
}

TEST_F(NmfTest, TiledUpdatesMatchADenseReference) {
  // One iteration from the state after the first, computed with dense N x N matrices masked
  // to the support, against the tiled engine's second iteration.
  const Exact e(9, 5, 3);
  std::vector<std::uint8_t> valid(81, 1);
  valid[40] = 0;
  const responses::Reader r(write_noisy(e, 2, valid));
  std::vector<float> data(r.info().row_floats() * 9);
  r.read_rows(0, 9, data);
  NmfOptions opt;
  opt.terms = 2;
  opt.tile = 4;
  opt.iterations = 1;
  opt.scheme = NmfScheme::kMultiplicative;
  const NmfModelData first = factor_nmf(r, e.k, opt).model;
  opt.iterations = 2;
  const NmfModelData second = factor_nmf(r, e.k, opt).model;
  const int N = 81, T = 2;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> R, G, F(N * T), H(T * N);
    for (int i = 0; i < N * T; ++i) F[i] = first.F[c * N * T + i];
    for (int i = 0; i < N * T; ++i) H[i] = first.H[c * N * T + i];
    dense_support(r.info(), data, valid, e.k, c, R, G);
    auto Q = [&](int i, int o) {
      double p = 0;
      for (int t = 0; t < T; ++t) p += F[i * T + t] * H[t * N + o];
      return p * G[i * N + o];
    };
    std::vector<double> num(T * N, 0), den(T * N, 0);
    for (int i = 0; i < N; ++i)
      for (int o = 0; o < N; ++o)
        for (int t = 0; t < T; ++t) {
          num[t * N + o] += F[i * T + t] * R[i * N + o];
          den[t * N + o] += F[i * T + t] * Q(i, o);
        }
    for (int j = 0; j < T * N; ++j) H[j] *= num[j] / std::max(den[j], 1e-30);
    std::vector<double> nf(N * T, 0), df(N * T, 0);
    for (int i = 0; i < N; ++i)
      for (int o = 0; o < N; ++o)
        for (int t = 0; t < T; ++t) {
          nf[i * T + t] += R[i * N + o] * H[t * N + o];
          df[i * T + t] += Q(i, o) * H[t * N + o];
        }
    for (int j = 0; j < N * T; ++j) F[j] *= nf[j] / std::max(df[j], 1e-30);
    for (int j = 0; j < N * T; ++j) {
      EXPECT_NEAR(second.H[c * N * T + j], H[j], 1e-5 * std::abs(H[j]) + 1e-12) << c << " H " << j;
      EXPECT_NEAR(second.F[c * N * T + j], F[j], 1e-5 * std::abs(F[j]) + 1e-12) << c << " F " << j;
    }
  }
}

TEST_F(NmfTest, CoordinateDescentMatchesADenseReference) {
  // The first iteration of coordinate descent (after the multiplicative warm-up) from the
  // state before it, with dense N x N weights: per column of H and then per row of F, the Gram
  // matrix and right-hand side summed directly and the same cyclic sweeps, in double.
  const Exact e(9, 5, 3);
  std::vector<std::uint8_t> valid(81, 1);
  valid[31] = 0;
  const responses::Reader r(write_noisy(e, 3, valid));
  std::vector<float> data(r.info().row_floats() * 9);
  r.read_rows(0, 9, data);
  NmfOptions opt;
  opt.terms = 3;
  opt.tile = 4;
  opt.iterations = kCoordinateWarmUp;
  opt.scheme = NmfScheme::kCoordinate;
  const NmfModelData first = factor_nmf(r, e.k, opt).model;
  opt.iterations = kCoordinateWarmUp + 1;
  const NmfModelData second = factor_nmf(r, e.k, opt).model;
  const int N = 81, T = 3, sweeps = 8;
  auto solve = [&](std::vector<double> A, const std::vector<double>& b, double* x) {
    for (int s = 0; s < sweeps; ++s)
      for (int a = 0; a < T; ++a) {
        if (!(A[a * T + a] > 0)) continue;
        double g = b[a];
        for (int k = 0; k < T; ++k) g -= A[a * T + k] * x[k];
        x[a] = std::max(1e-12, x[a] + g / A[a * T + a]);
      }
  };
  for (int c = 0; c < 3; ++c) {
    std::vector<double> R, G, F(N * T), H(T * N);
    for (int i = 0; i < N * T; ++i) F[i] = first.F[c * N * T + i];
    for (int i = 0; i < N * T; ++i) H[i] = first.H[c * N * T + i];
    dense_support(r.info(), data, valid, e.k, c, R, G);
    for (int o = 0; o < N; ++o) {
      std::vector<double> A(T * T, 0), b(T, 0);
      for (int i = 0; i < N; ++i)
        for (int a = 0; a < T; ++a) {
          b[a] += F[i * T + a] * R[i * N + o];
          for (int k = 0; k < T; ++k) A[a * T + k] += G[i * N + o] * F[i * T + a] * F[i * T + k];
        }
      double h[T];
      for (int t = 0; t < T; ++t) h[t] = H[t * N + o];
      solve(A, b, h);
      for (int t = 0; t < T; ++t) H[t * N + o] = h[t];
    }
    for (int i = 0; i < N; ++i) {
      if (!valid[i]) continue;
      std::vector<double> A(T * T, 0), b(T, 0);
      for (int o = 0; o < N; ++o)
        for (int a = 0; a < T; ++a) {
          b[a] += R[i * N + o] * H[a * N + o];
          for (int k = 0; k < T; ++k) A[a * T + k] += G[i * N + o] * H[a * N + o] * H[k * N + o];
        }
      solve(A, b, &F[i * T]);
    }
    for (int j = 0; j < T * N; ++j) {
      EXPECT_NEAR(second.H[c * N * T + j], H[j], 1e-3 * std::abs(H[j]) + 1e-6) << c << " H " << j;
      EXPECT_NEAR(second.F[c * N * T + j], F[j], 1e-3 * std::abs(F[j]) + 1e-6) << c << " F " << j;
    }
    for (int t = 0; t < T; ++t) EXPECT_EQ(second.F[c * N * T + 31 * T + t], 0.0f);
  }
}

TEST_F(NmfTest, PortableAndAvx2BandLoopsAgree) {
  const Exact e(13, 7, 3);
  Rng rng(4);
  const responses::Reader r(write("r.h5", 13, 13, 7, [&](int x, int y, int dx, int dy, int c) {
    return e.value(x, y, dx, dy, c) * float(0.7 + 0.6 * rng.uniform());
  }));
  for (NmfScheme scheme : kSchemes) {
    SCOPED_TRACE(scheme_name(scheme));
    NmfOptions opt;
    opt.terms = 3;
    opt.iterations = 10;
    opt.tile = 5;
    opt.scheme = scheme;
    const NmfResult fast = factor_nmf(r, e.k, opt);
    detail::use_portable_kernels(true);
    const NmfResult portable = factor_nmf(r, e.k, opt);
    detail::use_portable_kernels(false);
    // Coordinate descent may set an entry to exactly 0 in one and to a tiny value in the other.
    for (std::size_t j = 0; j < fast.model.F.size(); ++j)
      ASSERT_NEAR(fast.model.F[j], portable.model.F[j], 1e-4 * portable.model.F[j] + 1e-6) << j;
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(fast.summary.final_error[c] / portable.summary.final_error[c], 1.0, 1e-4);
    EXPECT_NEAR(fast.summary.relative_error_max, portable.summary.relative_error_max, 1e-6);
  }
}

TEST_F(NmfTest, SameSeedSameBytesForAnyThreadCount) {
  const Exact e(20, 7, 3);
  const responses::Reader r(write_exact(e));
  for (NmfScheme scheme : kSchemes) {
    SCOPED_TRACE(scheme_name(scheme));
    NmfOptions opt;
    opt.terms = 3;
    opt.iterations = 8;
    opt.tile = 4;
    opt.scheme = scheme;
    omp_set_num_threads(1);
    const NmfResult one = factor_nmf(r, e.k, opt);
    omp_set_num_threads(2);
    const NmfResult two = factor_nmf(r, e.k, opt);
    const NmfResult again = factor_nmf(r, e.k, opt);
    EXPECT_EQ(one.model.F, two.model.F);
    EXPECT_EQ(one.model.H, two.model.H);
    EXPECT_EQ(one.model.error_history, two.model.error_history);
    write_nmf_model(dir_ / "a.h5", two.model);
    write_nmf_model(dir_ / "b.h5", again.model);
    write_nmf_model(dir_ / "c.h5", one.model);
    EXPECT_TRUE(io::same_contents(dir_ / "a.h5", dir_ / "b.h5"));
    EXPECT_TRUE(io::same_contents(dir_ / "a.h5", dir_ / "c.h5"));
    opt.seed = 2;
    EXPECT_NE(factor_nmf(r, e.k, opt).model.F, one.model.F);
  }
}

TEST_F(NmfTest, StreamedGivesTheSameBytesAsInMemory) {
  const Exact e(20, 7, 3);
  const responses::Reader r(write_exact(e));
  for (NmfScheme scheme : kSchemes) {
    SCOPED_TRACE(scheme_name(scheme));
    NmfOptions opt;
    opt.terms = 3;
    opt.iterations = 6;
    opt.tile = 6;
    opt.scheme = scheme;
    const NmfResult memory = factor_nmf(r, e.k, opt);
    EXPECT_FALSE(memory.summary.streamed);
    const int threads = omp_get_max_threads();
    // Just enough for one block (no read-ahead), then enough for read-ahead too.
    const std::size_t least = nmf_memory_needed(r.info(), opt, 2, true, threads);
    ASSERT_LT(least, nmf_memory_needed(r.info(), opt, 2, false, threads));
    for (std::size_t budget : {least, least + 6 * 20 * 3 * 49 * 4}) {
      opt.memory_budget = budget;
      const NmfResult streamed = factor_nmf(r, e.k, opt);
      EXPECT_TRUE(streamed.summary.streamed);
      EXPECT_LE(streamed.summary.memory_planned, budget);
      EXPECT_EQ(streamed.model.F, memory.model.F);
      EXPECT_EQ(streamed.model.H, memory.model.H);
      EXPECT_EQ(streamed.model.error_history, memory.model.error_history);
      EXPECT_EQ(streamed.summary.relative_error_max, memory.summary.relative_error_max);
    }
    opt.memory_budget = least - 1;
    EXPECT_THAT(error_message([&] { factor_nmf(r, e.k, opt); }),
                HasSubstr("is too small for '" + r.path().string() + "': streaming it needs"));
  }
}

TEST_F(NmfTest, StopsWhenTheErrorSettles) {
  const Exact e(10, 5, 2);
  const responses::Reader r(write_exact(e));
  NmfOptions opt;
  opt.terms = 2;
  opt.iterations = 10000;
  opt.tolerance = 1e-2;
  const NmfResult res = factor_nmf(r, e.k, opt);
  EXPECT_TRUE(res.summary.converged);
  EXPECT_LT(res.summary.iterations, 10000);
  EXPECT_EQ(res.model.iterations(), res.summary.iterations);
  EXPECT_EQ(res.summary.final_error, res.model.error_history.back());
}

TEST_F(NmfTest, BadInputsAreErrorsWithHints) {
  const Exact e(8, 5, 2);
  const responses::Reader r(write_exact(e));
  NmfOptions opt;
  opt.terms = 0;
  EXPECT_THAT(error_message([&] { factor_nmf(r, e.k, opt); }),
              HasSubstr("the number of terms T must be at least 1, got 0"));
  opt.terms = 65;
  EXPECT_THAT(error_message([&] { factor_nmf(r, e.k, opt); }),
              HasSubstr("65 terms for the 64 points of '" + r.path().string() +
                        "': T must not exceed the number of points; pass a smaller --terms"));
  opt.terms = 2;
  NmfKernels k = e.k;
  k.labels.pop_back();
  EXPECT_THAT(error_message([&] { factor_nmf(r, k, opt); }),
              HasSubstr("the clusters do not match the 8x8 grid and K = 5"));
  k = e.k;
  k.kernels[3] = 0;
  EXPECT_THAT(error_message([&] { factor_nmf(r, k, opt); }), HasSubstr("must be positive"));

  // Clusters of another grid or kernel size.
  Clusters c;
  c.count = 1;
  c.width = c.height = 8;
  c.kernel_size = 3;
  c.feature_size = 1;
  c.labels.assign(64, 0);
  c.kernels.assign(27, 1.0f);
  c.features.assign(64, 0.0f);
  EXPECT_THAT(error_message([&] { kernels_from_clusters(c, r.info(), 1e-3, "c.h5"); }),
              HasSubstr("mismatched kernel sizes: 'c.h5' has K = 3, the responses K = 5"));
  c.kernel_size = 5;
  c.width = 9;
  EXPECT_THAT(error_message([&] { kernels_from_clusters(c, r.info(), 1e-3, "c.h5"); }),
              HasSubstr("'c.h5' holds clusters of a 9x8 grid, the responses have 8x8"));

  // NaN and negative responses: the reader's message, naming the file and the point.
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), -1.0f}) {
    const responses::Reader broken(
        write("bad.h5", 8, 8, 5, [&](int x, int y, int dx, int dy, int ch) {
          return x == 3 && y == 6 && dx == 1 && ch == 2 ? bad : e.value(x, y, dx, dy, ch);
        }));
    for (bool stream : {false, true}) {
      NmfOptions o = opt;
      if (stream)
        o.memory_budget = nmf_memory_needed(broken.info(), o, 2, true, omp_get_max_threads());
      const std::string m = error_message([&] { factor_nmf(broken, e.k, o); });
      EXPECT_THAT(m, HasSubstr("response at (3, 6) holds"));
      EXPECT_THAT(m, HasSubstr(std::isnan(bad) ? "NaN" : "a negative value"));
    }
  }
}

TEST_F(NmfTest, SingleClusterIsTheMeanKernelOfAllMeasuredPoints) {
  const Exact e(8, 5, 2);
  std::vector<std::uint8_t> valid(64, 1);
  valid[9] = 0;
  const responses::Reader r(write(
      "r.h5", 8, 8, 5,
      [&](int x, int y, int dx, int dy, int c) { return e.value(x, y, dx, dy, c); }, valid));
  const NmfKernels k = single_cluster(r, "mean", 1e-3);
  EXPECT_EQ(k.count, 1);
  EXPECT_EQ(k.labels[9], -1);
  EXPECT_EQ(k.labels[10], 0);
  std::vector<std::int32_t> labels(64, 0);
  labels[9] = -1;
  EXPECT_EQ(k.kernels, cluster_kernels(r, labels, 1, "mean", 1e-3));
}

TEST_F(NmfTest, ModelFilesRoundTripAndEvaluateTheFactoredForm) {
  const Exact e(9, 5, 2);
  const responses::Reader r(write_exact(e));
  NmfOptions opt;
  opt.terms = 2;
  opt.iterations = 3;
  opt.seed = 0xFFFFFFFFFFFFFFFFull;
  const NmfResult res = factor_nmf(r, e.k, opt);
  write_nmf_model(dir_ / "m.h5", res.model);
  const NmfModelData back = read_nmf_model(dir_ / "m.h5");
  EXPECT_EQ(back.F, res.model.F);
  EXPECT_EQ(back.H, res.model.H);
  EXPECT_EQ(back.labels, res.model.labels);
  EXPECT_EQ(back.kernels, res.model.kernels);
  EXPECT_EQ(back.error_history, res.model.error_history);
  EXPECT_EQ(back.seed, opt.seed);
  EXPECT_EQ(back.info.roi, r.info().roi);
  EXPECT_EQ(back.info.pixel_pitch_mm, 0.25);
  const auto model = load_model(dir_ / "m.h5");  // dispatches to load_nmf_model
  EXPECT_EQ(model->method(), "nmf");
  EXPECT_EQ(model->factored_bytes(), (2 * 3 * 81 * 2 + 2 * 25 * 3) * sizeof(float));
  std::vector<float> out(75);
  model->response(8, 0, out);  // a corner: most of the window is outside the grid
  for (int dy = -2; dy <= 2; ++dy)
    for (int dx = -2; dx <= 2; ++dx)
      for (int c = 0; c < 3; ++c) {
        const float v = out[responses::window_index(5, dx, dy, c)];
        if (!in_support(r.info(), 8, 0, dx, dy)) {
          EXPECT_EQ(v, 0.0f);
          continue;
        }
        double fh = 0;
        const int o = (0 + dy) * 9 + 8 + dx;
        for (int t = 0; t < 2; ++t)
          fh += double(back.F[(c * 81 + 8) * 2 + t]) * back.H[(c * 2 + t) * 81 + o];
        EXPECT_NEAR(v, fh * back.kernels[75 + responses::window_index(5, dx, dy, c)],
                    1e-6 * std::abs(v));
      }
  // Files of another kind, or damaged, are refused with the file's name.
  EXPECT_THAT(error_message([&] { load_nmf_model(r.path()); }),
              HasSubstr("is not an nmf model (no schema attribute \"model-nmf/1\")"));
}

}  // namespace
}  // namespace tl::factor
