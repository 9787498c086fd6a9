#include "factor/svdga.h"

#include <cblas.h>

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <pagmo/algorithm.hpp>
#include <pagmo/algorithms/cmaes.hpp>
#include <pagmo/algorithms/compass_search.hpp>
#include <pagmo/algorithms/de.hpp>
#include <pagmo/algorithms/sga.hpp>
#include <pagmo/population.hpp>
#include <pagmo/problem.hpp>

#include "mpi/comm.h"
#include "util/error.h"
#include "util/rng.h"

namespace tl::factor {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) {
  return std::chrono::duration<double>(Clock::now() - t).count();
}

// The support window of matrix row `row`: offsets dx in [x0, x1], dy in [y0, y1].
struct Support {
  int x0, x1, y0, y1;
  std::size_t count() const { return std::size_t(x1 - x0 + 1) * (y1 - y0 + 1); }
};
Support support_of(const responses::Info& in, std::int32_t point) {
  const int h = in.kernel_size / 2, x = point % in.width, y = point / in.width;
  return {std::max(-h, -x), std::min(h, in.width - 1 - x), std::max(-h, -y),
          std::min(h, in.height - 1 - y)};
}

std::size_t support_entries(const SvdGaData& d) {
  std::size_t n = 0;
  for (std::int32_t p : d.rows) n += support_of(d.info, p).count();
  return n;
}

// Sum over the support of row `point` of (model - data)^2.
double row_error(const responses::Info& in, std::int32_t point, const float* model,
                 const float* data) {
  const Support s = support_of(in, point);
  const int K = in.kernel_size, h = K / 2;
  double sum = 0;
  for (int dy = s.y0; dy <= s.y1; ++dy)
    for (int dx = s.x0; dx <= s.x1; ++dx) {
      const int d = (dy + h) * K + dx + h;
      const double e = double(model[d]) - double(data[d]);
      sum += e * e;
    }
  return sum;
}

Eigen::MatrixXd thin_q(const Eigen::MatrixXd& a) {
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
  return qr.householderQ() * Eigen::MatrixXd::Identity(a.rows(), a.cols());
}

}  // namespace

// ---- Data ----

namespace {

// The rows, their slices and this process's share of them, from `valid`; R sized for it.
SvdGaData shaped(const responses::Info& info, std::span<const std::uint8_t> valid) {
  if (std::string why; !info.IsValid(&why)) throw Error("svd-ga: " + why);
  SvdGaData d;
  d.info = info;
  d.valid.assign(valid.begin(), valid.end());
  for (std::size_t p = 0; p < valid.size(); ++p)
    if (valid[p]) d.rows.push_back(std::int32_t(p));
  if (d.rows.empty())
    throw Error("the responses have no measured point (valid is 0 everywhere)",
                "pass the responses.h5 of a measured sample");
  const mpi::RowSlices even(int(d.m()));
  for (int s = 0; s <= even.count(); ++s) d.bounds.push_back(even.begin(s));
  for (const int s : even.mine())
    for (int i = even.begin(s); i < even.end(s); ++i) d.held.push_back(i);
  for (auto& r : d.R) r.resize(d.held.size() * d.n());
  return d;
}

// Held row h from a point's responses as stored ([K*K][rgb]), checked.
void take_row(SvdGaData& d, std::size_t h, const float* src) {
  const std::size_t n = d.n();
  for (std::size_t k = 0; k < n; ++k)
    for (int c = 0; c < 3; ++c) {
      const float v = src[k * 3 + c];
      if (!std::isfinite(v) || v < 0) {
        const int p = d.rows[d.held[h]];
        throw Error("response (" + std::to_string(p % d.info.width) + ", " +
                        std::to_string(p / d.info.width) + ") holds " +
                        (std::isfinite(v) ? "a negative value" : "NaN or Inf"),
                    "the data must be finite and non-negative; re-run the tool that wrote it");
      }
      d.R[c][h * n + k] = v;
    }
}

// Every channel's largest value over all processes' rows (maxima are exact in any order).
void find_channel_max(SvdGaData& d) {
  const mpi::RowSlices slices = d.slices();
  std::vector<double> peak(std::size_t(slices.count()) * 3, 0.0);
  std::size_t h = 0;
  const std::size_t n = d.n();
  for (const int s : slices.mine())
    for (int i = slices.begin(s); i < slices.end(s); ++i, ++h)
      for (std::size_t k = 0; k < n; ++k)
        for (int c = 0; c < 3; ++c)
          peak[std::size_t(s) * 3 + c] =
              std::max(peak[std::size_t(s) * 3 + c], double(d.R[c][h * n + k]));
  mpi::share(slices, peak, 3);
  for (int s = 0; s < slices.count(); ++s)
    for (int c = 0; c < 3; ++c) d.channel_max[c] = std::max(d.channel_max[c], peak[s * 3 + c]);
  for (int c = 0; c < 3; ++c)
    if (!(d.channel_max[c] > 0))
      throw Error("colour channel " + std::to_string(c) + " of the responses is zero everywhere",
                  "the transforms scale by each channel's maximum; pass measured responses");
}

}  // namespace

