#include "factor/tsvd.h"

#include <cblas.h>
#include <omp.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>

#include "io/h5.h"
#include "mpi/comm.h"
#include "mpi/slices.h"
#include "util/error.h"

namespace tl::factor {
namespace {

constexpr const char* kSchema = "model-tsvd/1";
// The tag of channel c's Gram matrix on its way to its solver (mpi/slices.h's are below).
constexpr int kGramTag = 8192;

// Channel c of grid rows [y0, y0 + n) as the (n W) x K^2 matrix A_c, row-major, double: 0
// outside the support and on rows of points that are not valid.
void channel_block(const responses::Info& info, int y0, int n, const float* block,
                   const std::uint8_t* valid, int c, std::vector<double>& a) {
  const int W = info.width, K = info.kernel_size, h = K / 2;
  const std::size_t kk = info.window();
  a.assign(std::size_t(n) * W * kk, 0.0);
  for (int yy = 0; yy < n; ++yy)
    for (int x = 0; x < W; ++x) {
      const int y = y0 + yy;
      if (!valid[std::size_t(y) * W + x]) continue;
      const float* resp = block + (std::size_t(yy) * W + x) * kk * 3;
      double* row = a.data() + (std::size_t(yy) * W + x) * kk;
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx)
          if (in_support(info, x, y, dx, dy)) {
            const std::size_t d = std::size_t(dy + h) * K + (dx + h);
            row[d] = resp[d * 3 + c];
          }
    }
}

int rows_per_block(const responses::Info& info, std::size_t block_bytes) {
  const std::size_t row = info.row_floats() * sizeof(float);
  return int(std::clamp<std::size_t>(block_bytes / std::max<std::size_t>(row, 1), 1,
                                     std::size_t(info.height)));
}

// Runs body(c) for the three channels in parallel with single-threaded BLAS (the sums of each
// channel then run in one fixed order). The first failure, by channel, is rethrown.
template <class Body>
void per_channel(const Body& body) {
  std::exception_ptr failure[3];
#pragma omp parallel for schedule(static, 1)
  for (int c = 0; c < 3; ++c) {
    try {
      body(c);
    } catch (...) {
      failure[c] = std::current_exception();
    }
  }
  for (auto& f : failure)
    if (f) std::rethrow_exception(f);
}

class TsvdModel final : public Model {
 public:
  explicit TsvdModel(TsvdModelData m) : m_(std::move(m)) {}
  std::string method() const override { return "tsvd"; }
  const responses::Info& info() const override { return m_.info; }
  std::size_t factored_bytes() const override { return m_.factored_bytes(); }

  void response(int x, int y, std::span<float> out) const override {
    const responses::Info& in = m_.info;
    const int K = in.kernel_size, h = K / 2, r = m_.rank;
    if (x < 0 || x >= in.width || y < 0 || y >= in.height || out.size() != in.window() * 3)
      throw Error("internal: tsvd model response (" + std::to_string(x) + ", " + std::to_string(y) +
                  ") outside the grid or into a buffer of the wrong size");
    std::ranges::fill(out, 0.0f);
    const std::size_t n = m_.points(), kk = in.window(), i = std::size_t(y) * in.width + x;
    std::vector<float> us(r);
    for (int c = 0; c < 3; ++c) {
      for (int j = 0; j < r; ++j) us[j] = m_.U[(c * n + i) * r + j] * m_.S[c * r + j];
      const float* v = m_.V.data() + std::size_t(c) * r * kk;
      for (int dy = -h; dy <= h; ++dy)
        for (int dx = -h; dx <= h; ++dx) {
          if (!in_support(in, x, y, dx, dy)) continue;
          const std::size_t d = std::size_t(dy + h) * K + (dx + h);
          float s = 0;
          for (int j = 0; j < r; ++j) s += us[j] * v[j * kk + d];
          out[d * 3 + c] = s;
        }
    }
  }

 private:
  TsvdModelData m_;
};

}  // namespace

std::size_t tsvd_bytes(const responses::Info& info, int rank) {
  return 3 * std::size_t(rank) * (info.width * std::size_t(info.height) + info.window() + 1) *
         sizeof(float);
}

