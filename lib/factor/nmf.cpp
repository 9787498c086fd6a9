#include "factor/nmf.h"

#include <cblas.h>
#include <immintrin.h>
#include <omp.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <future>
#include <memory>

#include "factor/cd.h"
#include "mpi/comm.h"
#include "mpi/slices.h"
#include "util/denormals.h"
#include "util/error.h"
#include "util/load.h"
#include "util/rng.h"

// Why the weighted error never increases under the updates (after Lee & Seung 2000).
//
// Write V = Rd ./ G on the support S and give every pair outside S the weight 0. Then
//   E(F, H) = sum_{(i,o) in S} (Rd_io - (FH)_io G_io)^2 / G_io = sum_{io} G_io (V_io - (FH)_io)^2,
// a least-squares NMF with non-negative weights G. For fixed F, E separates over the columns
// h = H[:, o]: E_o(h) = sum_i w_i (v_i - (F h)_i)^2 with w_i = G_io, a convex quadratic with
// gradient -2 F^T (w .* v) + 2 F^T (w .* F h) and Hessian A = 2 F^T diag(w) F. For h^k > 0,
//   Q(h | h^k) = E_o(h^k) + grad E_o(h^k)^T (h - h^k) + (h - h^k)^T D (h - h^k),
//   D = diag((F^T diag(w) F h^k)_t / h^k_t),
// is an auxiliary function: Q(h^k | h^k) = E_o(h^k), and Q(h | h^k) >= E_o(h) because
// D - F^T diag(w) F is positive semi-definite (Lee & Seung's lemma: for a symmetric
// non-negative M and u > 0, diag((M u)_t / u_t) - M is PSD, since scaling it by u on both
// sides gives a diagonally dominant matrix with a non-negative diagonal). Its minimiser is
//   h_t = h^k_t (F^T (w .* v))_t / (F^T (w .* F h^k))_t = h^k_t (F^T Rd)_t / (F^T ((F H) .* G))_t,
// the update of H, and E_o(h^{k+1}) <= Q(h^{k+1} | h^k) <= Q(h^k | h^k) = E_o(h^k). The
// same argument over the rows of F (E separates over i for fixed H) gives the update of F.
// Regularising a denominator (max(den, tiny)) only shortens the step from h^k towards the
// minimiser of the convex Q, which cannot raise Q above Q(h^k | h^k) either, so E still does
// not increase; a zero entry stays zero, so non-negativity holds throughout. In float
// arithmetic the guarantee holds up to rounding (the unit tests check it to 1e-5 relative).

namespace tl::factor {
namespace {

constexpr float kTiny = 1e-30f;  // smallest denominator of an update
// Resident memory of the process beyond what the factorisation allocates: shared libraries,
// HDF5's chunk cache (4 rows of /responses), OpenBLAS's packing buffers.
constexpr std::size_t kBaseline = 32u << 20;
// Slices of block rows (mpi/slices.h): the sums for H and the error are formed per slice and
// added in slice order, the same additions for any number of processes.
constexpr int kSlices = 16;
// Messages of a slice's sums for H to the owner of the rows they reach (fold()): above the
// tags mpi/slices.h uses, one per pair of slices.
constexpr int kFoldTag = 16384;

std::string megabytes(std::size_t bytes) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f MB", double(bytes) / 1e6);
  return buf;
}

// Sizes of the problem and of its tiles.
struct Geometry {
  int W = 0, Hh = 0, K = 0, r = 0, T = 0, b = 0;
  int ntx = 0, nty = 0;  // tiles per row, block rows
  std::size_t N = 0, KK = 0;
  int max_ni = 0, max_no = 0;  // entry points and exit points of the largest tile
};

// The block rows' slices; slice s holds block rows [first_block(s), end_block(s)).
mpi::RowSlices block_slices(const Geometry& g) {
  return mpi::RowSlices(g.Hh, kSlices, g.b);
}
int first_block(const mpi::RowSlices& sl, const Geometry& g, int s) {
  return sl.begin(s) / g.b;
}
int end_block(const mpi::RowSlices& sl, const Geometry& g, int s) {
  return (sl.end(s) + g.b - 1) / g.b;
}
// Exit rows [lo, hi) that the tiles of slice s reach: its own rows and r on either side.
int reach_lo(const mpi::RowSlices& sl, const Geometry& g, int s) {
  return std::max(0, sl.begin(s) - g.r);
}
int reach_hi(const mpi::RowSlices& sl, const Geometry& g, int s) {
  return std::min(g.Hh, sl.end(s) + g.r);
}
// This process's block rows, in order.
std::vector<int> blocks_mine(const mpi::RowSlices& sl, const Geometry& g) {
  std::vector<int> out;
  for (const int s : sl.mine())
    for (int b = first_block(sl, g, s); b < end_block(sl, g, s); ++b) out.push_back(b);
  return out;
}

Geometry geometry(const responses::Info& info, const NmfOptions& opt) {
  Geometry g;
  g.W = info.width;
  g.Hh = info.height;
  g.K = info.kernel_size;
  g.r = g.K / 2;
  g.T = opt.terms;
  g.b = std::max(1, opt.tile);
  g.ntx = (g.W + g.b - 1) / g.b;
  g.nty = (g.Hh + g.b - 1) / g.b;
  g.N = std::size_t(g.W) * g.Hh;
  g.KK = std::size_t(g.K) * g.K;
  g.max_ni = std::min(g.b, g.W) * std::min(g.b, g.Hh);
  g.max_no = std::min(g.b + 2 * g.r, g.W) * std::min(g.b + 2 * g.r, g.Hh);
  return g;
}

// Entry points [ty, ty + by) x [tx, tx + bx) and the exit region [oy0, oy0 + oh) x
// [ox0, ox0 + ow) their windows reach, clipped to the grid (which is the support's limit).
struct Tile {
  int ty, tx, by, bx, oy0, ox0, oh, ow;
  int ni() const { return by * bx; }
  int no() const { return oh * ow; }
};

Tile tile_at(const Geometry& g, int iy, int ix) {
  Tile t;
  t.ty = iy * g.b;
  t.tx = ix * g.b;
  t.by = std::min(g.b, g.Hh - t.ty);
  t.bx = std::min(g.b, g.W - t.tx);
  t.oy0 = std::max(0, t.ty - g.r);
  t.oh = std::min(g.Hh, t.ty + t.by + g.r) - t.oy0;
  t.ox0 = std::max(0, t.tx - g.r);
  t.ow = std::min(g.W, t.tx + t.bx + g.r) - t.ox0;
  return t;
}

// [point][K*K][rgb] as stored -> [point][rgb][K*K], so a window row of one channel is
// contiguous for the band loops. `parallel` is false on the read-ahead thread: an OpenMP
// region opened there would start a thread team of its own for every block.
void to_planar(const float* in, std::size_t points, std::size_t kk, float* out, bool parallel) {
#pragma omp parallel for schedule(static) if (parallel)
  for (std::ptrdiff_t p = 0; p < std::ptrdiff_t(points); ++p) {
    const float* src = in + p * kk * 3;
    float* r = out + p * 3 * kk;
    float* g = r + kk;
    float* b = g + kk;
#pragma omp simd
    for (std::size_t k = 0; k < kk; ++k) {
      r[k] = src[3 * k];
      g[k] = src[3 * k + 1];
      b[k] = src[3 * k + 2];
    }
  }
}

// Where the tiles get the responses of a block row (grid rows [b * tile, + tile)), in the
// planar layout. Passes visit this process's blocks (blocks_mine) in order.
class Source {
 public:
  virtual ~Source() = default;
  virtual void begin_pass() = 0;
  // Valid until the next call.
  virtual const float* block(int b) = 0;
};

class MemorySource final : public Source {
 public:
  // Holds the rows of `blocks` alone.
  MemorySource(const responses::Reader& r, const Geometry& g, const std::vector<int>& blocks,
               const Progress& progress)
      : at_(g.nty, 0) {
    const std::size_t row_floats = std::size_t(g.W) * 3 * g.KK;
    int rows = 0;
    for (const int b : blocks) {
      at_[b] = std::size_t(rows) * row_floats;
      rows += std::min(g.b, g.Hh - b * g.b);
    }
    data_.reset(new float[std::max(rows, 1) * row_floats]);  // no zero fill: all is read in
    std::vector<float> row(row_floats);
    int done = 0;
    for (const int b : blocks)
      for (int y = b * g.b; y < std::min(g.Hh, (b + 1) * g.b); ++y) {
        r.read_rows(y, 1, row);
        to_planar(row.data(), g.W, g.KK, data_.get() + at_[b] + (y - b * g.b) * row_floats, true);
        report(progress, double(++done) / rows, "loading responses");
      }
  }
  void begin_pass() override {}
  const float* block(int b) override { return data_.get() + at_[b]; }