SvdGaData make_svdga_data(const responses::Info& info, std::span<const float> responses,
                          std::span<const std::uint8_t> valid) {
  const std::size_t N = std::size_t(info.width) * info.height, n = info.window();
  if (responses.size() != N * n * 3 || valid.size() != N)
    throw Error("internal: svd-ga data of the wrong size");
  SvdGaData d = shaped(info, valid);
  for (std::size_t h = 0; h < d.held.size(); ++h)
    take_row(d, h, responses.data() + std::size_t(d.rows[d.held[h]]) * n * 3);
  find_channel_max(d);
  return d;
}

SvdGaData read_svdga_data(const responses::Reader& r, const Progress& progress) {
  const responses::Info& in = r.info();
  SvdGaData d = shaped(in, r.valid());
  // The grid rows that hold this process's matrix rows, a block of them at a time.
  const int block = std::max(1, int((std::size_t(64) << 20) / (in.row_floats() * 4)));
  std::vector<float> rows;
  std::size_t h = 0;
  while (h < d.held.size()) {
    const int y0 = d.rows[d.held[h]] / in.width;
    const int n = std::min(block, in.height - y0);
    rows.resize(in.row_floats() * n);
    r.read_rows(y0, n, rows);
    for (; h < d.held.size() && d.rows[d.held[h]] / in.width < y0 + n; ++h)
      take_row(d, h,
               rows.data() + std::size_t(d.rows[d.held[h]] - y0 * in.width) * in.window() * 3);
    report(progress, double(h) / double(d.held.size()), "reading responses");
  }
  find_channel_max(d);
  return d;
}

SvdGaData subsample_rows(const SvdGaData& d, std::size_t rows, std::uint64_t seed) {
  if (rows >= d.m() || rows == 0) return d;
  // Partial Fisher-Yates with the project's portable RNG, then grid order.
  std::vector<std::size_t> idx(d.m());
  std::iota(idx.begin(), idx.end(), 0);
  Rng rng(seed, 0x5ab5);
  for (std::size_t i = 0; i < rows; ++i) std::swap(idx[i], idx[i + rng.below(d.m() - i)]);
  idx.resize(rows);
  std::ranges::sort(idx);
  SvdGaData s;
  s.info = d.info;
  s.valid = d.valid;
  s.channel_max = d.channel_max;
  // The subset of each slice stays a slice, with the process that held it.
  const mpi::RowSlices from = d.slices();
  s.bounds.assign(1, 0);
  std::size_t next = 0;
  for (int sl = 0; sl < from.count(); ++sl) {
    while (next < idx.size() && idx[next] < std::size_t(from.end(sl))) ++next;
    s.bounds.push_back(int(next));
  }
  std::vector<std::size_t> held_at(d.m(), 0);  // where a held row of d is, by matrix row
  for (std::size_t h = 0; h < d.held.size(); ++h) held_at[d.held[h]] = h;
  const mpi::RowSlices to = s.slices();
  for (const int sl : to.mine())
    for (int i = to.begin(sl); i < to.end(sl); ++i) s.held.push_back(i);
  const std::size_t n = d.n();
  for (int c = 0; c < 3; ++c) s.R[c].resize(s.held.size() * n);
  for (std::size_t i = 0; i < rows; ++i) s.rows.push_back(d.rows[idx[i]]);
  for (std::size_t h = 0; h < s.held.size(); ++h)
    for (int c = 0; c < 3; ++c)
      std::copy_n(d.R[c].data() + held_at[idx[s.held[h]]] * n, n, s.R[c].data() + h * n);
  return s;
}

