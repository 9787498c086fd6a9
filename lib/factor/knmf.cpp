#include "factor/knmf.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "factor/cd.h"
#include "mpi/comm.h"
#include "mpi/slices.h"
#include "util/clones.h"
#include "util/denormals.h"
#include "util/error.h"
#include "util/load.h"

namespace tl::factor {
namespace {

// The loops of the solves and of the error are built for x86-64-v3 (AVX2, FMA) as well as the
// baseline (util/clones.h).

// The state of one fit: the responses in planar form, the kernels, and the factors, all per
// channel. H is held transposed (exit point major) so that a point's terms are contiguous.
//
// Under MPI (mpi/slices.h) each process holds the responses of its slices of grid rows, in the
// three orders: by entry point and by offset for its rows' entry points, by exit point for its
// rows' exit points (read from the rows r beyond its own as well). It solves its rows of F and
// its columns of H, which every process then receives, so that all hold the whole F and H; an
// offset's V sums over every entry point, so each slice forms its part of the T x T problem
// from zero and the parts are added in slice order (mpi::ordered_sum), then every process
// solves every offset. The errors add per slice, in slice order. Alone, the process does the
// same additions, so the model's bytes do not depend on the number of processes.
class Engine {
 public:
  Engine(const responses::Reader& r, const NmfKernels& k, const NmfModelData& start,
         const KnmfOptions& opt, const Progress& progress)
      : info_(r.info()),
        W_(info_.width),
        Hh_(info_.height),
        K_(info_.kernel_size),
        rad_(K_ / 2),
        T_(start.terms),
        P_((T_ + kLanes - 1) / kLanes * kLanes),
        N_(std::size_t(W_) * Hh_),
        KK_(info_.window()),
        labels_(k.labels),
        gram_(cd::gram_kernel(false)),
        slices_(info_.height),
        mine_(slices_.mine()) {
    g_ = planar_kernels(k, KK_);
    const std::vector<std::uint8_t> valid = r.valid();
    use_.resize(N_);
    for (std::size_t p = 0; p < N_; ++p) use_[p] = valid[p] && labels_[p] >= 0;
    // This process's rows, and the local index of each (-1: another's).
    local_row_.assign(Hh_, -1);
    int rows = 0;
    for (const int s : mine_)
      for (int y = slices_.begin(s); y < slices_.end(s); ++y) local_row_[y] = rows++;
    Nl_ = std::size_t(rows) * W_;
    // The rows to read: this process's and r on either side of them (their entry points reach
    // its exit points), each once, in order.
    std::vector<std::uint8_t> read(Hh_, 0);
    for (const int s : mine_)
      for (int y = std::max(0, slices_.begin(s) - rad_); y < std::min(Hh_, slices_.end(s) + rad_);
           ++y)
        read[y] = 1;
    const int to_read = int(std::ranges::count(read, 1));
    // The orders solve_f, solve_h and solve_v read, so that every solve reads its responses in
    // sequence: gathered from one order, entry (o - d, d) of an exit point o and entry (i, d)
    // of an offset d are 6 KB (K = 39) apart, each on its own page, and the solves wait on
    // memory rather than compute (13.4 s per iteration on the paper-size marble at T = 15).
    data_.resize(3 * Nl_ * KK_);
    by_exit_.assign(data_.size(), 0.0f);
    by_offset_.resize(data_.size());
    point_w_.assign(N_, 1.0f);
    std::vector<float> row(std::size_t(W_) * KK_ * 3);
    int done = 0;
    for (int y = 0; y < Hh_; ++y) {
      if (!read[y]) continue;
      r.read_rows(y, 1, row);
      for (int x = 0; x < W_; ++x) {
        const std::size_t i = std::size_t(y) * W_ + x;
        const float* R = row.data() + std::size_t(x) * KK_ * 3;  // [K*K][rgb]
        if (opt.normalise && use_[i]) point_w_[i] = inverse_norm(R, x, y);
        const std::ptrdiff_t li = local_row_[y] < 0 ? -1 : std::ptrdiff_t(local_row_[y]) * W_ + x;
        for (std::size_t d = 0; d < KK_; ++d) {
          const int ox = x + int(d % K_) - rad_, oy = y + int(d / K_) - rad_;
          const bool exit_mine = ox >= 0 && ox < W_ && oy >= 0 && oy < Hh_ && local_row_[oy] >= 0;
          for (int c = 0; c < 3; ++c) {
            const float v = R[d * 3 + c];
            if (li >= 0) {
              data_[(c * Nl_ + li) * KK_ + d] = v;
              by_offset_[(c * KK_ + d) * Nl_ + li] = v;
            }
            if (exit_mine)
              by_exit_[(c * Nl_ + std::size_t(local_row_[oy]) * W_ + ox) * KK_ + d] = v;
          }
        }
      }
      report(progress, double(++done) / to_read, "loading responses");
    }
    // The error's weight of entry (i, d): w = G^-alpha / n_i, n_i = ||R_i||^2 (all channels, the
    // support) when normalising, else 1. With R~ = G s: w (R - G s)^2 = w G^2 (R / G - s)^2, so
    // the Gram weight is G^(2 - alpha) / n_i and the right-hand side R G^(1 - alpha) / n_i.
    const double alpha = opt.alpha;
    gram_w_.resize(g_.size());
    rhs_w_.resize(g_.size());
    err_w_.resize(g_.size());
    for (std::size_t j = 0; j < g_.size(); ++j) {
      gram_w_[j] = float(std::pow(double(g_[j]), 2 - alpha));
      rhs_w_[j] = float(std::pow(double(g_[j]), 1 - alpha));
      err_w_[j] = float(std::pow(double(g_[j]), -alpha));
    }
    const std::size_t nt = N_ * T_, np = N_ * P_;
    F_.assign(3 * np, 0.0f);
    Ht_.assign(3 * np, 0.0f);
    V_.assign(3 * KK_ * P_, 0.0f);
    for (int c = 0; c < 3; ++c)
      for (int t = 0; t < T_; ++t) {
        for (std::size_t p = 0; p < N_; ++p) {
          F_[c * np + p * P_ + t] = start.F[c * nt + p * T_ + t];
          Ht_[c * np + p * P_ + t] = start.H[c * nt + std::size_t(t) * N_ + p];
        }
        for (std::size_t d = 0; d < KK_; ++d) V_[(c * KK_ + d) * P_ + t] = 1.0f;  // Peers' model
      }
    err2_.resize(N_);
    ref2_.resize(N_);
    scratch_.resize(std::max(1, omp_get_max_threads()));
    const std::size_t most = std::max(KK_, N_);  // entries of one small problem
    for (auto& s : scratch_) {
      s.u.resize(most * P_);
      s.rows.resize(most);
      s.w.resize(most);
      s.gram.resize(std::size_t(T_) * T_);
      s.b.resize(P_);
    }
  }