 private:
  std::vector<std::size_t> at_;  // where block b begins in data_
  std::unique_ptr<float[]> data_;
};

// Reads each block from the file when it is needed; with `prefetch`, the next block is read
// on a helper thread while the tiles of this one are computed. Only that thread calls HDF5
// during a pass, so a library built without thread safety is fine.
class StreamSource final : public Source {
 public:
  StreamSource(const responses::Reader& r, const Geometry& g, std::vector<int> blocks,
               bool prefetch)
      : r_(r),
        g_(g),
        blocks_(std::move(blocks)),
        prefetch_(prefetch),
        row_(std::size_t(g.W) * g.KK * 3) {
    const std::size_t floats = std::size_t(g.b) * g.W * 3 * g.KK;
    for (int s = 0; s < (prefetch ? 2 : 1); ++s) slots_[s].resize(floats);
  }
  ~StreamSource() override {
    if (pending_.valid()) pending_.wait();
  }
  void begin_pass() override {
    if (pending_.valid()) pending_.wait();  // a pass that was abandoned by an error
    pending_ = {};
    next_ = 0;
    if (prefetch_ && !blocks_.empty()) start(0);
  }
  const float* block(int b) override {
    const std::size_t at = next_++;
    if (at >= blocks_.size() || blocks_[at] != b) throw Error("internal: blocks out of order");
    if (!prefetch_) {
      load(b, slots_[0].data(), true);
      return slots_[0].data();
    }
    pending_.get();  // rethrows what the read threw (bad data)
    if (at + 1 < blocks_.size()) start(at + 1);
    return slots_[at % 2].data();
  }

 private:
  // Reads the block at position `at` of the list.
  void start(std::size_t at) {
    pending_ = std::async(std::launch::async,
                          [this, at] { load(blocks_[at], slots_[at % 2].data(), false); });
  }
  void load(int b, float* out, bool parallel) {
    const int y0 = b * g_.b, n = std::min(g_.b, g_.Hh - y0);
    for (int y = y0; y < y0 + n; ++y) {
      r_.read_rows(y, 1, row_);
      to_planar(row_.data(), g_.W, g_.KK, out + std::size_t(y - y0) * g_.W * 3 * g_.KK, parallel);
    }
  }

  const responses::Reader& r_;
  Geometry g_;
  std::vector<int> blocks_;
  std::size_t next_ = 0;  // position in blocks_ of the next block a pass asks for
  bool prefetch_;
  std::vector<float> row_;
  std::vector<float> slots_[2];
  std::future<void> pending_;  // declared last: waited for before the buffers go
};

// One point's window inside the dense rows of a tile (see Engine::band).
struct Window {
  float* r;            // R, first exit row of the window, at column lo
  float* q;            // Q (holding P), first exit row of the window, at column 0
  const float* resp;   // the response's first window row, at the kernel column of lo
  const float* inv;    // 1/g, same place
  const float* g;      // zero-padded g row of the first window row, aligned to column 0
  int rows, ow, n;     // window rows, exit-row width, window columns (from lo)
  int lo;              // first window column of the exit rows
  std::size_t k, pad;  // floats between window rows of resp/inv and of the padded g rows
};

struct BandSums {
  double weighted = 0, squared = 0, norm = 0;  // sum (R - Q)^2 / G, (R - Q)^2, R^2
};

// Per exit row of the window: Q = P .* g over the whole row (the padding zeroes what lies
// outside the window); with Copy, R = the responses inside it; with Sums, the error sums
// (from the responses, or from R when it holds them already).
template <bool Copy, bool Sums>
BandSums window_generic(const Window& w) {
  BandSums s;
  for (int row = 0; row < w.rows; ++row) {
    float* q = w.q + std::size_t(row) * w.ow;
    const float* g = w.g + std::size_t(row) * w.pad;
#pragma omp simd
    for (int j = 0; j < w.ow; ++j) q[j] *= g[j];
    float* rv = w.r + std::size_t(row) * w.ow;
    const float* qv = q + w.lo;
    const float* rs = Copy ? w.resp + std::size_t(row) * w.k : rv;
    const float* inv = w.inv + std::size_t(row) * w.k;
    if constexpr (Copy)
      for (int j = 0; j < w.n; ++j) rv[j] = rs[j];
    if constexpr (Sums) {
      float e = 0, s2 = 0, n2 = 0;
#pragma omp simd reduction(+ : e, s2, n2)
      for (int j = 0; j < w.n; ++j) {
        const float v = rs[j];
        const float d = v - qv[j];
        s2 += d * d;
        e += d * d * inv[j];
        n2 += v * v;
      }
      s.weighted += e;
      s.squared += s2;
      s.norm += n2;
    }
  }
  return s;
}

struct Sums8 {
  __m256 e, s2, n2;
};

__attribute__((target("avx2,fma"))) inline void accumulate8(Sums8& s, __m256 v, __m256 q,
                                                            __m256 inv) {
  const __m256 d = _mm256_sub_ps(v, q);
  const __m256 dd = _mm256_mul_ps(d, d);
  s.s2 = _mm256_add_ps(s.s2, dd);
  s.e = _mm256_fmadd_ps(dd, inv, s.e);
  s.n2 = _mm256_fmadd_ps(v, v, s.n2);
}

__attribute__((target("avx2,fma"))) inline double total8(__m256 v) {
  alignas(32) float lanes[8];
  _mm256_store_ps(lanes, v);
  double t = 0;
  for (float l : lanes) t += l;
  return t;
}

// The same with AVX2: window rows are K = 2r + 1 long, so masked tails instead of scalar
// remainders, and the sums stay in registers across the rows of the window.
template <bool Copy, bool Sums>
__attribute__((target("avx2,fma"))) BandSums window_avx2(const Window& w) {
  alignas(32) static constexpr std::int32_t kLanes[16] = {-1, -1, -1, -1, -1, -1, -1, -1,
                                                          0,  0,  0,  0,  0,  0,  0,  0};
  const __m256i qmask =
      _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLanes + 8 - (w.ow % 8)));
  const __m256i nmask =
      _mm256_loadu_si256(reinterpret_cast<const __m256i*>(kLanes + 8 - (w.n % 8)));
  const int qfull = w.ow - w.ow % 8, nfull = w.n - w.n % 8;
  Sums8 s{_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps()};
  for (int row = 0; row < w.rows; ++row) {
    float* q = w.q + std::size_t(row) * w.ow;
    const float* g = w.g + std::size_t(row) * w.pad;
    int j = 0;
    for (; j < qfull; j += 8)
      _mm256_storeu_ps(q + j, _mm256_mul_ps(_mm256_loadu_ps(q + j), _mm256_loadu_ps(g + j)));
    if (j < w.ow)
      _mm256_maskstore_ps(
          q + j, qmask,
          _mm256_mul_ps(_mm256_maskload_ps(q + j, qmask), _mm256_maskload_ps(g + j, qmask)));
    float* rv = w.r + std::size_t(row) * w.ow;
    const float* qv = q + w.lo;
    const float* rs = Copy ? w.resp + std::size_t(row) * w.k : rv;
    const float* inv = w.inv + std::size_t(row) * w.k;
    for (j = 0; j < nfull; j += 8) {
      const __m256 v = _mm256_loadu_ps(rs + j);
      if constexpr (Copy) _mm256_storeu_ps(rv + j, v);
      if constexpr (Sums) accumulate8(s, v, _mm256_loadu_ps(qv + j), _mm256_loadu_ps(inv + j));
    }
    if (j < w.n) {
      const __m256 v = _mm256_maskload_ps(rs + j, nmask);
      if constexpr (Copy) _mm256_maskstore_ps(rv + j, nmask, v);
      // Masked-off lanes load as 0 (v and q), so they add nothing.
      if constexpr (Sums)
        accumulate8(s, v, _mm256_maskload_ps(qv + j, nmask), _mm256_maskload_ps(inv + j, nmask));
    }
  }
  if constexpr (!Sums) return {};
  return {total8(s.e), total8(s.s2), total8(s.n2)};
}

