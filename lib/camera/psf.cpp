#include "camera/psf.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>

#include "util/format.h"

namespace tl::camera {

namespace {

constexpr double kPi = 3.14159265358979323846;

double phi(double z) {
  return std::exp(-z * z / 2) / std::sqrt(2 * kPi);
}
double cdf(double z) {
  return 0.5 * std::erfc(-z / std::sqrt(2.0));
}

}  // namespace

double Psf::reach_sigma() const {
  return std::max({sigma_px, sigma_at(1), halo_weight > 0 ? halo_sigma_px : 0.0});
}

bool Psf::IsValid(std::string* error) const {
  auto fail = [&](std::string m) {
    if (error) *error = std::move(m);
    return false;
  };
  if (!(std::isfinite(sigma_px) && sigma_px >= 0 && sigma_px <= 5))
    return fail("the PSF core sigma is " + format_number(sigma_px) +
                "; it must be in [0, 5] pixels");
  if (!(std::isfinite(growth) && growth >= -0.5 && growth <= 2))
    return fail("the PSF growth is " + format_number(growth) + "; it must be in [-0.5, 2]");
  if (!(std::isfinite(halo_weight) && halo_weight >= 0 && halo_weight <= 0.5))
    return fail("the PSF halo weight is " + format_number(halo_weight) +
                "; it must be in [0, 0.5]");
  if (!(std::isfinite(halo_sigma_px) && halo_sigma_px >= 0 && halo_sigma_px <= 8))
    return fail("the PSF halo sigma is " + format_number(halo_sigma_px) +
                "; it must be in [0, 8] pixels");
  if (halo_weight > 0 && !(halo_sigma_px > sigma_at(0) && halo_sigma_px > sigma_at(1)))
    return fail("the PSF halo (sigma " + format_number(halo_sigma_px) +
                " px) must be wider than the core (" +
                format_number(std::max(sigma_at(0), sigma_at(1))) + " px)");
  return true;
}

double pixel_response_integral(double a, double b, double sigma) {
  if (sigma <= 0) return std::max(0.0, std::min(b, 0.5) - std::max(a, -0.5));
  // With F the truncated normal's CDF, the response density is p(t) = F((t + 1/2) / sigma) -
  // F((t - 1/2) / sigma), and an antiderivative of F(z) is psi below.
  constexpr double T = kPsfCutSigmas;
  const double z_norm = cdf(T) - cdf(-T);
  // Integral of (Phi(z) - Phi(-T)) / z_norm from -T to z, for z in [-T, T].
  const auto inner = [&](double z) {
    return ((z * cdf(z) + phi(z)) - (-T * cdf(-T) + phi(T)) - cdf(-T) * (z + T)) / z_norm;
  };
  const auto psi = [&](double z) {
    if (z <= -T) return 0.0;
    if (z >= T) return inner(T) + (z - T);
    return inner(z);
  };
  auto anti = [&](double t) { return psi((t + 0.5) / sigma) - psi((t - 0.5) / sigma); };
  return sigma * (anti(b) - anti(a));
}

std::vector<double> window_taps(double sigma, int margin, int cells) {
  const int n = (2 * margin + 1) * cells;
  std::vector<double> t(static_cast<std::size_t>(n));
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    const double a = -0.5 - margin + double(k) / cells;
    sum += t[std::size_t(k)] = pixel_response_integral(a, a + 1.0 / cells, sigma);
  }
  for (double& v : t) v /= sum;
  return t;
}

double cut_variance(double sigma) {
  constexpr double T = kPsfCutSigmas;
  return sigma * sigma * (1 - 2 * T * phi(T) / (cdf(T) - cdf(-T)));
}

double psf_width(const Psf& psf, double r) {
  const double w = psf.halo_weight;
  return std::sqrt((1 - w) * cut_variance(psf.sigma_at(r)) + w * cut_variance(psf.halo_sigma_px));
}

double system_width(const Psf& psf, double defocus_px, double scale, double r) {
  const double camera = psf_width(psf, r);
  const double projector = std::sqrt(cut_variance(defocus_px)) * scale;
  return std::sqrt(camera * camera + projector * projector);
}

double frame_radius(Size size, double x, double y) {
  const double cx = (size.w - 1) / 2.0, cy = (size.h - 1) / 2.0;
  const double half_diagonal = std::max(1e-9, std::hypot(size.w / 2.0, size.h / 2.0));
  return std::hypot(x - cx, y - cy) / half_diagonal;
}

std::vector<double> defocus_taps(double sigma) {
  if (!(sigma > 0)) return {1.0};
  const int n = int(std::ceil(kPsfCutSigmas * sigma - 1e-12));
  std::vector<double> t(std::size_t(2 * n + 1));
  double sum = 0;
  for (int k = -n; k <= n; ++k)
    sum += t[std::size_t(k + n)] = pixel_response_integral(k - 0.5, k + 0.5, sigma);
  for (double& v : t) v /= sum;
  return t;
}

cv::Mat apply_defocus(const cv::Mat& light, double sigma) {
  if (!(sigma > 0)) return light;
  const std::vector<double> t = defocus_taps(sigma);
  const cv::Mat kernel(int(t.size()), 1, CV_64F, const_cast<double*>(t.data()));
  cv::Mat out;
  cv::sepFilter2D(light, out, -1, kernel, kernel, cv::Point(-1, -1), 0, cv::BORDER_CONSTANT);
  return out;
}

}  // namespace tl::camera
