#include "camera/optics.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "io/atomic.h"
#include "io/hash.h"
#include "util/error.h"

namespace tl::camera {
namespace {

// A convex polygon of at most 4 + 4 vertices (a quadrilateral clipped by four half-planes).
struct Polygon {
  int n = 0;
  double x[12], y[12];
};

// Sutherland-Hodgman against one axis-aligned half-plane: keeps coord(axis) <= bound when
// `below`, >= bound otherwise.
Polygon clip(const Polygon& in, int axis, double bound, bool below) {
  Polygon out;
  if (in.n == 0) return out;
  auto coord = [axis](const Polygon& p, int i) { return axis == 0 ? p.x[i] : p.y[i]; };
  auto inside = [&](double c) { return below ? c <= bound : c >= bound; };
  for (int i = 0; i < in.n; ++i) {
    const int j = (i + 1) % in.n;
    const double ci = coord(in, i), cj = coord(in, j);
    const bool ii = inside(ci), ij = inside(cj);
    if (ii) {
      out.x[out.n] = in.x[i];
      out.y[out.n] = in.y[i];
      ++out.n;
    }
    if (ii != ij) {
      const double t = (bound - ci) / (cj - ci);
      out.x[out.n] = in.x[i] + t * (in.x[j] - in.x[i]);
      out.y[out.n] = in.y[i] + t * (in.y[j] - in.y[i]);
      ++out.n;
    }
  }
  return out;
}

double area(const Polygon& p) {
  double a = 0;
  for (int i = 0; i < p.n; ++i) {
    const int j = (i + 1) % p.n;
    a += p.x[i] * p.y[j] - p.x[j] * p.y[i];
  }
  return std::fabs(a) / 2;
}

Polygon strip(const Polygon& p, int axis, double lo, double hi) {
  return clip(clip(p, axis, lo, false), axis, hi, true);
}

void bounds(const Polygon& p, int axis, double* lo, double* hi) {
  *lo = HUGE_VAL;
  *hi = -HUGE_VAL;
  for (int i = 0; i < p.n; ++i) {
    const double c = axis == 0 ? p.x[i] : p.y[i];
    *lo = std::min(*lo, c);
    *hi = std::max(*hi, c);
  }
}

// The first and last pixel (of `n`) whose square [i - 0.5, i + 0.5] meets [lo, hi], clamped
// in floating point first: a footprint near the horizon can reach far outside int's range.
int first_pixel(double lo) {
  return static_cast<int>(std::max(0.0, std::floor(lo + 0.5)));
}
int last_pixel(double hi, int n) {
  return static_cast<int>(std::min(n - 1.0, std::floor(hi + 0.5)));
}

// Cell shares of the cell rows [v0, v1) of `grid`: cell (u, v) owns entries
// [start[(v - v0) * w + u], start[... + 1]) of xy (projector x | y << 16) and weight.
struct CellRows {
  int v0 = 0;
  std::vector<std::uint32_t> start, xy;
  std::vector<float> weight;
  std::vector<cv::Point2d> corner;  // scratch: cell corners in projector space
};

void cell_rows(const Mapping& mapping, const CellGrid& grid, int v0, int v1, CellRows* out) {
  const Size projector = mapping.projector;
  const int cw = grid.size.w;
  out->v0 = v0;
  out->start.assign(1, 0);
  out->xy.clear();
  out->weight.clear();
  // Corners are shared by neighbouring cells; NaN where a corner maps behind the projector
  // (beyond the camera's horizon) or beyond the lens model's reach.
  auto& corner = out->corner;
  corner.resize(std::size_t(cw + 1) * (v1 - v0 + 1));
  for (int v = v0; v <= v1; ++v)
    for (int u = 0; u <= cw; ++u) {
      corner[std::size_t(v - v0) * (cw + 1) + u] =
          mapping.to_projector({grid.x0 + u * grid.step, grid.y0 + v * grid.step});
    }
  auto add = [out](int x, int y, double w) {
    out->xy.push_back(static_cast<std::uint32_t>(x) | static_cast<std::uint32_t>(y) << 16);
    out->weight.push_back(static_cast<float>(w));
  };
  for (int v = v0; v < v1; ++v)
    for (int u = 0; u < cw; ++u) {
      Polygon q;
      const std::size_t c0 = std::size_t(v - v0) * (cw + 1) + u, c1 = c0 + cw + 1;
      for (std::size_t c : {c0, c0 + 1, c1 + 1, c1}) {
        q.x[q.n] = corner[c].x;
        q.y[q.n] = corner[c].y;
        ++q.n;
      }
      const double total = area(q);
      if (total > 0 && std::isfinite(total)) {  // else a NaN corner: beyond the horizon
        double lo_x, hi_x, lo_y, hi_y;
        bounds(q, 0, &lo_x, &hi_x);
        bounds(q, 1, &lo_y, &hi_y);
        const int i0 = first_pixel(lo_x), i1 = last_pixel(hi_x, projector.w);
        const int j0 = first_pixel(lo_y), j1 = last_pixel(hi_y, projector.h);
        if (i0 == i1 && j0 == j1 && lo_x >= i0 - 0.5 && hi_x <= i0 + 0.5 && lo_y >= j0 - 0.5 &&
            hi_y <= j0 + 0.5) {
          add(i0, j0, 1.0);  // most cells lie inside one projector pixel: no clipping
        } else {
          for (int i = i0; i <= i1; ++i) {
            const Polygon column = strip(q, 0, i - 0.5, i + 0.5);
            if (column.n < 3) continue;
            bounds(column, 1, &lo_y, &hi_y);
            for (int j = first_pixel(lo_y); j <= last_pixel(hi_y, projector.h); ++j) {
              const double a = area(strip(column, 1, j - 0.5, j + 0.5));
              if (a > 1e-9 * total) add(i, j, a / total);
            }
          }
        }
      }
      out->start.push_back(static_cast<std::uint32_t>(out->xy.size()));
    }
}

}  // namespace

double overlap_area(const std::array<cv::Point2d, 4>& quad, double x0, double y0, double x1,
                    double y1) {
  Polygon p;
  for (const auto& q : quad) {
    p.x[p.n] = q.x;
    p.y[p.n] = q.y;
    ++p.n;
  }
  return area(strip(strip(p, 0, x0, x1), 1, y0, y1));
}

Footprints compute_footprints(const Mapping& mapping, const CellGrid& grid) {
  CellRows rows;
  cell_rows(mapping, grid, 0, grid.size.h, &rows);
  Footprints f;
  f.grid = grid;
  f.projector = mapping.projector;
  f.start = std::move(rows.start);
  f.xy = std::move(rows.xy);
  f.weight = std::move(rows.weight);
  return f;
}

namespace {

// One band of camera rows' weights, before concatenation.
struct Band {
  std::vector<std::uint32_t> count, index;
  std::vector<float> weight;
};

// window_taps in the weights' precision.
std::vector<float> cell_taps(double sigma, int margin, int m) {
  const std::vector<double> t = window_taps(sigma, margin, m);
  return std::vector<float>(t.begin(), t.end());
}

}  // namespace

CameraOptics::CameraOptics(const Mapping& mapping, const Psf& psf, double defocus_px)
    : camera_(mapping.camera), projector_(mapping.projector) {
  const Size projector = mapping.projector, camera = mapping.camera;
  if (projector.w > 65536 || projector.h > 65536)
    throw Error("the projector is limited to 65536 pixels a side, got " + to_string(projector),
                "lower projector.resolution");
  std::string why;
  if (!psf.IsValid(&why)) throw Error(why);
  if (!(defocus_px >= 0) || defocus_px > 5)
    throw Error("the projector defocus must be in [0, 5] projector pixels, got " +
                std::to_string(defocus_px));
  // Three cells per pixel keep the aliasing bias of a one-pixel spot's centroid near 0.02 px
  // (two: 0.035, one: 0.08); without blur one cell is already exact box integration.
  const double reach = psf.reach_sigma();
  const int m = reach > 0 ? 3 : 1;
  // The blur reaches kPsfCutSigmas * sigma beyond the pixel's edge.
  const int margin = static_cast<int>(std::ceil(kPsfCutSigmas * reach - 1e-9));
  cells_per_pixel_ = m;
  const int n = (2 * margin + 1) * m;
  // taps[k]: the pixel response integrated over the k-th cell of a pixel's window along one
  // axis. A core that does not change over the frame has one set of taps for every pixel.
  const bool varying = psf.growth != 0 && psf.sigma_px > 0;
  const std::vector<float> core = cell_taps(psf.sigma_px, margin, m);
  const bool halo = psf.halo_weight > 0;
  const std::vector<float> halo_taps =
      halo ? cell_taps(psf.halo_sigma_px, margin, m) : std::vector<float>();
  const float w_core = static_cast<float>(1 - psf.halo_weight),
              w_halo = static_cast<float>(psf.halo_weight);
  const std::vector<double> defocus = defocus_taps(defocus_px);
  const int dr = int(defocus.size() / 2);

  CellGrid grid;
  grid.size = {(camera.w + 2 * margin) * m, (camera.h + 2 * margin) * m};
  grid.x0 = grid.y0 = -0.5 - margin;
  grid.step = 1.0 / m;
  const std::size_t gw = grid.size.w;
  const double scale =
      std::sqrt(std::max(1e-12, mapping.density({projector.w / 2.0, projector.h / 2.0})));

  // Bands of camera rows, each with the cell rows its windows need (recomputing the few
  // rows bands share costs less than keeping every cell of the camera). Each camera pixel
  // sums its window's cell shares, weighted by its response over each cell, into a dense
  // scratch over the bounding box of the projector pixels they reach (a few pixels across),
  // spreads it by the projector's defocus, and keeps the non-zero sums in row-major order.
  // Bands are concatenated in order: the result does not depend on the thread count.
  constexpr int kBandRows = 16;
  const int bands = (camera.h + kBandRows - 1) / kBandRows;
  std::vector<Band> band(bands);
#pragma omp parallel
  {
    CellRows cells;
    std::vector<float> scratch, rows, spread, window(std::size_t(n) * n);
    std::vector<float> local;
#pragma omp for schedule(dynamic)
    for (int b = 0; b < bands; ++b) {
      const int y0 = b * kBandRows, y1 = std::min(camera.h, y0 + kBandRows);
      cell_rows(mapping, grid, y0 * m, (y1 - 1) * m + n, &cells);
      Band& out = band[b];
      out.count.assign(std::size_t(y1 - y0) * camera.w, 0);
      // About (window in projector pixels + 1)^2 weights per pixel; growing costs copies.
      const double across = (2 * margin + 1) / scale + 2 * dr;
      out.index.reserve(
          std::size_t(out.count.size() * std::min(256.0, (across + 1.5) * (across + 1.5))));
      out.weight.reserve(out.index.capacity());
      for (int y = y0; y < y1; ++y)
        for (int x = 0; x < camera.w; ++x) {
          const std::size_t n0 = out.index.size();
          // The response over the window's cells: separable per Gaussian.
          const std::vector<float>* tc = &core;
          if (varying) {
            local = cell_taps(psf.sigma_at(frame_radius(camera, x, y)), margin, m);
            tc = &local;
          }
          for (int ky = 0; ky < n; ++ky)
            for (int kx = 0; kx < n; ++kx) {
              float w = (*tc)[std::size_t(kx)] * (*tc)[std::size_t(ky)];
              if (halo)
                w = w_core * w + w_halo * halo_taps[std::size_t(kx)] * halo_taps[std::size_t(ky)];
              window[std::size_t(ky) * n + kx] = w;
            }
          // Cell c of the window row ky, column kx: (y * m + ky - v0) * gw + x * m + kx.
          auto first_cell = [&](int ky) {
            return std::size_t(y * m + ky - cells.v0) * gw + std::size_t(x) * m;
          };
          int bx0 = INT32_MAX, by0 = INT32_MAX, bx1 = -1, by1 = -1;
          for (int ky = 0; ky < n; ++ky) {
            const std::size_t c = first_cell(ky);
            for (std::uint32_t e = cells.start[c]; e < cells.start[c + n]; ++e) {
              const int px = static_cast<int>(cells.xy[e] & 0xffff);
              const int py = static_cast<int>(cells.xy[e] >> 16);
              bx0 = std::min(bx0, px);
              bx1 = std::max(bx1, px);
              by0 = std::min(by0, py);
              by1 = std::max(by1, py);
            }
          }
          if (bx1 < 0) continue;  // sees no projector pixel
          int bw = bx1 - bx0 + 1, bh = by1 - by0 + 1;
          scratch.assign(std::size_t(bw) * bh, 0.0f);
          for (int ky = 0; ky < n; ++ky) {
            const std::size_t c0 = first_cell(ky);
            for (int kx = 0; kx < n; ++kx) {
              const float w = window[std::size_t(ky) * n + kx];
              for (std::uint32_t e = cells.start[c0 + kx]; e < cells.start[c0 + kx + 1]; ++e) {
                const int px = static_cast<int>(cells.xy[e] & 0xffff) - bx0;
                const int py = static_cast<int>(cells.xy[e] >> 16) - by0;
                scratch[std::size_t(py) * bw + px] += w * cells.weight[e];
              }
            }
          }
          if (dr > 0) {
            // Light leaving projector pixel q reaches the pixel through the cells that see
            // q's neighbours: the weights spread by the defocus kernel (symmetric), kept
            // inside the projector.
            const int sx0 = std::max(0, bx0 - dr), sy0 = std::max(0, by0 - dr);
            const int sx1 = std::min(projector.w - 1, bx1 + dr),
                      sy1 = std::min(projector.h - 1, by1 + dr);
            const int sw = sx1 - sx0 + 1, sh = sy1 - sy0 + 1;
            rows.assign(std::size_t(sw) * bh, 0.0f);
            for (int j = 0; j < bh; ++j)
              for (int i = 0; i < bw; ++i) {
                const float v = scratch[std::size_t(j) * bw + i];
                if (v == 0) continue;
                for (int d = -dr; d <= dr; ++d) {
                  const int q = bx0 + i + d - sx0;
                  if (q >= 0 && q < sw)
                    rows[std::size_t(j) * sw + q] += v * float(defocus[std::size_t(d + dr)]);
                }
              }
            spread.assign(std::size_t(sw) * sh, 0.0f);
            for (int j = 0; j < bh; ++j)
              for (int d = -dr; d <= dr; ++d) {
                const int q = by0 + j + d - sy0;
                if (q < 0 || q >= sh) continue;
                const float t = float(defocus[std::size_t(d + dr)]);
                for (int i = 0; i < sw; ++i)
                  spread[std::size_t(q) * sw + i] += t * rows[std::size_t(j) * sw + i];
              }
            scratch.swap(spread);
            bx0 = sx0, by0 = sy0, bw = sw, bh = sh;
          }
          for (std::size_t i = 0; i < scratch.size(); ++i)
            if (scratch[i] > 1e-7f) {
              out.index.push_back(
                  static_cast<std::uint32_t>((by0 + i / bw) * projector.w + bx0 + i % bw));
              out.weight.push_back(scratch[i]);
            }
          out.count[std::size_t(y - y0) * camera.w + x] =
              static_cast<std::uint32_t>(out.index.size() - n0);
        }
    }
  }
  std::size_t total = 0;
  for (const Band& b : band) total += b.index.size();
  if (total >= UINT32_MAX)
    throw Error(
        "the camera model would need " + std::to_string(total) + " weights (more than 2^32)",
        "lower the camera resolution or the blur");
  start_.reserve(std::size_t(camera.w) * camera.h + 1);
  index_.reserve(total);
  weight_.reserve(total);
  start_.push_back(0);
  for (Band& b : band) {
    std::uint32_t s = start_.back();
    for (std::uint32_t c : b.count) start_.push_back(s += c);
    index_.insert(index_.end(), b.index.begin(), b.index.end());
    weight_.insert(weight_.end(), b.weight.begin(), b.weight.end());
    b = Band();
  }
}

double CameraOptics::weight_sum(int x, int y) const {
  const std::size_t p = std::size_t(y) * camera_.w + x;
  double s = 0;
  for (std::uint32_t e = start_[p]; e < start_[p + 1]; ++e) s += weight_[e];
  return s;
}

cv::Mat CameraOptics::image(const cv::Mat& projector_radiance) const {
  if (projector_radiance.type() != CV_32FC3 || projector_radiance.cols != projector_.w ||
      projector_radiance.rows != projector_.h || !projector_radiance.isContinuous())
    throw Error("internal: CameraOptics::image needs a continuous CV_32FC3 image at " +
                to_string(projector_));
  cv::Mat out(camera_.h, camera_.w, CV_32FC3);
  const float* src = projector_radiance.ptr<float>();
#pragma omp parallel for schedule(static)
  for (int y = 0; y < camera_.h; ++y) {
    float* row = out.ptr<float>(y);
    for (int x = 0; x < camera_.w; ++x) {
      const std::size_t p = std::size_t(y) * camera_.w + x;
      float r = 0, g = 0, b = 0;
      for (std::uint32_t e = start_[p]; e < start_[p + 1]; ++e) {
        const float* s = src + std::size_t(index_[e]) * 3;
        const float w = weight_[e];
        r += w * s[0];
        g += w * s[1];
        b += w * s[2];
      }
      row[3 * x] = r;
      row[3 * x + 1] = g;
      row[3 * x + 2] = b;
    }
  }
  return out;
}

namespace {

// The cache file: a magic, the key (the hash of everything the model depends on), the sizes and
// the three arrays, native byte order (a cache, not an exchange format).
constexpr char kOpticsMagic[8] = {'T', 'L', 'O', 'P', 'T', '0', '0', '1'};

std::string optics_key(const Mapping& mapping, const Psf& psf, double defocus_px) {
  std::string d;
  char b[64];
  auto put = [&](double v) {
    std::snprintf(b, sizeof b, "%.17g,", v);
    d += b;
  };
  d = "camera optics 1:";  // the model's version: a change to how it is built changes this
  for (int i = 0; i < 9; ++i) put(mapping.h(i / 3, i % 3)), put(mapping.h_inv(i / 3, i % 3));
  const Distortion& k = mapping.distortion;
  for (double v : {k.k1, k.k2, k.p1, k.p2}) put(v);
  for (int v : {mapping.projector.w, mapping.projector.h, mapping.camera.w, mapping.camera.h}) put(v);
  for (double v : {psf.sigma_px, psf.growth, psf.halo_weight, psf.halo_sigma_px, defocus_px}) put(v);
  return io::hash_bytes(d);
}

template <class T>
void append(std::string& out, const T* data, std::size_t n) {
  out.append(reinterpret_cast<const char*>(data), n * sizeof(T));
}

template <class T>
bool take(std::ifstream& in, T* data, std::size_t n) {
  return bool(in.read(reinterpret_cast<char*>(data), std::streamsize(n * sizeof(T))));
}

}  // namespace

CameraOptics CameraOptics::cached(const Mapping& mapping, const Psf& psf, double defocus_px,
                                  const std::filesystem::path& cache_dir) {
  if (cache_dir.empty()) return CameraOptics(mapping, psf, defocus_px);
  const std::string key = optics_key(mapping, psf, defocus_px);
  const std::filesystem::path path = cache_dir / ("optics-" + key.substr(7, 16) + ".bin");
  {
    std::ifstream in(path, std::ios::binary);
    char magic[8] = {}, stored[71] = {};
    std::uint64_t n[6] = {};
    if (in && take(in, magic, 8) && std::memcmp(magic, kOpticsMagic, 8) == 0 && take(in, stored, 71) &&
        key.compare(0, 71, stored, 71) == 0 && take(in, n, 6)) {
      CameraOptics o;
      o.camera_ = {int(n[0]), int(n[1])};
      o.projector_ = {int(n[2]), int(n[3])};
      o.cells_per_pixel_ = int(n[4]);
      const std::size_t pixels = std::size_t(o.camera_.w) * o.camera_.h;
      if (o.camera_ == mapping.camera && o.projector_ == mapping.projector && n[5] < (std::uint64_t(1) << 34)) {
        o.start_.resize(pixels + 1);
        o.index_.resize(n[5]);
        o.weight_.resize(n[5]);
        if (take(in, o.start_.data(), o.start_.size()) && take(in, o.index_.data(), o.index_.size()) &&
            take(in, o.weight_.data(), o.weight_.size()) && o.start_.back() == n[5] && in.peek() == EOF)
          return o;
      }
    }
  }
  // Missing, from another model or damaged: build and (re)write it.
  CameraOptics o(mapping, psf, defocus_px);
  std::string bytes(kOpticsMagic, 8);
  bytes += key.substr(0, 71);
  const std::uint64_t n[6] = {std::uint64_t(o.camera_.w), std::uint64_t(o.camera_.h), std::uint64_t(o.projector_.w),
                              std::uint64_t(o.projector_.h), std::uint64_t(o.cells_per_pixel_), o.index_.size()};
  append(bytes, n, 6);
  append(bytes, o.start_.data(), o.start_.size());
  append(bytes, o.index_.data(), o.index_.size());
  append(bytes, o.weight_.data(), o.weight_.size());
  try {
    std::filesystem::create_directories(cache_dir);
    io::write_file_atomic(path, bytes);
  } catch (const std::exception&) {
    // Only a cache: a folder that cannot be written costs the next process the build again.
  }
  return o;
}

}  // namespace tl::camera