using WindowFn = BandSums (*)(const Window&);
// The three uses: the first pass (copy and sums), the F update (copy), the measurement after
// it (sums, R in place).
struct WindowKernels {
  WindowFn copy_and_sums, copy, sums;
};

bool portable_only = false;  // detail::use_portable_kernels
WindowKernels window_kernels() {
  if (!portable_only && __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma"))
    return {window_avx2<true, true>, window_avx2<true, false>, window_avx2<false, true>};
  return {window_generic<true, true>, window_generic<true, false>, window_generic<false, true>};
}

// Per-thread scratch of one tile and channel.
struct Workspace {
  std::vector<float> fi;    // F_I: ni x T
  std::vector<float> ho;    // H_O: T x no
  std::vector<float> band;  // [R | Q]: ni x 2 no
  std::vector<float> nf;    // [R H^T ; Q H^T]: 2 ni x T
  // Coordinate descent: H_O transposed (no x T), one point's window as factor rows and
  // weights, its Gram matrix (T x T).
  std::vector<float> hot;
  std::vector<const float*> rows;
  std::vector<float> weights;
  std::vector<float> gram;
  std::vector<float> column;  // one column of H and its b_o
  // The layout the R rows were last cleared for: tile shape, window offsets, stride. Tiles of
  // the same layout put their windows in the same places, so the zeros around them stay.
  std::array<int, 7> cleared{};
};

// Clears the R rows of `w.band` (row i at i * ld, `no` floats) unless they are laid out for
// a tile like `t` already.
void clear_r(Workspace& w, const Tile& t, int ld) {
  const std::array<int, 7> layout{t.by, t.bx, t.oh, t.ow, t.ty - t.oy0, t.tx - t.ox0, ld};
  if (w.cleared == layout) return;
  for (int i = 0; i < t.ni(); ++i) std::fill_n(w.band.data() + std::size_t(i) * ld, t.no(), 0.0f);
  w.cleared = layout;
}

// The factorisation's state and its two half-steps.
//
// Under MPI (mpi/slices.h) each process computes the tiles of its slices of block rows, and
// with them updates its rows of F; the sums for H that a slice's tiles make reach r rows past
// it, so each slice sums its own from zero (acc_) and the owner of a row adds every slice's
// share of it in slice order (fold()), then updates H on its rows. Every process holds the
// whole of H, shared after each H half-step (the tiles of a block row read H r rows beyond it),
// and of F, shared after each pass with coordinate descent (whose H half reads F r rows beyond
// its columns) and at the end with the multiplicative updates (whose passes read only their
// own rows of F).
// Alone, the process does the same additions, so the model's bytes do not depend on the
// number of processes.
class Engine {
 public:
  Engine(const Geometry& g, const NmfKernels& k, const std::vector<std::uint8_t>& valid,
         Source& src, std::uint64_t seed, int threads, NmfScheme scheme)
      : g_(g),
        slices_(block_slices(g)),
        mine_(slices_.mine()),
        labels_(k.labels),
        src_(src),
        window_(window_kernels()),
        cd_buffers_(scheme == NmfScheme::kCoordinate) {
    use_.resize(g.N);
    for (std::size_t p = 0; p < g.N; ++p) use_[p] = valid[p] && labels_[p] >= 0;
    // 1/g per window entry, and g row by row with `pad_` zeros on both sides, so that one
    // multiplication over a whole row of the exit region masks out what is outside a window.
    pad_ = std::min(g.b + 2 * g.r, g.W);  // the widest exit region
    pad_len_ = std::size_t(g.K) + 2 * pad_;
    inv_.resize(std::size_t(k.count) * 3 * g.KK);
    padded_.assign(std::size_t(k.count) * 3 * g.K * pad_len_, 0.0f);
    for (int l = 0; l < k.count; ++l)
      for (int c = 0; c < 3; ++c)
        for (std::size_t j = 0; j < g.KK; ++j) {
          const float v = k.kernels[(std::size_t(l) * g.KK + j) * 3 + c];
          inv_[(std::size_t(l) * 3 + c) * g.KK + j] = 1.0f / v;
          padded_[((std::size_t(l) * 3 + c) * g.K + j / g.K) * pad_len_ + pad_ + j % g.K] = v;
        }
    if (cd_buffers_) g_plain_ = planar_kernels(k, g.KK);
    const std::size_t nt = g.N * g.T;
    F_.resize(3 * nt);
    H_.resize(3 * nt);
    num_.resize(3 * nt);
    den_.resize(3 * nt);
    // (F H) starts near 1, the scale of Rd / G; entries are never exactly 0 (they would stay).
    const float scale = 2.0f / std::sqrt(float(g.T));
    for (int c = 0; c < 3; ++c) {
      Rng rf(seed, 2 * c), rh(seed, 2 * c + 1);
      for (std::size_t p = 0; p < g.N; ++p)
        for (int t = 0; t < g.T; ++t) {
          const float v = scale * float(0.001 + 0.999 * rf.uniform());
          F_[c * nt + p * g.T + t] = use_[p] ? v : 0.0f;
        }
      for (std::size_t j = 0; j < nt; ++j)
        H_[c * nt + j] = scale * float(0.001 + 0.999 * rh.uniform());
    }
    err2_.resize(g.N);
    ref2_.resize(g.N);
    part_.resize(std::size_t(g.ntx) * 3 * g.T * 2 * g.max_no);
    for (const int s : mine_)
      acc_.emplace_back(std::size_t(reach_hi(slices_, g, s) - reach_lo(slices_, g, s)) * g.W * 2 *
                        3 * g.T);
    tile_err_.resize(std::size_t(g.ntx) * 3);
    ws_.resize(threads);
    for (auto& w : ws_) {
      w.fi.resize(std::size_t(g.max_ni) * g.T);
      w.ho.resize(std::size_t(g.T) * g.max_no);
      w.band.resize(std::size_t(2) * g.max_ni * g.max_no);
      w.nf.resize(std::size_t(2) * g.max_ni * g.T);
      if (cd_buffers_) {
        w.hot.resize(std::size_t(g.max_no) * g.T);
        w.rows.resize(g.KK);
        w.weights.resize(g.KK);
        w.gram.resize(std::size_t(g.T) * g.T);
        w.column.resize(2 * std::size_t(g.T));
      }
    }
  }

  // One pass over the responses. With `update_f`, first
  //   F <- F .* (Rd H^T) ./ (((F H) .* G) H^T)
  // (a tile's rows of F are read by no other tile, so they are updated in place); then, with
  // the F and H that result, measures E per channel (returned) and each point's squared error
  // and norm (err2, ref2), and with `accumulate` gathers F^T Rd and F^T ((F H) .* G) for
  // update_h(). The F update of one iteration and the sums of the next share the pass, so
  // the responses are read (or streamed) once per iteration, and copied into a tile's dense
  // rows once for both.
  std::array<double, 3> pass(bool update_f, bool accumulate) {
    if (accumulate)
      for (auto& a : acc_) std::ranges::fill(a, 0.0f);
    std::ranges::fill(err2_, 0.0);
    std::ranges::fill(ref2_, 0.0);
    std::vector<double> slice_err(std::size_t(slices_.count()) * 3, 0.0);  // [slice][rgb]
    src_.begin_pass();
    for (std::size_t m = 0; m < mine_.size(); ++m) {
      const int s = mine_[m];
      for (int by = first_block(slices_, g_, s); by < end_block(slices_, g_, s); ++by) {
        pass_block(by, update_f, accumulate);
        for (int bx = 0; bx < g_.ntx; ++bx)
          for (int c = 0; c < 3; ++c) slice_err[std::size_t(s) * 3 + c] += tile_err_[bx * 3 + c];
        if (accumulate) reduce(by, m);
      }
    }
    mpi::share(slices_, slice_err, 3);
    std::array<double, 3> E{};
    for (int s = 0; s < slices_.count(); ++s)
      for (int c = 0; c < 3; ++c) E[c] += slice_err[std::size_t(s) * 3 + c];
    if (accumulate) fold();
    if (update_f && cd_buffers_) share_f();  // coordinate descent's H half reads F around it
    return E;
  }

  // Every process holds the whole F and H, the root the per-point figures too.
  void collect() {
    if (mpi::size() == 1) return;
    if (!cd_buffers_) share_f();  // coordinate descent shared it after the last pass
    mpi::gather_rows(slices_, err2_, g_.W);
    mpi::gather_rows(slices_, ref2_, g_.W);
  }

 private:
  // The tiles of block row `by`: pass()'s work for them, in tile_err_ and part_.
  void pass_block(int by, bool update_f, bool accumulate) {
    const float* R = src_.block(by);
#pragma omp parallel for schedule(static)
    for (int bx = 0; bx < g_.ntx; ++bx) {
      const DenormalsAsZero daz;  // util/denormals.h: every thread alike
      Workspace& w = ws_[omp_get_thread_num()];
      const Tile t = tile_at(g_, by, bx);
      const int no = t.no();
      clear_r(w, t, 2 * no);  // the Q half is overwritten by sgemm
      for (int c = 0; c < 3; ++c) {
        gather(t, c, w);
        if (update_f) {
          if (!cd_) product(t, w);  // coordinate descent uses R only
          band(t, c, R, w, kCopy);
          if (cd_)
            solve_rows(t, c, w);
          else
            update_rows(t, c, w);
        }
        product(t, w);
        tile_err_[bx * 3 + c] = band(t, c, R, w, update_f ? kSums : kCopyAndSums);
        if (accumulate)
          // [F_I^T R | F_I^T Q]: this tile's share of both sums for H, kept apart so that
          // the shares are added in tile order below, whatever thread made them.
          cblas_sgemm(CblasRowMajor, CblasTrans, CblasNoTrans, g_.T, 2 * no, t.ni(), 1.0f,
                      w.fi.data(), g_.T, w.band.data(), 2 * no, 0.0f, partial(bx, c), 2 * no);
      }
    }
  }

 public:
  // Coordinate descent (true) or multiplicative updates for the next iterations; always
  // multiplicative unless the scheme is coordinate descent.
  void set_cd(bool on) {
    cd_ = on && cd_buffers_;
  }
  // H <- H .* (F^T Rd) ./ (F^T ((F H) .* G)) from the last pass(.., true), or with coordinate
  // descent each column of H minimised over (solve_columns).
  // Each process updates the columns of its rows; then all of H is shared.
  void update_h() {
    if (cd_) {
      solve_columns();
    } else {
      for (const int s : mine_) {
        const std::size_t first = std::size_t(slices_.begin(s)) * g_.W,
                          len = std::size_t(slices_.end(s) - slices_.begin(s)) * g_.W;
#pragma omp parallel
        {
          const DenormalsAsZero daz;
#pragma omp for schedule(static)
          for (std::ptrdiff_t q = 0; q < std::ptrdiff_t(3 * g_.T * len); ++q) {
            const std::size_t j = std::size_t(q) / len * g_.N + first + std::size_t(q) % len;
            H_[j] *= num_[j] / std::max(den_[j], kTiny);
          }
        }
      }
    }
    mpi::share_rows(slices_, H_, g_.W, 3 * g_.T, g_.N);
  }

  std::vector<float>& F() {
    return F_;
  }
  std::vector<float>& H() {
    return H_;
  }
  const std::vector<std::uint8_t>& used() const {
    return use_;
  }
  // From the last pass(): per point, sum over the support and channels of (R - R~)^2, R^2.
  const std::vector<double>& err2() const {
    return err2_;
  }
  const std::vector<double>& ref2() const {
    return ref2_;
  }

 private:
  // P = F_I H_O, dense, into the Q half of [R | Q].
  void product(const Tile& t, Workspace& w) const {
    const int no = t.no();
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, t.ni(), no, g_.T, 1.0f, w.fi.data(),
                g_.T, w.ho.data(), no, 0.0f, w.band.data() + no, 2 * no);
  }

  // The F update of the tile's rows from [R | Q] (channel c), then F_I again from them.
  void update_rows(const Tile& t, int c, Workspace& w) {
    const int ni = t.ni(), no = t.no();
    const float* B = w.band.data();
    // R H_O^T and Q H_O^T: numerators and denominators.
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, ni, g_.T, no, 1.0f, B, 2 * no, w.ho.data(),
                no, 0.0f, w.nf.data(), g_.T);
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, ni, g_.T, no, 1.0f, B + no, 2 * no,
                w.ho.data(), no, 0.0f, w.nf.data() + std::size_t(ni) * g_.T, g_.T);
    const std::size_t nt = g_.N * g_.T;
    for (int jy = 0; jy < t.by; ++jy)
      for (int jx = 0; jx < t.bx; ++jx) {
        const int i = jy * t.bx + jx;
        float* f = F_.data() + c * nt + (std::size_t(t.ty + jy) * g_.W + t.tx + jx) * g_.T;
        const float* num = w.nf.data() + std::size_t(i) * g_.T;
        const float* den = w.nf.data() + std::size_t(ni + i) * g_.T;
        float* fi = w.fi.data() + std::size_t(i) * g_.T;
        for (int k = 0; k < g_.T; ++k) fi[k] = f[k] *= num[k] / std::max(den[k], kTiny);
      }
  }

  // Coordinate descent's F half for the tile's rows. With H fixed, E separates over the rows
  // of F: row i minimises f^T A_i f - 2 f^T b_i over f >= 0, with
  //   A_i = sum_o G_io h_o h_o^T   (o over the window of i),   b_i = sum_o Rd_io h_o = (R H^T)_i.
  // b_i comes from the responses (one sgemm per tile); A_i from H and the kernel alone.
  void solve_rows(const Tile& t, int c, Workspace& w) {
    const int ni = t.ni(), no = t.no(), T = g_.T, K = g_.K, r = g_.r;
    cblas_sgemm(CblasRowMajor, CblasNoTrans, CblasTrans, ni, T, no, 1.0f, w.band.data(), 2 * no,
                w.ho.data(), no, 0.0f, w.nf.data(), T);
    for (int o = 0; o < no; ++o)
      for (int k = 0; k < T; ++k) w.hot[std::size_t(o) * T + k] = w.ho[std::size_t(k) * no + o];
    const std::size_t nt = g_.N * T;
    for (int jy = 0; jy < t.by; ++jy)
      for (int jx = 0; jx < t.bx; ++jx) {
        const int i = jy * t.bx + jx, y = t.ty + jy, x = t.tx + jx;
        const std::size_t p = std::size_t(y) * g_.W + x;
        float* f = F_.data() + c * nt + p * T;
        float* fi = w.fi.data() + std::size_t(i) * T;
        if (!use_[p]) continue;  // F stays 0
        const int wy0 = std::max(0, y - r - t.oy0), wy1 = std::min(t.oh, y + r + 1 - t.oy0);
        const int shift = t.ox0 - x + r;
        const int lo = std::max(0, -shift), hi = std::min(t.ow, K - shift);
        const float* gk = g_plain_.data() + (std::size_t(labels_[p]) * 3 + c) * g_.KK;
        int m = 0;  // window entries inside the grid
        for (int row = wy0; row < wy1; ++row) {
          const float* s = gk + std::size_t(t.oy0 + row - y + r) * K + shift;
          for (int ox = lo; ox < hi; ++ox, ++m) {
            w.rows[m] = w.hot.data() + (std::size_t(row) * t.ow + ox) * T;
            w.weights[m] = s[ox];
          }
        }
        gram_(w.rows.data(), w.weights.data(), m, T, w.gram.data());
        cd::nnls(w.gram.data(), w.nf.data() + std::size_t(i) * T, f, T);
        std::copy_n(f, T, fi);
      }
  }

  // Coordinate descent's H half: with F fixed, column o of H minimises h^T A_o h - 2 h^T b_o,
  //   A_o = sum_i G_io f_i f_i^T   (i over the points whose window holds o),  b_o = (F^T Rd)_o,
  // b_o from the last pass, A_o from F and the kernels alone.
  // Columns are independent, so the result does not depend on the thread count.
  void solve_columns() {
    const int T = g_.T, K = g_.K, r = g_.r, W = g_.W;
    const std::size_t nt = g_.N * T;
#pragma omp parallel
    {
      const DenormalsAsZero daz;
      Workspace& w = ws_[omp_get_thread_num()];
      float* col = w.column.data();
      float* rhs = col + g_.T;
      for (int c = 0; c < 3; ++c)
        for (const int s : mine_) {
#pragma omp for schedule(dynamic, 64)
          for (std::ptrdiff_t o = std::ptrdiff_t(slices_.begin(s)) * W;
               o < std::ptrdiff_t(slices_.end(s)) * W; ++o) {
            const int oy = int(o / W), ox = int(o % W);
            int m = 0;
            for (int dy = -r; dy <= r; ++dy) {
              const int iy = oy - dy;
              if (iy < 0 || iy >= g_.Hh) continue;
              for (int dx = -r; dx <= r; ++dx) {
                const int ix = ox - dx;
                if (ix < 0 || ix >= W) continue;
                const std::size_t i = std::size_t(iy) * W + ix;
                if (!use_[i]) continue;
                w.weights[m] = g_plain_[(std::size_t(labels_[i]) * 3 + c) * g_.KK +
                                        std::size_t(dy + r) * K + (dx + r)];
                w.rows[m] = F_.data() + c * nt + i * T;
                ++m;
              }
            }
            if (m == 0) continue;  // no measured point reaches o: nothing constrains H there
            gram_(w.rows.data(), w.weights.data(), m, T, w.gram.data());
            for (int k = 0; k < T; ++k) {
              col[k] = H_[c * nt + std::size_t(k) * g_.N + o];
              rhs[k] = num_[c * nt + std::size_t(k) * g_.N + o];
            }
            cd::nnls(w.gram.data(), rhs, col, T);
            for (int k = 0; k < T; ++k) H_[c * nt + std::size_t(k) * g_.N + o] = col[k];
          }
        }
    }
  }

  float* partial(int bx, int c) {
    return part_.data() + (std::size_t(bx) * 3 + c) * g_.T * 2 * g_.max_no;
  }

  void gather(const Tile& t, int c, Workspace& w) const {
    const std::size_t nt = g_.N * g_.T;
    const float* F = F_.data() + c * nt;
    const float* H = H_.data() + c * nt;
    for (int jy = 0; jy < t.by; ++jy)
      std::memcpy(w.fi.data() + std::size_t(jy) * t.bx * g_.T,
                  F + (std::size_t(t.ty + jy) * g_.W + t.tx) * g_.T, sizeof(float) * t.bx * g_.T);
    const int no = t.no();
    for (int k = 0; k < g_.T; ++k)
      for (int oy = 0; oy < t.oh; ++oy)
        std::memcpy(w.ho.data() + std::size_t(k) * no + std::size_t(oy) * t.ow,
                    H + std::size_t(k) * g_.N + std::size_t(t.oy0 + oy) * g_.W + t.ox0,
                    sizeof(float) * t.ow);
  }

  // Turns the dense P = F_I H_O in the Q half of [R | Q] into Q = P .* G on each point's
  // window and 0 elsewhere, and writes the responses into the R half's windows. The R rows must be
  // zero outside the windows (clear_r): windows sit in the same places for every channel and every
  // tile of the same layout. Returns this tile's share of E for channel c; with `stats`, adds each
  // point's squared error and squared norm.
  enum BandMode { kCopy, kSums, kCopyAndSums };
  double band(const Tile& t, int c, const float* R, Workspace& ws, BandMode mode) {
    const bool stats = mode != kCopy;
    const int K = g_.K, r = g_.r, ow = t.ow, no = t.no();
    const std::size_t ld = 2 * std::size_t(no);
    float* Rb = ws.band.data();
    float* Qb = Rb + no;
    double E = 0;
    for (int jy = 0; jy < t.by; ++jy)
      for (int jx = 0; jx < t.bx; ++jx) {
        const int i = jy * t.bx + jx, y = t.ty + jy, x = t.tx + jx;
        const std::size_t p = std::size_t(y) * g_.W + x;
        float* rrow = Rb + std::size_t(i) * ld;
        float* qrow = Qb + std::size_t(i) * ld;
        if (!use_[p]) {
          std::fill(rrow, rrow + no, 0.0f);  // a window's worth of the tile before may be here
          std::fill(qrow, qrow + no, 0.0f);
          continue;
        }
        // Exit rows [wy0, wy1) of the region are in the window; column ox is kernel column
        // ox + shift, inside the kernel for ox in [lo, hi).
        const int wy0 = std::max(0, y - r - t.oy0), wy1 = std::min(t.oh, y + r + 1 - t.oy0);
        const int shift = t.ox0 - x + r;
        const int lo = std::max(0, -shift), hi = std::min(ow, K - shift);
        std::fill(qrow, qrow + std::size_t(wy0) * ow, 0.0f);
        std::fill(qrow + std::size_t(wy1) * ow, qrow + no, 0.0f);
        const float* resp = R + ((std::size_t(jy) * g_.W + x) * 3 + c) * g_.KK;
        if (mode != kSums)  // the next point's responses come from memory while this one works
          for (std::size_t k = 0; k < g_.KK; k += 16) __builtin_prefetch(resp + 3 * g_.KK + k);
        const std::size_t kc = (std::size_t(labels_[p]) * 3 + c) * g_.KK;
        Window win;
        win.r = rrow + std::size_t(wy0) * ow + lo;
        win.q = qrow + std::size_t(wy0) * ow;
        const int ky0 = t.oy0 + wy0 - y + r;
        win.resp = resp + std::size_t(ky0) * K + lo + shift;
        win.inv = inv_.data() + kc + std::size_t(ky0) * K + lo + shift;
        win.g = padded_.data() + ((std::size_t(labels_[p]) * 3 + c) * K + ky0) * pad_len_ + pad_ +
                shift;
        win.rows = wy1 - wy0;
        win.ow = ow;
        win.n = hi - lo;
        win.lo = lo;
        win.k = K;
        win.pad = pad_len_;
        const BandSums sums = (mode == kCopy   ? window_.copy
                               : mode == kSums ? window_.sums
                                               : window_.copy_and_sums)(win);
        E += sums.weighted;
        if (stats) {
          err2_[p] += sums.squared;
          ref2_[p] += sums.norm;
        }
      }
    return E;
  }

  // Adds the block row's tile shares into its slice's sums of F^T R and F^T Q (acc_[m], over
  // the slice's reach), tile by tile in order.
  void reduce(int by, std::size_t m) {
    const int s = mine_[m], lo = reach_lo(slices_, g_, s);
    const std::size_t plane = std::size_t(reach_hi(slices_, g_, s) - lo) * g_.W;
#pragma omp parallel for schedule(static)
    for (int ct = 0; ct < 3 * g_.T; ++ct) {
      const DenormalsAsZero daz;
      const int c = ct / g_.T, k = ct % g_.T;
      float* num = acc_[m].data() + std::size_t(ct) * plane;
      float* den = acc_[m].data() + std::size_t(3 * g_.T + ct) * plane;
      for (int bx = 0; bx < g_.ntx; ++bx) {
        const Tile t = tile_at(g_, by, bx);
        const int no = t.no();
        const float* src = partial(bx, c) + std::size_t(k) * 2 * no;
        for (int oy = 0; oy < t.oh; ++oy) {
          const std::size_t o = std::size_t(t.oy0 + oy - lo) * g_.W + t.ox0;
          const float* __restrict s = src + std::size_t(oy) * t.ow;
          float* __restrict nu = num + o;
          float* __restrict de = den + o;
#pragma omp simd
          for (int ox = 0; ox < t.ow; ++ox) {
            nu[ox] += s[ox];
            de[ox] += s[no + ox];
          }
        }
      }
    }
  }

  // F^T R and F^T Q on this process's rows: every slice's share of each row (acc_), added in
  // slice order. A share held by another process comes as one message of the rows it reaches
  // in all 2 x 3T planes; this process's shares go out first, so nothing waits in a circle.
  void fold() {
    const int me = mpi::rank(), n = slices_.count(), planes = 2 * 3 * g_.T;
    const std::size_t W = g_.W;
    auto overlap = [&](int from, int to) {  // rows of slice `to` that slice `from` reaches
      return std::pair(std::max(slices_.begin(to), reach_lo(slices_, g_, from)),
                       std::min(slices_.end(to), reach_hi(slices_, g_, from)));
    };
    auto tag = [n](int from, int to) { return kFoldTag + from * n + to; };
    std::vector<std::vector<float>> outgoing;
    std::vector<mpi::Pending> sent;
    for (std::size_t m = 0; m < mine_.size(); ++m) {
      const int from = mine_[m], lo = reach_lo(slices_, g_, from);
      const std::size_t plane = std::size_t(reach_hi(slices_, g_, from) - lo) * W;
      for (int to = 0; to < n; ++to) {
        const auto [a, b] = overlap(from, to);
        if (slices_.owner(to) == me || a >= b) continue;
        const std::size_t len = std::size_t(b - a) * W;
        std::vector<float>& out = outgoing.emplace_back(len * planes);
        for (int q = 0; q < planes; ++q)
          std::copy_n(acc_[m].data() + q * plane + std::size_t(a - lo) * W, len,
                      out.data() + q * len);
        sent.push_back(mpi::isend(std::span<const float>(out), slices_.owner(to), tag(from, to)));
      }
    }
    std::vector<float> incoming;
    for (const int to : mine_) {
      const std::size_t first = std::size_t(slices_.begin(to)) * W,
                        rows_len = std::size_t(slices_.end(to) - slices_.begin(to)) * W;
      for (int ct = 0; ct < 3 * g_.T; ++ct) {
        std::fill_n(num_.data() + ct * g_.N + first, rows_len, 0.0f);
        std::fill_n(den_.data() + ct * g_.N + first, rows_len, 0.0f);
      }
      for (int from = 0; from < n; ++from) {
        const auto [a, b] = overlap(from, to);
        if (a >= b) continue;
        const std::size_t len = std::size_t(b - a) * W;
        const float* src;
        std::size_t plane;
        if (slices_.owner(from) == me) {
          const std::size_t m = std::ranges::find(mine_, from) - mine_.begin();
          const int lo = reach_lo(slices_, g_, from);
          plane = std::size_t(reach_hi(slices_, g_, from) - lo) * W;
          src = acc_[m].data() + std::size_t(a - lo) * W;
        } else {
          incoming.resize(len * planes);
          mpi::recv(std::span<float>(incoming), slices_.owner(from), tag(from, to));
          plane = len;
          src = incoming.data();
        }
#pragma omp parallel for schedule(static)
        for (int q = 0; q < planes; ++q) {
          const DenormalsAsZero daz;
          float* __restrict dst = (q < 3 * g_.T ? num_.data() + std::size_t(q) * g_.N
                                                : den_.data() + std::size_t(q - 3 * g_.T) * g_.N) +
                                  std::size_t(a) * W;
          const float* __restrict add = src + q * plane;
#pragma omp simd
          for (std::size_t j = 0; j < len; ++j) dst[j] += add[j];
        }
      }
    }
    for (auto& p : sent) p.wait();
  }

  // Every process's rows of F to every process.
  void share_f() {
    mpi::share_rows(slices_, F_, std::size_t(g_.W) * g_.T, 3, g_.N * g_.T);
  }

  Geometry g_;
  mpi::RowSlices slices_;
  std::vector<int> mine_;  // this process's slices
  const std::vector<std::int32_t>& labels_;
  Source& src_;
  std::vector<std::uint8_t> use_;  // measured and in a cluster
  std::vector<float> inv_;         // 1/g: [C][rgb][K*K]
  std::vector<float> padded_;      // g: [C][rgb][K][pad, K, pad]
  int pad_ = 0;
  std::size_t pad_len_ = 0;
  std::vector<float> F_, H_;      // [3][N][T], [3][T][N]
  std::vector<float> num_, den_;  // F^T R, F^T Q: [3][T][N], this process's rows
  // Per slice of this process: its tiles' sums of F^T R and F^T Q over the rows they reach,
  // [2][3][T][reach rows][W].
  std::vector<std::vector<float>> acc_;
  std::vector<double> err2_, ref2_;  // per point
  std::vector<float> part_;          // [tile of the block row][rgb][T][2 no]
  std::vector<double> tile_err_;     // [tile of the block row][rgb]
  std::vector<Workspace> ws_;
  WindowKernels window_;
  bool cd_buffers_ = false;  // the scheme is coordinate descent (its scratch is allocated)
  bool cd_ = false;          // coordinate descent now, instead of multiplicative updates
  cd::GramFn gram_ = cd::gram_kernel(portable_only);
  std::vector<float> g_plain_;  // coordinate descent: g, [C][rgb][K*K]
};