int tsvd_rank_for_bytes(const responses::Info& info, std::size_t bytes) {
  const std::size_t most = std::min(std::size_t(info.width) * info.height, info.window());
  const std::size_t per_rank = tsvd_bytes(info, 1);
  return int(std::min(most, bytes / per_rank));
}

bool TsvdModelData::IsValid(std::string* error) const {
  auto fail = [error](std::string m) {
    *error = std::move(m);
    return false;
  };
  if (std::string why; !info.IsValid(&why)) return fail(why);
  if (rank < 1) return fail("a model needs rank 1 at least");
  const std::size_t n = points(), kk = info.window(), r = rank;
  if (r > std::min(n, kk))
    return fail("rank " + std::to_string(rank) +
                " exceeds min(N, K^2) = " + std::to_string(std::min(n, kk)));
  if (U.size() != 3 * n * r || S.size() != 3 * r || V.size() != 3 * r * kk)
    return fail("U, S and V must hold 3 x N x r, 3 x r and 3 x r x K^2 values");
  auto finite = [](const std::vector<float>& v) {
    return std::ranges::all_of(v, [](float x) { return std::isfinite(x); });
  };
  if (!finite(U) || !finite(V) || !finite(S)) return fail("U, S and V must be finite");
  if (!std::ranges::all_of(S, [](float s) { return s >= 0; }))
    return fail("singular values must be non-negative");
  return true;
}