  // One sweep for channel c: every row of F, then every column of H, then every offset's V.
  void sweep(int c) {
    solve_f(c);
    solve_h(c);
    solve_v(c);
  }

  // E of channel c; adds each point's squared error and norm to err2() and ref2() (this
  // process's points; collect() gathers them).
  double measure(int c) {
    std::vector<double> e(N_, 0.0);
    for (const int s : mine_) {
#pragma omp parallel
      {
        const DenormalsAsZero daz;
#pragma omp for schedule(static)
        for (std::ptrdiff_t i = std::ptrdiff_t(slices_.begin(s)) * W_;
             i < std::ptrdiff_t(slices_.end(s)) * W_; ++i)
          if (use_[i]) e[i] = measure_point(c, std::size_t(i));
      }
    }
    std::vector<double> per_slice(slices_.count(), 0.0);
    for (const int s : mine_)
      for (std::size_t i = std::size_t(slices_.begin(s)) * W_; i < std::size_t(slices_.end(s)) * W_;
           ++i)
        per_slice[s] += e[i];
    mpi::share(slices_, per_slice, 1);
    double E = 0;
    for (const double v : per_slice) E += v;
    return E;
  }

  // The per-point figures on the root.
  void collect() {
    mpi::gather_rows(slices_, err2_, W_);
    mpi::gather_rows(slices_, ref2_, W_);
  }