// ---- Rank-K fit ----

RankFit fit_rank(std::span<const float> A, std::size_t M, std::size_t n, int terms,
                 const RankOptions& opt, std::vector<double>* basis, const mpi::RowSlices* given) {
  if (terms < 1 || std::size_t(terms) > std::min(M, n))
    throw Error("cannot fit " + std::to_string(terms) + " terms to a " + std::to_string(M) + " x " +
                    std::to_string(n) + " matrix",
                "terms must be 1..min(rows, K*K)");
  if (!given && mpi::size() > 1) throw Error("internal: fit_rank of a whole matrix under MPI");
  const mpi::RowSlices slices = given ? *given : mpi::RowSlices(int(M));
  if (std::size_t(slices.end(slices.count() - 1)) != M)
    throw Error("internal: fit_rank: slices of another matrix");
  // Where each of this process's slices begins in A (its rows, in slice order).
  std::vector<std::size_t> at(slices.count(), 0);
  std::size_t held = 0;
  for (const int s : slices.mine()) {
    at[s] = held;
    held += slices.end(s) - slices.begin(s);
  }
  if (!given) held = M;  // alone: A is whole
  if (A.size() != held * n) throw Error("internal: fit_rank: matrix of the wrong size");
  const std::size_t b =
      std::min({n, M, std::size_t(terms) + std::size_t(std::max(0, opt.oversample))});
  Eigen::MatrixXd V(n, b);
  if (basis && basis->size() == n * b) {
    V = Eigen::Map<const Eigen::MatrixXd>(basis->data(), n, b);
  } else {
    Rng rng(0x5eed, n * 131 + b);
    for (std::size_t j = 0; j < b; ++j)
      for (std::size_t i = 0; i < n; ++i) V(i, j) = rng.normal();
  }
  V = thin_q(V);
  // Every product over the rows is taken slice by slice, with the same calls for any number of
  // processes: Y = A V row by row; Z = A^T Y as each slice's product, in doubles, added in
  // slice order (mpi::ordered_sum).
  std::vector<float> Vf(n * b), Y(held * b), Z(n * b);
  auto rows_of = [&](int s) { return int(slices.end(s) - slices.begin(s)); };
  auto to_float = [&] {  // row-major n x b for sgemm
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < b; ++j) Vf[i * b + j] = float(V(i, j));
  };
  auto times_v = [&] {  // Y = A V, this process's rows
    to_float();
    for (const int s : slices.mine())
      if (rows_of(s) > 0)
        cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, rows_of(s), int(b), int(n), 1.0f,
                    A.data() + at[s] * n, int(n), Vf.data(), int(b), 0.0f, Y.data() + at[s] * b,
                    int(b));
  };
  auto slice_z = [&](int s, std::span<double> part) {  // slice s's A^T Y
    if (rows_of(s) == 0) return;
    cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, int(n), int(b), rows_of(s), 1.0f,
                A.data() + at[s] * n, int(n), Y.data() + at[s] * b, int(b), 0.0f, Z.data(), int(b));
    for (std::size_t k = 0; k < n * b; ++k) part[k] = Z[k];
  };
  RankFit out;
  std::vector<double> prev(terms, 0.0), zsum;
  for (out.iterations = 1; out.iterations <= opt.max_iterations; ++out.iterations) {
    times_v();
    const int last = mpi::ordered_sum(slices, zsum, n * b, slice_z);
    zsum.resize(n * b);
    mpi::broadcast(zsum, last);
    Eigen::MatrixXd Zd(n, b);
    for (std::size_t i = 0; i < n; ++i)
      for (std::size_t j = 0; j < b; ++j) Zd(i, j) = zsum[i * b + j];
    // Ritz values of A^T A on the block (sorted, so rotations inside the block of nearly equal
    // singular values do not look like change) decide convergence.
    const Eigen::MatrixXd H = V.transpose() * Zd;
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> ritz(0.5 * (H + H.transpose()),
                                                        Eigen::EigenvaluesOnly);
    V = thin_q(Zd);
    const Eigen::VectorXd& lambda = ritz.eigenvalues();  // ascending
    double change = 0;
    for (int j = 0; j < terms; ++j) {
      const double sj = std::sqrt(std::max(0.0, lambda(Eigen::Index(b) - 1 - j)));
      change = std::max(change, std::abs(sj - prev[j]));
      prev[j] = sj;
    }
    if (prev[0] == 0 || change <= opt.tolerance * prev[0]) break;
  }
  out.iterations = std::min(out.iterations, opt.max_iterations);
  // Rayleigh-Ritz: A V = Q R, R = U S W^T gives A ~ (Q U) S (V W)^T. Y is M x b, small: every
  // process gathers it whole and does the same.
  times_v();
  std::vector<float> whole(M * b);
  for (const int s : slices.mine())
    std::copy_n(Y.data() + at[s] * b, std::size_t(rows_of(s)) * b,
                whole.data() + std::size_t(slices.begin(s)) * b);
  mpi::share_rows(slices, whole, b);
  Eigen::MatrixXd Yd(M, b);
  for (std::size_t i = 0; i < M; ++i)
    for (std::size_t j = 0; j < b; ++j) Yd(i, j) = whole[i * b + j];
  Eigen::HouseholderQR<Eigen::MatrixXd> qy(Yd);
  const Eigen::MatrixXd Q = qy.householderQ() * Eigen::MatrixXd::Identity(M, b);
  const Eigen::MatrixXd R = qy.matrixQR().topRows(b).triangularView<Eigen::Upper>();
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::MatrixXd F = Q * svd.matrixU(), Vr = V * svd.matrixV();
  out.f.resize(std::size_t(terms) * M);
  out.v.resize(std::size_t(terms) * n);
  for (int j = 0; j < terms; ++j) {
    Eigen::Index top = 0;
    Vr.col(j).cwiseAbs().maxCoeff(&top);
    const double sign = Vr(top, j) < 0 ? -1.0 : 1.0;
    out.s.push_back(svd.singularValues()(j));
    for (std::size_t i = 0; i < M; ++i) out.f[j * M + i] = float(sign * F(i, j));
    for (std::size_t i = 0; i < n; ++i) out.v[j * n + i] = float(sign * Vr(i, j));
  }
  if (basis) basis->assign(Vr.data(), Vr.data() + n * b);
  return out;
}