TsvdModelData factor_tsvd(const responses::Reader& reader, const TsvdOptions& opt,
                          const Progress& progress) {
  const responses::Info& info = reader.info();
  const std::size_t n = std::size_t(info.width) * info.height, kk = info.window();
  if (opt.rank < 1 || std::size_t(opt.rank) > std::min(n, kk))
    throw Error("rank " + std::to_string(opt.rank) + " is outside 1.." +
                    std::to_string(std::min(n, kk)) + " for " + quote(reader.path().string()) +
                    " (N = " + std::to_string(n) + " points, K^2 = " + std::to_string(kk) + ")",
                "ask for a smaller rank");
  const int r = opt.rank, rows = rows_per_block(info, opt.block_bytes), W = info.width;
  const std::vector<std::uint8_t> valid = reader.valid();
  std::vector<float> block(info.row_floats() * rows);
  std::vector<double> a[3];

  // See factor/nmf.cpp: OpenBLAS's OpenMP build also sets OpenMP's count, so it is put back.
  const int omp_threads = omp_get_max_threads();
  openblas_set_num_threads(1);
  omp_set_num_threads(omp_threads);

  // The grid rows in slices (mpi/slices.h), shared among the processes.
  const int P = mpi::size(), me = mpi::rank();
  const mpi::RowSlices slices(info.height);
  const std::size_t g = kk * kk;
  int rows_done = 0;  // this process's, for the progress
  const int rows_mine = slices.rows_mine();

  // Pass 1: Gram matrices A_c^T A_c (upper triangle, row-major; [3][K^2][K^2]).
  std::vector<double> sum;
  const int last = mpi::ordered_sum(slices, sum, 3 * g, [&](int s, std::span<double> part) {
    for (int y0 = slices.begin(s); y0 < slices.end(s); y0 += rows) {
      const int nb = std::min(rows, slices.end(s) - y0);
      reader.read_rows(y0, nb, std::span(block).first(info.row_floats() * nb));
      per_channel([&](int c) {
        channel_block(info, y0, nb, block.data(), valid.data(), c, a[c]);
        cblas_dsyrk(CblasRowMajor, CblasUpper, CblasTrans, int(kk), nb * W, 1.0, a[c].data(),
                    int(kk), 1.0, part.data() + c * g, int(kk));
      });
      rows_done += nb;
      report(progress, 0.45 * rows_done / rows_mine, "A^T A");
    }
  });

  // Top r eigenpairs of channel c, on process c mod P (the three in parallel where there are
  // three processes), which gets its Gram matrix from the last slice's. Row-major upper is
  // column-major lower, the part Eigen's solver reads. Each channel's result, packed as
  // [captured, S (r), V (r K^2), V^T / S (K^2 r)], goes from its solver to every process.
  auto solver = [&](int c) { return c % P; };
  std::vector<double> gram[3];
  for (int c = 0; c < 3; ++c) {
    const auto channel =
        me == last ? std::span<const double>(sum).subspan(c * g, g) : std::span<const double>();
    if (me == last && solver(c) != me) mpi::send(channel, solver(c), kGramTag + c);
    if (me == solver(c)) {
      gram[c].resize(g);
      if (me == last)
        std::ranges::copy(channel, gram[c].begin());
      else
        mpi::recv(gram[c], last, kGramTag + c);
    }
  }
  sum = {};
  const std::size_t pack = 1 + r + 2 * kk * r;
  std::vector<double> result(3 * pack, 0.0);
  per_channel([&](int c) {
    if (solver(c) != me) return;
    const double* gc = gram[c].data();
    const Eigen::Map<const Eigen::MatrixXd> gm(gc, Eigen::Index(kk), Eigen::Index(kk));
    double total = 0;
    for (std::size_t d = 0; d < kk; ++d) total += gc[d * kk + d];
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(gm);
    if (eig.info() != Eigen::Success)
      throw Error("the eigen-decomposition of A^T A did not converge for channel " +
                      std::to_string(c) + " of " + quote(reader.path().string()),
                  "check the responses for extreme values");
    gram[c] = {};
    const auto& lambda = eig.eigenvalues();  // ascending
    const double top = std::max(0.0, lambda(Eigen::Index(kk) - 1));
    double kept = 0;
    double* out = result.data() + c * pack;
    double *sc = out + 1, *vc = sc + r, *vtc = vc + r * kk;
    for (int j = 0; j < r; ++j) {
      const Eigen::Index col = Eigen::Index(kk) - 1 - j;
      const double l = std::max(0.0, lambda(col));
      // Directions below the rounding of A^T A carry nothing: left out (S = 0).
      if (!(l > top * 1e-14) || l == 0) continue;
      kept += l;
      Eigen::VectorXd v = eig.eigenvectors().col(col);
      Eigen::Index at = 0;  // sign: the largest entry positive, for stable files
      v.cwiseAbs().maxCoeff(&at);
      if (v(at) < 0) v = -v;
      const double sv = std::sqrt(l);
      sc[j] = sv;
      for (std::size_t d = 0; d < kk; ++d) {
        vc[j * kk + d] = v(Eigen::Index(d));
        vtc[d * r + j] = v(Eigen::Index(d)) / sv;
      }
    }
    out[0] = total > 0 ? std::min(1.0, kept / total) : 1.0;
  });
  for (int c = 0; c < 3; ++c) mpi::broadcast(std::span(result).subspan(c * pack, pack), solver(c));
  TsvdModelData m;
  m.info = info;
  m.rank = r;
  std::vector<double> vt(3 * kk * r);  // [3][K^2][r]: V^T / S (0 columns where S is 0)
  for (int c = 0; c < 3; ++c) {
    const double* in = result.data() + c * pack;
    std::copy_n(in + 1 + r + r * kk, kk * r, vt.data() + c * kk * r);
    if (me != 0) continue;
    m.captured[c] = in[0];
    for (int j = 0; j < r; ++j) m.S.push_back(float(in[1 + j]));
    for (std::size_t k = 0; k < r * kk; ++k) m.V.push_back(float(in[1 + r + k]));
  }
  result = {};
  report(progress, 0.55, "eigenvectors");

  // Pass 2: U = A V / S, each process its slices' rows; the root gathers them.
  m.U.assign(3 * n * r, 0.0f);
  std::vector<double> u[3];
  rows_done = 0;
  for (const int s : slices.mine()) {
    for (int y0 = slices.begin(s); y0 < slices.end(s); y0 += rows) {
      const int nb = std::min(rows, slices.end(s) - y0);
      reader.read_rows(y0, nb, std::span(block).first(info.row_floats() * nb));
      per_channel([&](int c) {
        channel_block(info, y0, nb, block.data(), valid.data(), c, a[c]);
        const int np = nb * W;
        u[c].assign(std::size_t(np) * r, 0.0);
        cblas_dgemm(CblasRowMajor, CblasNoTrans, CblasNoTrans, np, r, int(kk), 1.0, a[c].data(),
                    int(kk), vt.data() + c * kk * r, r, 0.0, u[c].data(), r);
        float* out = m.U.data() + (c * n + std::size_t(y0) * W) * r;
        for (std::size_t k = 0; k < u[c].size(); ++k) out[k] = float(u[c][k]);
      });
      rows_done += nb;
      report(progress, 0.55 + 0.45 * rows_done / rows_mine, "U");
    }
  }
  mpi::gather_rows(slices, m.U, std::size_t(W) * r, 3, n * r);
  if (me != 0) m.U = {};
  return m;
}