bool converged(const std::array<double, 3>& before, const std::array<double, 3>& now,
               double tolerance) {
  for (int c = 0; c < 3; ++c) {
    if (before[c] <= 0) continue;
    if ((before[c] - now[c]) / before[c] >= tolerance) return false;
  }
  return true;
}

std::string scientific(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4g", v);
  return buf;
}

}  // namespace

namespace detail {
void use_portable_kernels(bool on) {
  portable_only = on;
}
}  // namespace detail

const char* scheme_name(NmfScheme s) {
  return s == NmfScheme::kCoordinate ? "cd" : "mu";
}

bool parse_scheme(const std::string& name, NmfScheme* out) {
  if (name == "mu")
    *out = NmfScheme::kMultiplicative;
  else if (name == "cd")
    *out = NmfScheme::kCoordinate;
  else
    return false;
  return true;
}

bool NmfOptions::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (terms < 1)
    return fail("the number of terms T must be at least 1, got " + std::to_string(terms));
  if (iterations < 1)
    return fail("the number of iterations must be at least 1, got " + std::to_string(iterations));
  if (!(tolerance >= 0) || !std::isfinite(tolerance))
    return fail("the tolerance must be a finite number >= 0");
  if (tile < 1) return fail("the tile size must be at least 1, got " + std::to_string(tile));
  return true;
}