  // The factors of one channel, to extrapolate from or to go back to.
  struct Factors {
    std::vector<float> F, H, V;
  };
  void save(int c, Factors& x) const {
    const std::size_t nt = N_ * P_, vt = KK_ * P_;
    x.F.assign(F_.begin() + c * nt, F_.begin() + (c + 1) * nt);
    x.H.assign(Ht_.begin() + c * nt, Ht_.begin() + (c + 1) * nt);
    x.V.assign(V_.begin() + c * vt, V_.begin() + (c + 1) * vt);
  }
  void restore(int c, const Factors& x) {
    std::ranges::copy(x.F, F_.begin() + c * N_ * P_);
    std::ranges::copy(x.H, Ht_.begin() + c * N_ * P_);
    std::ranges::copy(x.V, V_.begin() + c * KK_ * P_);
  }
  // Channel c's factors X := X + beta (X - prev), every entry at least cd::kFloor (the rows'
  // padding stays 0).
  void extrapolate(int c, const Factors& prev, float beta) {
    const auto step = [this, beta](float* x, const std::vector<float>& p) {
      for (std::size_t r = 0; r < p.size(); r += P_)
        for (std::size_t j = r; j < r + T_; ++j)
          x[j] = std::max(cd::kFloor, x[j] + beta * (x[j] - p[j]));
    };
    step(F_.data() + c * N_ * P_, prev.F);
    step(Ht_.data() + c * N_ * P_, prev.H);
    step(V_.data() + c * KK_ * P_, prev.V);
  }

  void clear_stats() {
    std::ranges::fill(err2_, 0.0);
    std::ranges::fill(ref2_, 0.0);
  }
  const std::vector<std::uint8_t>& used() const {
    return use_;
  }
  const std::vector<double>& err2() const {
    return err2_;
  }
  const std::vector<double>& ref2() const {
    return ref2_;
  }

  // The factors in the file's layouts: F [3][N][T], H [3][T][N], V [3][T][K*K].
  void store(NmfModelData& m) const {
    const std::size_t nt = N_ * T_, np = N_ * P_;
    m.F.resize(3 * nt);
    m.H.resize(3 * nt);
    for (int c = 0; c < 3; ++c)
      for (std::size_t p = 0; p < N_; ++p)
        for (int t = 0; t < T_; ++t) {
          m.F[c * nt + p * T_ + t] = F_[c * np + p * P_ + t];
          m.H[c * nt + std::size_t(t) * N_ + p] = Ht_[c * np + p * P_ + t];
        }
    m.V.resize(3 * KK_ * T_);
    for (int c = 0; c < 3; ++c)
      for (std::size_t d = 0; d < KK_; ++d)
        for (int t = 0; t < T_; ++t)
          m.V[(std::size_t(c) * T_ + t) * KK_ + d] = V_[(c * KK_ + d) * P_ + t];
  }

 private:
  struct Scratch {
    std::vector<float> u;  // the entries' vectors, m x P (the padding 0)
    std::vector<const float*> rows;
    std::vector<float> w, gram, b;
  };

  // 1 / ||R_i||^2 over the support, all channels (0 for a response of norm 0), from point
  // (x, y)'s response as read ([K*K][rgb]).
  double inverse_norm(const float* R, int x, int y) const {
    double n2 = 0;
    for (int c = 0; c < 3; ++c)
      for (int dy = -rad_; dy <= rad_; ++dy)
        for (int dx = -rad_; dx <= rad_; ++dx) {
          if (x + dx < 0 || x + dx >= W_ || y + dy < 0 || y + dy >= Hh_) continue;
          const double v = R[(std::size_t(dy + rad_) * K_ + dx + rad_) * 3 + c];
          n2 += v * v;
        }
    return n2 > 0 ? 1.0 / n2 : 0.0;
  }
  // Point p's local index in data_ and by_exit_ (p on this process's rows).
  std::size_t local(std::size_t p) const {
    return std::size_t(local_row_[p / W_]) * W_ + p % W_;
  }

