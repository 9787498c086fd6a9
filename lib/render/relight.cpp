#include "render/relight.h"

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <span>
#include <vector>

#include "io/atomic.h"
#include "util/error.h"

namespace tl::render {
namespace {

std::string size_string(int w, int h) {
  return std::to_string(w) + "x" + std::to_string(h);
}

bool has_extension(const fs::path& p, const char* ext) {
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), [](unsigned char c) { return std::tolower(c); });
  return e == ext;
}

void check_light_values(const exr::Image& image, const std::string& what) {
  for (std::size_t i = 0; i < image.pixels.size(); ++i) {
    const float v = image.pixels[i];
    if (!std::isfinite(v) || v < 0) {
      const std::size_t p = i / image.channels;
      throw Error(what + " has a " + (std::isfinite(v) ? "negative" : "non-finite") +
                      " value at pixel (" + std::to_string(p % image.width) + ", " +
                      std::to_string(p / image.width) + ")",
                  "project an image of non-negative, finite light values");
    }
  }
}

exr::Image read_png(const fs::path& path, PngDecode decode) {
  const cv::Mat m = cv::imread(path.string(), cv::IMREAD_UNCHANGED);
  if (m.empty())
    throw Error("cannot read " + quote(path.string()) + " as an image",
                "pass a PNG (8 or 16 bit) or an OpenEXR file");
  if (m.depth() != CV_8U && m.depth() != CV_16U)
    throw Error(quote(path.string()) + " is not an 8- or 16-bit image",
                "pass an 8- or 16-bit PNG, or an OpenEXR file for other values");
  const double white = m.depth() == CV_8U ? 255.0 : 65535.0;
  std::vector<double> lut(m.depth() == CV_8U ? 256 : 65536);
  for (std::size_t v = 0; v < lut.size(); ++v)
    lut[v] = decode == PngDecode::kSrgb ? srgb_to_linear(double(v) / white) : double(v) / white;
  exr::Image out(m.cols, m.rows, 3);
  const int ch = m.channels();
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x)
      for (int c = 0; c < 3; ++c) {
        // OpenCV stores colour as BGR(A); grey is one channel.
        const int src = ch == 1 ? 0 : 2 - c;
        const int v = m.depth() == CV_8U ? m.ptr<std::uint8_t>(y)[x * ch + src]
                                         : m.ptr<std::uint16_t>(y)[x * ch + src];
        out.at(x, y, c) = float(lut[v]);
      }
  return out;
}

// Points (index within the block of rows [y0, y0 + n)) where some channel of light is on.
std::vector<long> lit_points(const exr::Image& light, int y0, int n) {
  std::vector<long> lit;
  const long points = long(n) * light.width;
  const float* l = light.pixels.data() + std::size_t(y0) * light.width * 3;
  for (long p = 0; p < points; ++p)
    if (l[p * 3] != 0 || l[p * 3 + 1] != 0 || l[p * 3 + 2] != 0) lit.push_back(p);
  return lit;
}

// The responses of the `lit` points of the block starting at row y0, in the layout of
// Model::rows, in parallel. As there, the failure of the first point wins, so the message
// does not depend on thread timing, and no exception leaves the OpenMP region.
void lit_responses(const factor::Model& model, int y0, const std::vector<long>& lit,
                   std::vector<float>& rows) {
  const responses::Info& info = model.info();
  const std::size_t per_point = info.window() * 3;
  const std::span<float> out(rows);
  long first_failed = std::numeric_limits<long>::max();
  std::exception_ptr failure;
#pragma omp parallel for schedule(dynamic, 16)
  for (long i = 0; i < long(lit.size()); ++i) {
    const long p = lit[i];
    try {
      model.response(int(p % info.width), y0 + int(p / info.width),
                     out.subspan(std::size_t(p) * per_point, per_point));
    } catch (...) {
#pragma omp critical(tl_render_lit_responses)
      if (i < first_failed) {
        first_failed = i;
        failure = std::current_exception();
      }
    }
  }
  if (failure) std::rethrow_exception(failure);
}

}  // namespace

bool fit_from_string(const std::string& s, Fit* fit) {
  if (s == "crop")
    *fit = Fit::kCrop;
  else if (s == "resize")
    *fit = Fit::kResize;
  else
    return false;
  return true;
}