// ---- Fitness ----

SvdGaEvaluator::SvdGaEvaluator(const SvdGaData& data, int terms, RankOptions opt)
    : d_(data), terms_(terms), opt_(opt) {
  if (terms < 1 || std::size_t(terms) > data.n())
    throw Error(
        "terms must be 1..K*K = " + std::to_string(data.n()) + ", got " + std::to_string(terms),
        "a response has K*K offsets, so it holds at most K*K terms");
  if (std::size_t(terms) > data.m())
    throw Error(std::to_string(terms) + " terms exceed the " + std::to_string(data.m()) +
                    " measured points",
                "use fewer terms");
}

double SvdGaEvaluator::fit_channel(const Transform& t, int c, RankFit* keep) {
  const std::size_t M = d_.m(), n = d_.n(), held = d_.held.size();
  const Transform::Coefficients coef = t.coefficients(c, d_.info.kernel_size);
  const float* R = d_.R[c].data();
  work_.resize(held * n);  // on the first fit: an evaluator made only to check costs nothing
#pragma omp parallel for schedule(static)
  for (std::size_t i = 0; i < held; ++i) {
    std::copy_n(R + i * n, n, work_.data() + i * n);
    forward_row(coef, std::span(work_.data() + i * n, n));
  }
  const mpi::RowSlices slices = d_.slices();
  RankFit fit = fit_rank(work_, M, n, terms_, opt_, &basis_[c], &slices);
  iterations_ += fit.iterations;
  std::vector<float> G(std::size_t(terms_) * n);  // s_j v_j
  for (int j = 0; j < terms_; ++j)
    for (std::size_t k = 0; k < n; ++k) G[j * n + k] = float(fit.s[j]) * fit.v[j * n + k];
  // This process's rows of the model, slice by slice, into work_ (the fit is done with it);
  // their errors summed per slice in row order, and the slices' sums in slice order: any
  // thread count, any number of processes.
  std::vector<double> err(held), per_slice(slices.count(), 0.0);
  std::size_t h = 0;
  for (const int s : slices.mine()) {
    const int rows = slices.end(s) - slices.begin(s);
    if (rows > 0)
      cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, rows, int(n), terms_, 1.0f,
                  fit.f.data() + slices.begin(s), int(M), G.data(), int(n), 0.0f,
                  work_.data() + h * n, int(n));
#pragma omp parallel for schedule(static)
    for (std::size_t i = h; i < h + rows; ++i) {
      inverse_row(coef, std::span(work_.data() + i * n, n));
      err[i] = row_error(d_.info, d_.rows[d_.held[i]], work_.data() + i * n, R + i * n);
    }
    per_slice[s] = std::accumulate(err.begin() + h, err.begin() + h + rows, 0.0);
    h += rows;
  }
  mpi::share(slices, per_slice, 1);
  if (keep) *keep = std::move(fit);
  return std::accumulate(per_slice.begin(), per_slice.end(), 0.0);
}