  const float* kernel(int c, std::size_t p) const {
    return weights(g_, c, p);
  }
  const float* weights(const std::vector<float>& w, int c, std::size_t p) const {
    return w.data() + (std::size_t(labels_[p]) * 3 + c) * KK_;
  }
  // Adds entry d of point i (u = a .* b, response value rv) to the problem in s.
  void add_entry(Scratch& s, int& m, int c, std::size_t i, std::size_t d, const float* a,
                 const float* b, float rv) const {
    const float pw = point_w_[i];
    add(s, m, a, b, weights(gram_w_, c, i)[d] * pw, weights(rhs_w_, c, i)[d] * pw * rv);
  }

  // Solves x (T floats) from the m entries gathered in s: A = sum w u u^T, b as gathered.
  void solve(Scratch& s, int m, float* x) const {
    if (m == 0) return;  // nothing constrains x
    for (int j = 0; j < m; ++j) s.rows[j] = s.u.data() + std::size_t(j) * P_;
    gram_(s.rows.data(), s.w.data(), m, T_, s.gram.data());
    cd::nnls(s.gram.data(), s.b.data(), x, T_);
  }

  // Adds entry (u = a .* b, weight w, response value rv) to the problem in s.
  void add(Scratch& s, int& m, const float* a, const float* b, float w, float rv) const {
    float* __restrict u = s.u.data() + std::size_t(m) * P_;
    float* __restrict sum = s.b.data();
    for (int t0 = 0; t0 < P_; t0 += kLanes)
#pragma omp simd
      for (int t = t0; t < t0 + kLanes; ++t) {
        u[t] = a[t] * b[t];
        sum[t] += rv * u[t];
      }
    s.w[m++] = w;
  }

  // The hot loops are per point, each in a function of its own built for x86-64-v3 as well
  // (util/clones.h): a function that holds an OpenMP region is not cloned where it matters,
  // since the region's body is outlined and called by pointer, which reaches the baseline. Each
  // writes out its walk over the window: one helper taking the body as a lambda made a sweep
  // 10-30% slower (40 x 40 marble, T = 8, interleaved), the body not inlined into the clones.

  // sum_t f[t] h[t] v[t] over a padded row, summed lane-wise and then across the lanes in a
  // fixed tree (a reduction clause leaves the last step to a scalar loop through memory).
  float dot3(const float* __restrict f, const float* __restrict h,
             const float* __restrict v) const {
    float acc[kLanes] = {};
    for (int t0 = 0; t0 < P_; t0 += kLanes)
#pragma omp simd
      for (int l = 0; l < kLanes; ++l) acc[l] += f[t0 + l] * h[t0 + l] * v[t0 + l];
    return ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
  }

  // Point i's weighted error (returned), and its squared error and norm (into err2_, ref2_).
  TL_CLONES double measure_point(int c, std::size_t i) {
    const std::size_t nt = N_ * P_;
    const int x = int(i % W_), y = int(i / W_);
    const float* __restrict f = F_.data() + c * nt + i * P_;
    const float* g = kernel(c, i);
    const float* ew = weights(err_w_, c, i);
    const double pw = point_w_[i];
    const float* R = data_.data() + (c * Nl_ + local(i)) * KK_;
    double E = 0, s2 = 0, n2 = 0;
    for (int dy = -rad_; dy <= rad_; ++dy) {
      if (y + dy < 0 || y + dy >= Hh_) continue;
      for (int dx = -rad_; dx <= rad_; ++dx) {
        if (x + dx < 0 || x + dx >= W_) continue;
        const std::size_t d = std::size_t(dy + rad_) * K_ + dx + rad_;
        const float* __restrict h = Ht_.data() + c * nt + (std::size_t(y + dy) * W_ + x + dx) * P_;
        const float* __restrict v = V_.data() + (c * KK_ + d) * P_;
        float q = dot3(f, h, v);
        q *= g[d];
        const double diff = double(R[d]) - q;
        E += diff * diff * ew[d];
        s2 += diff * diff;
        n2 += double(R[d]) * R[d];
      }
    }
    err2_[i] += s2;
    ref2_[i] += n2;
    return E * pw;
  }