std::string NmfSummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                "%d iterations (%s), relative error %.4f/%.4f/%.4f (min/avg/max), RMSE %.3g, "
                "%.3f s/iteration%s",
                iterations, converged ? "converged" : "iteration limit", relative_error_min,
                relative_error_avg, relative_error_max, rmse, seconds_per_iteration,
                streamed ? ", streamed" : "");
  return buf;
}

std::vector<float> planar_kernels(const NmfKernels& k, std::size_t kk) {
  std::vector<float> out(std::size_t(k.count) * 3 * kk);
  for (int l = 0; l < k.count; ++l)
    for (int c = 0; c < 3; ++c)
      for (std::size_t j = 0; j < kk; ++j)
        out[(std::size_t(l) * 3 + c) * kk + j] = k.kernels[(std::size_t(l) * kk + j) * 3 + c];
  return out;
}

NmfKernels single_cluster(const responses::Reader& r, const std::string& mode, double eps,
                          const Progress& progress) {
  const std::vector<std::uint8_t> valid = r.valid();
  NmfKernels k;
  k.count = 1;
  k.labels.resize(valid.size());
  for (std::size_t p = 0; p < valid.size(); ++p) k.labels[p] = valid[p] ? 0 : -1;
  k.kernels = cluster_kernels(r, k.labels, 1, mode, eps, progress);
  k.mode = mode;
  k.eps = eps;
  return k;
}