bool png_decode_from_string(const std::string& s, PngDecode* decode) {
  if (s == "srgb")
    *decode = PngDecode::kSrgb;
  else if (s == "linear")
    *decode = PngDecode::kLinear;
  else
    return false;
  return true;
}

std::string to_string(Fit fit) {
  return fit == Fit::kCrop ? "crop" : "resize";
}
std::string to_string(PngDecode d) {
  return d == PngDecode::kSrgb ? "srgb" : "linear";
}

double srgb_to_linear(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

double linear_to_srgb(double v) {
  return v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1 / 2.4) - 0.055;
}

exr::Image read_light(const fs::path& path, PngDecode png) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw Error("cannot read " + quote(path.string()) + ": no such file",
                "pass the image to project (PNG or OpenEXR)");
  exr::Image image;
  if (has_extension(path, ".exr")) {
    const exr::Image in = exr::read(path);
    image = exr::Image(in.width, in.height, 3);
    for (std::size_t p = 0; p < std::size_t(in.width) * in.height; ++p)
      for (int c = 0; c < 3; ++c)
        image.pixels[p * 3 + c] = in.pixels[p * in.channels + (in.channels == 1 ? 0 : c)];
  } else if (has_extension(path, ".png")) {
    image = read_png(path, png);
  } else {
    throw Error(quote(path.string()) + " is neither .png nor .exr",
                "pass the projected image as PNG (sRGB or linear) or OpenEXR (linear)");
  }
  check_light_values(image, quote(path.string()));
  return image;
}

exr::Image light_on_grid(const exr::Image& image, const responses::Info& info, Fit fit) {
  const Rect& roi = info.roi;
  exr::Image out(info.width, info.height, 3);
  if (fit == Fit::kCrop) {
    if (roi.x < 0 || roi.y < 0 || image.width < roi.x + roi.w || image.height < roi.y + roi.h)
      throw Error("the " + size_string(image.width, image.height) +
                      " image does not contain the sample's ROI " + std::to_string(roi.x) + "," +
                      std::to_string(roi.y) + "," + std::to_string(roi.w) + "," +
                      std::to_string(roi.h) + " (projector pixels)",
                  "pass an image at projector resolution, or --fit resize to scale it onto the "
                  "sample");
    for (int y = 0; y < info.height; ++y)
      for (int x = 0; x < info.width; ++x)
        for (int c = 0; c < 3; ++c) out.at(x, y, c) = image.at(roi.x + x, roi.y + y, c);
    return out;
  }
  const cv::Mat src(image.height, image.width, CV_32FC3, const_cast<float*>(image.pixels.data()));
  cv::Mat dst(info.height, info.width, CV_32FC3, out.pixels.data());
  cv::resize(src, dst, dst.size(), 0, 0, cv::INTER_AREA);
  return out;
}