  // Row i of F: entries o in i's window, u = H_o .* V_d.
  TL_CLONES void solve_f_point(int c, std::size_t i, Scratch& s) {
    const std::size_t nt = N_ * P_;
    const int x = int(i % W_), y = int(i / W_);
    const float* R = data_.data() + (c * Nl_ + local(i)) * KK_;
    std::fill(s.b.begin(), s.b.end(), 0.0f);
    int m = 0;
    for (int dy = -rad_; dy <= rad_; ++dy) {
      if (y + dy < 0 || y + dy >= Hh_) continue;
      for (int dx = -rad_; dx <= rad_; ++dx) {
        if (x + dx < 0 || x + dx >= W_) continue;
        const std::size_t d = std::size_t(dy + rad_) * K_ + dx + rad_;
        add_entry(s, m, c, i, d, Ht_.data() + c * nt + (std::size_t(y + dy) * W_ + x + dx) * P_,
                  V_.data() + (c * KK_ + d) * P_, R[d]);
      }
    }
    solve(s, m, F_.data() + c * nt + i * P_);
  }

  // Column o of H: entries i whose window holds o (d = o - i), u = F_i .* V_d.
  TL_CLONES void solve_h_point(int c, std::size_t o, Scratch& s) {
    const std::size_t nt = N_ * P_;
    const int ox = int(o % W_), oy = int(o / W_);
    const float* R = by_exit_.data() + (c * Nl_ + local(o)) * KK_;
    std::fill(s.b.begin(), s.b.end(), 0.0f);
    int m = 0;
    for (int dy = -rad_; dy <= rad_; ++dy) {
      const int iy = oy - dy;
      if (iy < 0 || iy >= Hh_) continue;
      for (int dx = -rad_; dx <= rad_; ++dx) {
        const int ix = ox - dx;
        if (ix < 0 || ix >= W_) continue;
        const std::size_t i = std::size_t(iy) * W_ + ix;
        if (!use_[i]) continue;
        const std::size_t d = std::size_t(dy + rad_) * K_ + dx + rad_;
        add_entry(s, m, c, i, d, F_.data() + c * nt + i * P_, V_.data() + (c * KK_ + d) * P_, R[d]);
      }
    }
    solve(s, m, Ht_.data() + c * nt + o * P_);
  }

  // V at offset d, slice sl's part of its problem: entries i of the slice's rows with i + d
  // inside the grid, u = F_i .* H_{i+d}; A (T x T), b (T) and the count of entries into
  // `part`, as doubles.
  TL_CLONES void v_part(int c, std::size_t d, int sl, Scratch& s, double* part) {
    const std::size_t nt = N_ * P_;
    const int dx = int(d % K_) - rad_, dy = int(d / K_) - rad_;
    const float* R = by_offset_.data() + (c * KK_ + d) * Nl_;
    std::fill(s.b.begin(), s.b.end(), 0.0f);
    int m = 0;
    for (int y = std::max(slices_.begin(sl), -dy); y < std::min(slices_.end(sl), Hh_ - dy); ++y)
      for (int x = std::max(0, -dx); x < std::min(W_, W_ - dx); ++x) {
        const std::size_t i = std::size_t(y) * W_ + x;
        if (!use_[i]) continue;
        add_entry(s, m, c, i, d, F_.data() + c * nt + i * P_,
                  Ht_.data() + c * nt + (std::size_t(y + dy) * W_ + x + dx) * P_, R[local(i)]);
      }
    const std::size_t tt = std::size_t(T_) * T_;
    if (m == 0) return;  // part stays 0
    for (int j = 0; j < m; ++j) s.rows[j] = s.u.data() + std::size_t(j) * P_;
    gram_(s.rows.data(), s.w.data(), m, T_, s.gram.data());
    for (std::size_t j = 0; j < tt; ++j) part[j] = s.gram[j];
    for (int t = 0; t < T_; ++t) part[tt + t] = s.b[t];
    part[tt + T_] = m;
  }