NmfKernels kernels_from_clusters(const Clusters& c, const responses::Info& info, double eps,
                                 const std::string& source) {
  const std::string name = quote(source);
  if (c.width != info.width || c.height != info.height)
    throw Error(name + " holds clusters of a " + std::to_string(c.width) + "x" +
                    std::to_string(c.height) + " grid, the responses have " +
                    std::to_string(info.width) + "x" + std::to_string(info.height),
                "run cluster on these responses");
  if (c.kernel_size != info.kernel_size)
    throw Error("mismatched kernel sizes: " + name + " has K = " + std::to_string(c.kernel_size) +
                    ", the responses K = " + std::to_string(info.kernel_size),
                "run cluster on these responses");
  NmfKernels k;
  k.count = c.count;
  k.labels = c.labels;
  k.kernels = c.kernels;
  floor_kernels(k.kernels, c.count, c.kernel_size, eps);
  k.mode = c.kernel_mode;
  k.eps = std::max(eps, c.eps);
  return k;
}

void summarise_responses(const responses::Info& info, const std::vector<std::uint8_t>& used,
                         const std::vector<double>& err2, const std::vector<double>& ref2,
                         NmfSummary& s) {
  double sum_err = 0, sum_rel = 0;
  std::size_t entries = 0;
  s.relative_error_min = s.relative_error_max = 0;
  s.responses = 0;
  const int rr = info.kernel_size / 2;
  for (int y = 0; y < info.height; ++y)
    for (int x = 0; x < info.width; ++x) {
      const std::size_t p = std::size_t(y) * info.width + x;
      if (!used[p]) continue;
      sum_err += err2[p];
      entries += std::size_t(std::min(info.height - 1, y + rr) - std::max(0, y - rr) + 1) *
                 (std::min(info.width - 1, x + rr) - std::max(0, x - rr) + 1) * 3;
      if (!(ref2[p] > 0)) continue;
      const double rel = std::sqrt(err2[p] / ref2[p]);
      s.relative_error_min = s.responses ? std::min(s.relative_error_min, rel) : rel;
      s.relative_error_max = std::max(s.relative_error_max, rel);
      sum_rel += rel;
      ++s.responses;
    }
  s.relative_error_avg = s.responses ? sum_rel / double(s.responses) : 0.0;
  s.rmse = entries ? std::sqrt(sum_err / double(entries)) : 0.0;
}