double SvdGaEvaluator::rmse(const Transform& t) {
  if (std::string why; !t.IsValid(&why)) throw Error("svd-ga: " + why);
  double sum = 0;
  for (int c = 0; c < 3; ++c) sum += fit_channel(t, c, nullptr);
  ++evaluations_;
  return std::sqrt(sum / (3.0 * double(support_entries(d_))));
}

SvdGaModelData SvdGaEvaluator::model(const Transform& t) {
  if (std::string why; !t.IsValid(&why)) throw Error("svd-ga: " + why);
  SvdGaModelData m;
  m.info = d_.info;
  m.terms = terms_;
  m.transform = t;
  m.valid = d_.valid;
  const std::size_t N = m.points(), M = d_.m(), n = d_.n(), T = terms_;
  m.f.assign(3 * T * N, 0.0f);
  m.v.resize(3 * T * n);
  double sum = 0;
  for (int c = 0; c < 3; ++c) {
    RankFit fit;
    sum += fit_channel(t, c, &fit);
    for (std::size_t j = 0; j < T; ++j) {
      m.s.push_back(fit.s[j]);
      for (std::size_t i = 0; i < M; ++i) m.f[(c * T + j) * N + d_.rows[i]] = fit.f[j * M + i];
      std::copy_n(fit.v.data() + j * n, n, m.v.data() + (c * T + j) * n);
    }
  }
  ++evaluations_;
  m.rmse = std::sqrt(sum / (3.0 * double(support_entries(d_))));
  return m;
}

double svdga_rmse_exact(const SvdGaData& d, const Transform& t, int terms) {
  if (std::string why; !t.IsValid(&why)) throw Error("svd-ga: " + why);
  if (d.held.size() != d.m()) throw Error("internal: svdga_rmse_exact needs every row");
  const std::size_t M = d.m(), n = d.n();
  double sum = 0;
  for (int c = 0; c < 3; ++c) {
    const Transform::Coefficients coef = t.coefficients(c, d.info.kernel_size);
    Eigen::MatrixXd A(M, n);
    std::vector<float> row(n);
    for (std::size_t i = 0; i < M; ++i) {
      std::copy_n(d.R[c].data() + i * n, n, row.data());
      forward_row(coef, row);
      for (std::size_t k = 0; k < n; ++k) A(i, k) = row[k];
    }
    Eigen::BDCSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const Eigen::MatrixXd B = svd.matrixU().leftCols(terms) *
                              svd.singularValues().head(terms).asDiagonal() *
                              svd.matrixV().leftCols(terms).transpose();
    for (std::size_t i = 0; i < M; ++i) {
      for (std::size_t k = 0; k < n; ++k) row[k] = float(B(i, k));
      inverse_row(coef, row);
      sum += row_error(d.info, d.rows[i], row.data(), d.R[c].data() + i * n);
    }
  }
  return std::sqrt(sum / (3.0 * double(support_entries(d))));
}

// ---- Search ----