  // Every point of grid rows [y0, y1): its row of F or its column of H (solve_point: one of
  // the above).
  template <typename SolvePoint>
  void solve_all(int y0, int y1, SolvePoint solve_point) {
#pragma omp parallel
    {
      const DenormalsAsZero daz;
      Scratch& s = scratch_[omp_get_thread_num()];
#pragma omp for schedule(static)
      for (std::ptrdiff_t j = std::ptrdiff_t(y0) * W_; j < std::ptrdiff_t(y1) * W_; ++j)
        solve_point(std::size_t(j), s);
    }
  }
  // This process's rows of F, then every process's to every process.
  void solve_f(int c) {
    for (const int sl : mine_)
      solve_all(slices_.begin(sl), slices_.end(sl), [&](std::size_t i, Scratch& s) {
        if (use_[i]) solve_f_point(c, i, s);
      });
    share_rows(F_, c);
  }
  void solve_h(int c) {
    for (const int sl : mine_)
      solve_all(slices_.begin(sl), slices_.end(sl),
                [&](std::size_t o, Scratch& s) { solve_h_point(c, o, s); });
    share_rows(Ht_, c);
  }
  // Each offset's problem summed over the slices in slice order, on every process; then every
  // process solves every offset (T x T each: little beside forming them).
  void solve_v(int c) {
    const std::size_t per = std::size_t(T_) * T_ + T_ + 1, n = KK_ * per;
    std::vector<double> sum;
    const int last = mpi::ordered_sum(slices_, sum, n, [&](int sl, std::span<double> part) {
#pragma omp parallel
      {
        const DenormalsAsZero daz;
        Scratch& s = scratch_[omp_get_thread_num()];
#pragma omp for schedule(static)
        for (std::ptrdiff_t d = 0; d < std::ptrdiff_t(KK_); ++d)
          v_part(c, std::size_t(d), sl, s, part.data() + std::size_t(d) * per);
      }
    });
    sum.resize(n);
    mpi::broadcast(sum, last);
#pragma omp parallel
    {
      const DenormalsAsZero daz;
      Scratch& s = scratch_[omp_get_thread_num()];
#pragma omp for schedule(static)
      for (std::ptrdiff_t d = 0; d < std::ptrdiff_t(KK_); ++d) {
        const double* a = sum.data() + std::size_t(d) * per;
        const std::size_t tt = std::size_t(T_) * T_;
        if (a[tt + T_] == 0) continue;  // no entry reaches the offset: its V stays
        for (std::size_t j = 0; j < tt; ++j) s.gram[j] = float(a[j]);
        for (int t = 0; t < T_; ++t) s.b[t] = float(a[tt + t]);
        cd::nnls(s.gram.data(), s.b.data(), V_.data() + (c * KK_ + d) * P_, T_);
      }
    }
  }
  // Channel c's rows of `x` ([rgb][N][P]) from their processes to every process.
  void share_rows(std::vector<float>& x, int c) {
    mpi::share_rows(slices_, std::span(x).subspan(c * N_ * P_, N_ * P_), std::size_t(W_) * P_);
  }