void describe_nmf_fit(io::Manifest& m, const NmfModelData& model, const NmfKernels& k,
                      const NmfSummary& s, double seconds) {
  const responses::Info& info = model.info;
  m["terms"] = model.terms;
  m["clusters"] = k.count;
  m["kernel_mode"] = k.mode;
  m["eps"] = k.eps;
  m["kernel_size"] = info.kernel_size;
  m["grid"] = {info.width, info.height};
  m["roi"] = {info.roi.x, info.roi.y, info.roi.w, info.roi.h};
  m["pixel_pitch_mm"] = info.pixel_pitch_mm;
  const std::size_t factored = model.factored_bytes();
  m.stats() = {{"points", info.width * info.height},
               {"responses", s.responses},
               {"iterations", s.iterations},
               {"converged", s.converged},
               {"initial_error", s.initial_error},
               {"final_error", s.final_error},
               {"relative_error_min", s.relative_error_min},
               {"relative_error_avg", s.relative_error_avg},
               {"relative_error_max", s.relative_error_max},
               {"rmse", s.rmse},
               {"factored_bytes", factored},
               {"original_bytes", info.bytes()},
               {"compression_ratio", double(factored) / double(info.bytes())},
               {"streamed", s.streamed}};
  // Peak memory varies from run to run like the time does, so it lives in timing: a re-run
  // with identical results keeps the manifest (restat).
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  m.timing().update({{"seconds", seconds},
                     {"seconds_per_iteration", s.seconds_per_iteration},
                     {"cpu_seconds_per_iteration", s.cpu_seconds_per_iteration},
                     {"peak_memory_mb", double(ru.ru_maxrss) * 1024.0 / 1e6},  // KiB on Linux
                     {"planned_memory_mb", double(s.memory_planned) / 1e6}});
}

double support_product_flops(const responses::Info& info, int terms) {
  return 2.0 * double(info.width) * info.height * double(info.window()) * terms;
}

std::size_t default_memory_budget() {
  const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
  if (pages <= 0 || page <= 0) return std::size_t(4) << 30;
  return std::size_t(double(pages) * double(page) * 0.75);
}