exr::Image relight(const factor::Model& model, const exr::Image& light, const RelightOptions& opt,
                   const Progress& progress) {
  const responses::Info& info = model.info();
  if (light.width != info.width || light.height != info.height || light.channels != 3)
    throw Error("internal: light of " + size_string(light.width, light.height) + " for a grid of " +
                size_string(info.width, info.height));
  check_light_values(light, "the projected light");
  const int W = info.width, H = info.height, K = info.kernel_size, h = K / 2;
  const std::size_t per_point = info.window() * 3;
  const int block = int(std::clamp<std::size_t>(
      opt.block_bytes / (info.row_floats() * sizeof(float)), 1, std::size_t(H)));
  std::vector<double> lo(std::size_t(W) * H * 3, 0.0);
  std::vector<float> rows;
  for (int y0 = 0; y0 < H; y0 += block) {
    const int n = std::min(block, H - y0);
    const std::vector<long> lit = lit_points(light, y0, n);
    if (lit.empty()) {
      report(progress, double(y0 + n) / H, "relighting");
      continue;  // unlit rows add nothing; skip evaluating the model there
    }
    rows.resize(info.row_floats() * n);
    // A sparse image (dots, a logo on black) needs only its lit points' responses; unlit
    // points are never read below, so what their part of `rows` holds does not matter.
    if (lit.size() * 2 < std::size_t(n) * W)
      lit_responses(model, y0, lit, rows);
    else
      model.rows(y0, n, rows);
    const int out0 = std::max(0, y0 - h), out1 = std::min(H, y0 + n + h);
    // Each output row is one thread's: sums run over ys, xs, dx ascending whatever the
    // threads and block size, so the result is the same bytes.
#pragma omp parallel for schedule(dynamic)
    for (int yo = out0; yo < out1; ++yo) {
      double* out_row = lo.data() + std::size_t(yo) * W * 3;
      for (int ys = std::max(y0, yo - h); ys < std::min(y0 + n, yo + h + 1); ++ys) {
        const int dy = yo - ys;
        for (int xs = 0; xs < W; ++xs) {
          const float* li = &light.pixels[(std::size_t(ys) * W + xs) * 3];
          if (li[0] == 0 && li[1] == 0 && li[2] == 0) continue;
          const float* r = rows.data() + (std::size_t(ys - y0) * W + xs) * per_point;
          for (int dx = std::max(-h, -xs); dx <= std::min(h, W - 1 - xs); ++dx) {
            const float* rd = r + responses::window_index(K, dx, dy, 0);
            double* o = out_row + std::size_t(xs + dx) * 3;
            for (int c = 0; c < 3; ++c) o[c] += double(li[c]) * double(rd[c]);
          }
        }
      }
    }
    report(progress, double(y0 + n) / H, "relighting");
  }
  exr::Image out(W, H, 3);
  std::transform(lo.begin(), lo.end(), out.pixels.begin(), [](double v) { return float(v); });
  return out;
}

Comparison compare(const exr::Image& a, const exr::Image& b) {
  if (a.width != b.width || a.height != b.height || a.channels != b.channels)
    throw Error("cannot compare a " + size_string(a.width, a.height) + " image of " +
                    std::to_string(a.channels) + " channels with a " +
                    size_string(b.width, b.height) + " image of " + std::to_string(b.channels),
                "compare renderings of the same sample grid");
  double err = 0, ref = 0;
  Comparison c;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const double d = double(a.pixels[i]) - double(b.pixels[i]);
    err += d * d;
    ref += double(b.pixels[i]) * b.pixels[i];
    c.peak = std::max(c.peak, double(b.pixels[i]));
  }
  if (!(ref > 0))
    throw Error("the reference image is black", "compare with a rendering of a lit sample");
  c.relative_error = std::sqrt(err / ref);
  c.rmse = std::sqrt(err / double(a.pixels.size()));
  return c;
}

double quantile(std::vector<float> values, double q) {
  if (values.empty()) return 0;
  const std::size_t k = std::min(values.size() - 1, std::size_t(q * double(values.size())));
  std::nth_element(values.begin(), values.begin() + std::ptrdiff_t(k), values.end());
  return values[k];
}

double preview_white(const exr::Image& image) {
  const double white = quantile(image.pixels, 0.995);
  return white > 0 ? white : 1;
}

cv::Mat preview_image(const exr::Image& image, double white) {
  if (!(white > 0)) white = preview_white(image);
  cv::Mat m(image.height, image.width, image.channels == 1 ? CV_8UC1 : CV_8UC3);
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      for (int c = 0; c < image.channels; ++c) {
        const double v = std::clamp(double(image.at(x, y, c)) / white, 0.0, 1.0);
        const int dst = image.channels == 1 ? 0 : 2 - c;  // BGR
        m.ptr<std::uint8_t>(y)[x * image.channels + dst] =
            std::uint8_t(std::lround(255 * linear_to_srgb(v)));
      }
  return m;
}

void write_png(const fs::path& path, const cv::Mat& image) {
  std::vector<unsigned char> png;
  if (!cv::imencode(".png", image, png))
    throw Error("OpenCV could not encode " + quote(path.string()) + " as PNG");
  io::write_file_atomic(path,
                        std::string_view(reinterpret_cast<const char*>(png.data()), png.size()));
}

void write_preview(const fs::path& path, const exr::Image& image, double white) {
  write_png(path, preview_image(image, white));
}

}  // namespace tl::render