  responses::Info info_;
  // The factors' rows are P_ floats, T_ rounded up to whole vectors of kLanes and padded with
  // zeros, so that the loops over a row have no remainder.
  static constexpr int kLanes = 8;
  int W_, Hh_, K_, rad_, T_, P_;
  std::size_t N_, KK_;
  const std::vector<std::int32_t>& labels_;
  cd::GramFn gram_;
  mpi::RowSlices slices_;
  std::vector<int> mine_;                      // this process's slices
  std::vector<int> local_row_;                 // per grid row: its place among this process's
  std::size_t Nl_ = 0;                         // points of this process's rows
  std::vector<float> data_;                    // [rgb][Nl][K*K]: R(i, d)
  std::vector<float> by_exit_;                 // [rgb][Nl][K*K]: R(o - d, d), 0 outside
  std::vector<float> by_offset_;               // [rgb][K*K][Nl]: R(i, d)
  std::vector<float> g_;                       // [C][rgb][K*K]
  std::vector<float> gram_w_, rhs_w_, err_w_;  // G^(2-alpha), G^(1-alpha), G^-alpha: as g_
  std::vector<float> point_w_;                 // 1 / ||R_i||^2, or 1
  std::vector<std::uint8_t> use_;              // measured and in a cluster
  std::vector<float> F_, Ht_, V_;              // [rgb][N][P], [rgb][N][P], [rgb][K*K][P]
  std::vector<double> err2_, ref2_;
  std::vector<Scratch> scratch_;
};

std::string megabytes(std::size_t bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f MB", double(bytes) / 1e6);
  return buf;
}

}  // namespace

bool KnmfOptions::IsValid(std::string* error) const {
  NmfOptions o;
  o.terms = terms;
  o.iterations = std::min(iterations, start_iterations);
  o.tolerance = tolerance;
  if (!o.IsValid(error)) return false;
  if (!std::isfinite(alpha) || alpha < 0 || alpha > 2) {
    *error = "alpha must be between 0 and 2, got " + std::to_string(alpha);
    return false;
  }
  return true;
}

std::size_t knmf_bytes(const responses::Info& info, int terms, int clusters) {
  const std::size_t n = std::size_t(info.width) * info.height, kk = info.window();
  return 4 * (3 * 2 * n * std::size_t(terms) + 3 * std::size_t(terms) * kk +
              std::size_t(clusters) * kk * 3);
}

int knmf_terms_for_bytes(const responses::Info& info, int clusters, std::size_t bytes) {
  const std::size_t n = std::size_t(info.width) * info.height;
  int t = 0;
  while (std::size_t(t + 1) <= n && knmf_bytes(info, t + 1, clusters) <= bytes) ++t;
  return t;
}

std::size_t knmf_memory_needed(const responses::Info& info, int terms, int threads) {
  const std::size_t n = std::size_t(info.width) * info.height, kk = info.window(), f = 4;
  std::size_t rows = 0;  // of the process with the most, so that every process decides alike
  const mpi::RowSlices slices(info.height);
  for (int q = 0; q < mpi::size(); ++q) {
    std::size_t mine = 0;
    for (int s = q; s < slices.count(); s += mpi::size()) mine += slices.end(s) - slices.begin(s);
    rows = std::max(rows, mine);
  }
  std::size_t bytes = 3 * 3 * rows * info.width * kk * f;  // its responses, in three orders
  bytes += 2 * kk * (std::size_t(terms) * terms + terms + 1) * sizeof(double);  // V's problems
  bytes += 3 * 2 * n * terms * f + 3 * kk * terms * f;                          // F, H, V
  bytes += n * (2 * sizeof(double) + 1) + n * sizeof(double);
  bytes += std::size_t(std::max(1, threads)) * std::max(kk, n) * (terms + 2) * f;
  return bytes;
}

KnmfResult factor_knmf(const responses::Reader& r, const NmfKernels& k, const KnmfOptions& opt,
                       const Progress& progress) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  if (std::string why; !opt.IsValid(&why)) throw Error(why, "fix the option");
  const responses::Info& info = r.info();
  const std::size_t budget = opt.memory_budget ? opt.memory_budget : default_memory_budget();
  const std::size_t need = knmf_memory_needed(info, opt.terms, omp_get_max_threads());
  if (need > budget)
    throw Error("knmf holds the responses in memory and needs " + megabytes(need) +
                    "; the budget is " + megabytes(budget),
                "raise --memory-mb, or use nmf, which streams");