io::CommitResult write_tsvd_model(const std::filesystem::path& path, const TsvdModelData& m) {
  if (std::string why; !m.IsValid(&why))
    throw Error("cannot write " + quote(path.string()) + ": " + why);
  const responses::Info& in = m.info;
  io::AtomicFile out(path);
  {
    h5::File f = h5::File::create(out.temp_path(), out.destination());
    f.set("schema", kSchema);
    f.set("rank", m.rank);
    f.set("captured", std::vector<double>(m.captured.begin(), m.captured.end()));
    responses::write_info(f, in);
    const std::size_t n = m.points(), r = m.rank, k = in.kernel_size;
    auto U = f.create_dataset("/U", h5::DType::kFloat32, {3, n, r});
    U.write_all<float>(m.U);
    U.set("layout", "[rgb][y * W + x][j]");
    auto S = f.create_dataset("/S", h5::DType::kFloat32, {3, r});
    S.write_all<float>(m.S);
    auto V = f.create_dataset("/V", h5::DType::kFloat32, {3, r, k, k});
    V.write_all<float>(m.V);
    V.set("layout", "[rgb][j][dy + K/2][dx + K/2]");
    f.close();
  }
  return out.commit();
}

TsvdModelData read_tsvd_model(const std::filesystem::path& path) {
  const std::string name = quote(path.string());
  const std::string hint = "pass a model-tsvd.h5 written by tsvd";
  const h5::File f = h5::File::open(path);
  if (!f.has("schema") || f.get_string("schema") != kSchema)
    throw Error(name + " is not a tsvd model (no schema attribute \"model-tsvd/1\")", hint);
  TsvdModelData m;
  m.info = responses::read_info(f, name, hint);
  const responses::Info& in = m.info;
  m.rank = f.get_int32("rank");
  const std::size_t n = m.points(), kk = in.window();
  if (m.rank < 1 || std::size_t(m.rank) > std::min(n, kk))
    throw Error(name + ": attribute 'rank' is outside 1..min(N, K^2)", hint);
  const auto captured = f.get_doubles("captured");
  if (captured.size() != 3) throw Error(name + ": attribute 'captured' must hold 3 numbers", hint);
  for (int c = 0; c < 3; ++c) m.captured[c] = captured[c];
  const std::size_t r = m.rank, k = in.kernel_size;
  const h5::Dataset U = f.dataset("/U"), S = f.dataset("/S"), V = f.dataset("/V");
  U.require(h5::DType::kFloat32, {3, n, r});
  S.require(h5::DType::kFloat32, {3, r});
  V.require(h5::DType::kFloat32, {3, r, k, k});
  m.U = U.read_all<float>();
  m.S = S.read_all<float>();
  m.V = V.read_all<float>();
  if (std::string why; !m.IsValid(&why)) throw Error(name + ": " + why, hint);
  return m;
}

std::unique_ptr<Model> make_tsvd_model(TsvdModelData m) {
  if (std::string why; !m.IsValid(&why)) throw Error("internal: tsvd model: " + why);
  return std::make_unique<TsvdModel>(std::move(m));
}

std::unique_ptr<Model> load_tsvd_model(const std::filesystem::path& path) {
  return make_tsvd_model(read_tsvd_model(path));
}

}  // namespace tl::factor