std::size_t nmf_memory_needed(const responses::Info& info, const NmfOptions& opt, int clusters,
                              bool streamed, int threads) {
  const Geometry g = geometry(info, opt);
  const mpi::RowSlices slices = block_slices(g);
  const std::size_t f = sizeof(float), nt = g.N * g.T;
  std::size_t bytes = kBaseline;
  bytes += 4 * 3 * nt * f;  // F, H, F^T R, F^T Q
  // The process with the largest share, so that every process plans alike: all stream, or
  // none, and a budget too small is every process's error.
  std::size_t share = 0;
  for (int q = 0; q < mpi::size(); ++q) {
    std::size_t rows = 0, sums = 0;
    for (int s = q; s < slices.count(); s += mpi::size()) {
      rows += slices.end(s) - slices.begin(s);
      // The slice's sums for H over the rows it reaches.
      sums += std::size_t(reach_hi(slices, g, s) - reach_lo(slices, g, s)) * g.W * 2 * 3 * g.T * f;
    }
    share = std::max(share, sums + (streamed ? 0 : rows * g.W * 3 * g.KK * f));
  }
  bytes += share;
  bytes += g.N * (2 * sizeof(double) + 2 + 2 * sizeof(std::int32_t));  // per point
  bytes += std::size_t(g.ntx) * 3 * g.T * 2 * g.max_no * f;            // tile shares of a block row
  bytes += std::size_t(std::max(1, threads)) *
           (std::size_t(g.max_ni) * g.T * 3 + std::size_t(g.T) * g.max_no +
            std::size_t(2) * g.max_ni * g.max_no) *
           f;
  // Kernels: as given, 1/g, g zero-padded by the widest exit region on both sides.
  bytes +=
      std::size_t(clusters) * 3 * f * (2 * g.KK + g.K * (g.K + 2 * std::min(g.b + 2 * g.r, g.W)));
  bytes += std::size_t(g.W) * g.KK * 3 * f;  // one row as read
  // Streaming: one block (the minimum; a second one when it fits lets reading overlap).
  if (streamed) bytes += std::size_t(g.b) * g.W * 3 * g.KK * f;
  return bytes;
}

NmfResult factor_nmf(const responses::Reader& r, const NmfKernels& k, const NmfOptions& opt,
                     const Progress& progress) {
  using Clock = std::chrono::steady_clock;
  const auto start = Clock::now();
  const responses::Info& info = r.info();
  const std::string name = quote(r.path().string());
  if (std::string why; !opt.IsValid(&why)) throw Error(why, "fix the option");
  const std::size_t n = std::size_t(info.width) * info.height;
  if (std::size_t(opt.terms) > n)
    throw Error(std::to_string(opt.terms) + " terms for the " + std::to_string(n) + " points of " +
                    name + ": T must not exceed the number of points",
                "pass a smaller --terms");
  if (k.count < 1 || k.labels.size() != n ||
      k.kernels.size() != std::size_t(k.count) * info.window() * 3)
    throw Error("the clusters do not match the " + std::to_string(info.width) + "x" +
                    std::to_string(info.height) +
                    " grid and K = " + std::to_string(info.kernel_size) + " of " + name,
                "run cluster on these responses");
  for (std::int32_t l : k.labels)
    if (l < -1 || l >= k.count) throw Error("a cluster label is out of range");
  if (!std::ranges::all_of(k.kernels, [](float v) { return std::isfinite(v) && v > 0; }))
    throw Error("the cluster kernels must be positive", "give the kernels an eps floor > 0");

  const int threads = std::max(1, omp_get_max_threads());  // workspaces, one per thread
  const std::size_t budget = opt.memory_budget ? opt.memory_budget : default_memory_budget();
  const Geometry g = geometry(info, opt);
  NmfSummary s;
  s.memory_planned = nmf_memory_needed(info, opt, k.count, false, threads);
  s.streamed = s.memory_planned > budget;
  bool prefetch = false;
  if (s.streamed) {
    s.memory_planned = nmf_memory_needed(info, opt, k.count, true, threads);
    if (s.memory_planned > budget)
      throw Error("a memory budget of " + megabytes(budget) + " is too small for " + name +
                      ": streaming it needs " + megabytes(s.memory_planned),
                  "raise --memory-mb or pass a smaller --tile");
    const std::size_t block = std::size_t(g.b) * g.W * 3 * g.KK * sizeof(float);
    prefetch = s.memory_planned + block <= budget;
    if (prefetch) s.memory_planned += block;
  }

  // One BLAS thread per call: the parallelism is over tiles, and a single-threaded sgemm of
  // a given size always sums in the same order, which keeps the results thread-count free.
  // OpenBLAS's OpenMP build implements this by setting OpenMP's thread count too, so that is
  // put back for the tiles.
  const int omp_threads = omp_get_max_threads();
  openblas_set_num_threads(1);
  omp_set_num_threads(omp_threads);
  std::unique_ptr<Source> src;
  const std::vector<int> blocks = blocks_mine(block_slices(g), g);
  if (s.streamed)
    src = std::make_unique<StreamSource>(r, g, blocks, prefetch);
  else
    src = std::make_unique<MemorySource>(r, g, blocks, scaled(progress, 0.0, 0.05));
  const std::vector<std::uint8_t> valid = r.valid();
  Engine e(g, k, valid, *src, opt.seed, threads, opt.scheme);

  NmfResult result;
  NmfModelData& m = result.model;
  double iteration_seconds = 0;  // update_h + pass
  double iteration_cpu = 0;
  s.initial_error = s.final_error = e.pass(false, true);
  report(progress, 0.05,
         "iteration 0/" + std::to_string(opt.iterations) + ": error " +
             scientific(s.initial_error[0] + s.initial_error[1] + s.initial_error[2]));
  for (int it = 1; it <= opt.iterations; ++it) {
    const auto it_start = Clock::now();
    const double cpu_start = cpu_seconds();
    const bool last = it == opt.iterations;
    e.set_cd(it > kCoordinateWarmUp);  // with the multiplicative scheme it stays off
    e.update_h();
    const std::array<double, 3> E = e.pass(true, !last);
    iteration_seconds += std::chrono::duration<double>(Clock::now() - it_start).count();
    iteration_cpu += cpu_seconds() - cpu_start;
    m.error_history.push_back(E);
    s.converged = converged(s.final_error, E, opt.tolerance);
    s.final_error = E;
    s.iterations = it;
    report(progress, 0.05 + 0.95 * double(it) / opt.iterations,
           "iteration " + std::to_string(it) + "/" + std::to_string(opt.iterations) + ": error " +
               scientific(E[0] + E[1] + E[2]) + " (" + scientific(iteration_seconds / it) +
               " s/iteration)");
    if (s.converged) break;
  }

  e.collect();  // F and H whole on every process, the per-point figures on the root
  summarise_responses(info, e.used(), e.err2(), e.ref2(), s);

  m.info = info;
  m.terms = opt.terms;
  m.clusters = k.count;
  m.F = std::move(e.F());
  m.H = std::move(e.H());
  m.labels = k.labels;
  m.kernels = k.kernels;
  m.eps = k.eps;
  m.kernel_mode = k.mode;
  m.seed = opt.seed;
  m.tolerance = opt.tolerance;
  s.seconds_per_iteration = s.iterations ? iteration_seconds / s.iterations : 0.0;
  s.cpu_seconds_per_iteration = s.iterations ? iteration_cpu / s.iterations : 0.0;
  s.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  result.summary = s;
  return result;
}

}  // namespace tl::factor