  NmfOptions nopt;
  nopt.terms = opt.terms;
  nopt.iterations = opt.start_iterations;
  nopt.tolerance = opt.tolerance;
  nopt.seed = opt.seed;
  nopt.memory_budget = opt.memory_budget;
  nopt.scheme = NmfScheme::kCoordinate;
  NmfResult begin = factor_nmf(r, k, nopt, scaled(progress, 0.0, 0.3));

  KnmfResult res;
  res.start = begin.summary;
  NmfModelData& m = res.model;
  m = std::move(begin.model);
  Engine e(r, k, m, opt, scaled(progress, 0.3, 0.35));
  NmfSummary& s = res.summary;
  for (int c = 0; c < 3; ++c) s.initial_error[c] = e.measure(c);  // nmf's E when alpha = 1
  s.final_error = s.initial_error;
  // Extrapolation as Ang and Gillis (2019, "Accelerating nonnegative matrix factorization
  // algorithms using extrapolation", Neural Computation 31): after a sweep from X0 to X1, try
  // Y = X1 + beta (X1 - X0) and keep it when its error is below X0's (which X1's is too: a sweep
  // never raises it), else go back to X1. beta grows (x kGrow) while that works, up to a
  // ceiling that grows more slowly (x kGrowMost, at most 1); a failed try makes the ceiling that
  // beta and divides beta by kShrink. E never increases. An iteration evaluates the error once
  // when the try is kept, twice when not (N K^2 T each; a sweep costs 3 N K^2 T^2).
  constexpr float kGrow = 1.1f, kGrowMost = 1.05f, kShrink = 1.5f;
  struct Step {
    float beta = 0.5f, most = 1.0f;
  };
  std::array<Step, 3> step;
  Engine::Factors before, after;
  double iteration_seconds = 0, iteration_cpu = 0;
  for (int it = 1; it <= opt.iterations; ++it) {
    const auto t0 = Clock::now();
    const double cpu0 = cpu_seconds();
    std::array<double, 3> E{};
    for (int c = 0; c < 3; ++c) {
      if (!opt.extrapolate) {
        e.sweep(c);
        E[c] = e.measure(c);
        continue;
      }
      Step& x = step[c];
      e.save(c, before);
      e.sweep(c);
      e.save(c, after);
      e.extrapolate(c, before, x.beta);
      if (const double tried = e.measure(c); tried < s.final_error[c]) {
        E[c] = tried;
        ++res.extrapolated;
        x.most = std::min(1.0f, x.most * kGrowMost);
        x.beta = std::min(x.most, x.beta * kGrow);
      } else {
        e.restore(c, after);
        E[c] = e.measure(c);
        x.most = x.beta;
        x.beta /= kShrink;
      }
    }
    iteration_seconds += std::chrono::duration<double>(Clock::now() - t0).count();
    iteration_cpu += cpu_seconds() - cpu0;
    m.error_history.push_back(E);
    bool settled = true;
    for (int c = 0; c < 3; ++c)
      if (s.final_error[c] > 0 && (s.final_error[c] - E[c]) / s.final_error[c] >= opt.tolerance)
        settled = false;
    s.final_error = E;
    s.iterations = it;
    s.converged = settled;
    char msg[96];
    std::snprintf(msg, sizeof msg, "iteration %d/%d: error %.4g", it, opt.iterations,
                  E[0] + E[1] + E[2]);
    report(progress, 0.35 + 0.65 * double(it) / opt.iterations, msg);
    if (settled) break;
  }
  e.clear_stats();  // the per-point figures of the final factors
  for (int c = 0; c < 3; ++c) e.measure(c);
  e.collect();
  summarise_responses(info, e.used(), e.err2(), e.ref2(), s);
  e.store(m);
  s.memory_planned = need;
  s.seconds_per_iteration = s.iterations ? iteration_seconds / s.iterations : 0.0;
  s.cpu_seconds_per_iteration = s.iterations ? iteration_cpu / s.iterations : 0.0;
  s.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return res;
}

}  // namespace tl::factor