bool SvdGaOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (terms < 1) return fail("terms must be at least 1, got " + std::to_string(terms));
  if (transform < 0 || transform > 3)
    return fail("unknown transform ID " + std::to_string(transform) + " (0, 1, 2 or 3)");
  if (algorithm != "sga" && algorithm != "cmaes" && algorithm != "de")
    return fail("unknown algorithm " + quote(algorithm) + " (sga, cmaes or de)");
  if (population < 5) return fail("the population needs at least 5 individuals");
  if (generations < 1) return fail("generations must be at least 1");
  if (stall < 1) return fail("stall must be at least 1 generation");
  if (!(stall_tolerance >= 0)) return fail("the stall tolerance must be non-negative");
  if (refine_evaluations < 0) return fail("refinement evaluations must be non-negative");
  const SvdGaBounds& b = bounds;
  if (!std::isfinite(b.scale_lo) || !std::isfinite(b.scale_hi) || !(b.scale_lo > 0))
    return fail("scale bounds (a_s, a_d) must be finite and positive");
  if (b.scale_lo > b.scale_hi)
    return fail("scale bounds inverted: " + std::to_string(b.scale_lo) + " > " +
                std::to_string(b.scale_hi));
  if (!std::isfinite(b.range_lo) || !std::isfinite(b.range_hi) || b.range_lo < 0)
    return fail("range bounds must be finite and the lower one non-negative");
  if (b.range_hi >= 0 && b.range_lo > b.range_hi)
    return fail("range bounds inverted: " + std::to_string(b.range_lo) + " > " +
                std::to_string(b.range_hi));
  return true;
}

std::string SvdGaSummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%d generations (%s), %lld evaluations, RMSE %.6g (%.3g%% below ID0's)",
                generations, stopped_by.c_str(), static_cast<long long>(evaluations), rmse,
                100 * gain_over_id0);
  return buf;
}

namespace {

// The chromosome seen by the optimiser: scale genes as log10, ranges as they are.
class Search {
 public:
  Search(SvdGaEvaluator& eval, int id, const SvdGaBounds& b, int kernel_size,
         const std::array<double, 3>& channel_max)
      : eval_(eval) {
    base_.id = id;
    base_.channel_max = channel_max;
    const int genes = Transform::gene_count(id);
    const double range_hi = b.range_hi < 0 ? (kernel_size / 2) * std::sqrt(2.0) : b.range_hi;
    for (int g = 0; g < genes; ++g) {
      const bool range = id == 3 && g >= 3;
      lo_.push_back(range ? b.range_lo : std::log10(b.scale_lo));
      hi_.push_back(range ? range_hi : std::log10(b.scale_hi));
    }
  }
  Transform decode(const pagmo::vector_double& x) const {
    Transform t = base_;
    t.genes.resize(x.size());
    for (std::size_t g = 0; g < x.size(); ++g)
      t.genes[g] = base_.id == 3 && g >= 3 ? x[g] : std::pow(10.0, x[g]);
    return t;
  }
  double evaluate(const pagmo::vector_double& x) { return eval_.rmse(decode(x)); }
  std::pair<pagmo::vector_double, pagmo::vector_double> bounds() const { return {lo_, hi_}; }

 private:
  SvdGaEvaluator& eval_;
  Transform base_;
  pagmo::vector_double lo_, hi_;
};

// pagmo copies its problem; the copies share the one Search (and its warm start).
struct Problem {
  Search* search = nullptr;
  pagmo::vector_double fitness(const pagmo::vector_double& x) const {
    return {search->evaluate(x)};
  }
  std::pair<pagmo::vector_double, pagmo::vector_double> get_bounds() const {
    return search->bounds();
  }
};

pagmo::algorithm make_algorithm(const std::string& name, int genes, unsigned seed) {
  if (name == "cmaes")
    return pagmo::algorithm{pagmo::cmaes(1, -1, -1, -1, -1, 0.3, 1e-9, 1e-9, true, true, seed)};
  if (name == "de") return pagmo::algorithm{pagmo::de(1, 0.8, 0.9, 2, 1e-9, 1e-9, seed)};
  // Mutation rate 1/genes: with 2-6 genes, pagmo's default 0.02 would hardly ever mutate.
  return pagmo::algorithm{
      pagmo::sga(1, 0.9, 10, 1.0 / genes, 20, 2, "sbx", "polynomial", "tournament", seed)};
}

unsigned fold_seed(std::uint64_t seed) {
  return unsigned(seed ^ (seed >> 32));
}

}  // namespace

SvdGaResult factor_svdga(const SvdGaData& data, const SvdGaOptions& opt, const Progress& progress) {
  const auto start = Clock::now();
  if (std::string why; !opt.IsValid(&why))
    throw Error("svd-ga: " + why, "see svd-ga --help for the ranges");
  SvdGaResult res;
  SvdGaSummary& s = res.summary;
  s.rows = data.m();
  Transform best;
  best.id = opt.transform;
  best.channel_max = data.channel_max;
  SvdGaEvaluator probe(data, opt.terms, opt.rank);  // checks terms before any search
  std::int64_t evaluations = 0;
  if (opt.transform == 0) {
    s.stopped_by = "no search";
  } else {
    // Scoring every row, the search reads the data itself rather than a copy.
    const bool sampled = opt.fitness_rows > 0 && opt.fitness_rows < data.m();
    const SvdGaData sub = sampled ? subsample_rows(data, opt.fitness_rows, opt.seed) : SvdGaData{};
    const SvdGaData& scored = sampled ? sub : data;
    s.search_rows = scored.m();
    SvdGaEvaluator eval(scored, opt.terms, opt.rank);
    Search search(eval, opt.transform, opt.bounds, data.info.kernel_size, data.channel_max);
    const pagmo::problem prob{Problem{&search}};
    const unsigned seed = fold_seed(opt.seed);
    pagmo::population pop{prob, pagmo::population::size_type(opt.population), seed};
    pagmo::algorithm algo =
        make_algorithm(opt.algorithm, Transform::gene_count(opt.transform), seed + 1);
    double best_f = pop.champion_f()[0];
    int stalled = 0;
    s.stopped_by = "generations";
    for (int g = 1; g <= opt.generations; ++g) {
      pop = algo.evolve(pop);
      double mean = 0;
      for (const auto& f : pop.get_f()) mean += f[0];
      mean /= double(pop.size());
      const double f = pop.champion_f()[0];
      res.model.history.push_back({f, mean});
      s.generations = g;
      stalled = f < best_f * (1 - opt.stall_tolerance) ? 0 : stalled + 1;
      best_f = std::min(best_f, f);
      char msg[96];
      std::snprintf(msg, sizeof msg, "generation %d/%d: best RMSE %.6g", g, opt.generations, f);
      report(progress, 0.9 * g / opt.generations, msg);
      if (stalled >= opt.stall) {
        s.stopped_by = "stall";
        break;
      }
    }
    pagmo::vector_double x = pop.champion_x();
    s.ga_rmse = best_f;
    if (opt.refine_evaluations > 0) {
      // The paper's fmincon step: a bounded local search from the GA's best.
      pagmo::population local{prob, 0u, seed};
      local.push_back(x, pop.champion_f());
      local =
          pagmo::algorithm{pagmo::compass_search(unsigned(opt.refine_evaluations), 0.1, 1e-4, 0.5)}
              .evolve(local);
      if (local.champion_f()[0] < best_f) x = local.champion_x(), best_f = local.champion_f()[0];
    }
    s.search_rmse = best_f;
    best = search.decode(x);
    evaluations = eval.evaluations();
    s.search_seconds = since(start);
  }
  // The final model: all rows, from a cold start, converged further than during the search.
  RankOptions final_rank = opt.rank;
  final_rank.max_iterations = std::max(final_rank.max_iterations, 300);
  final_rank.tolerance = std::min(final_rank.tolerance, 1e-6);
  SvdGaEvaluator full(data, opt.terms, final_rank);
  res.model = [&] {
    SvdGaModelData m = full.model(best);
    m.history = std::move(res.model.history);
    return m;
  }();
  report(progress, 1.0, "final model fitted");
  s.evaluations = evaluations + 1;
  res.model.evaluations = s.evaluations;
  res.model.algorithm = opt.transform == 0 ? "none" : opt.algorithm;
  res.model.seed = opt.seed;
  s.rmse = res.model.rmse;
  if (opt.transform == 0) {
    s.search_rmse = s.ga_rmse = s.id0_rmse = s.rmse;
  } else {
    Transform id0;
    id0.channel_max = data.channel_max;
    s.id0_rmse = full.rmse(id0);
    s.gain_over_id0 = s.id0_rmse > 0 ? (s.id0_rmse - s.rmse) / s.id0_rmse : 0.0;
  }
  s.seconds = since(start);
  return res;
}

}  // namespace tl::factor
