#include "sim/dipole.h"

#include <cmath>
#include <numbers>

namespace tl::sim {

Dipole::Dipole(const Optical& o) {
  const double sigma_t = o.sigma_a + o.sigma_s_prime;
  alpha_ = o.sigma_s_prime / sigma_t;
  sigma_tr_ = std::sqrt(3 * o.sigma_a * sigma_t);
  const double e = o.eta;
  const double fdr = -1.440 / (e * e) + 0.710 / e + 0.668 + 0.0636 * e;
  a_ = (1 + fdr) / (1 - fdr);
  z_r_ = 1 / sigma_t;
  z_v_ = z_r_ * (1 + 4 * a_ / 3);
}

double Dipole::profile(double r) const {
  const double dr = std::sqrt(r * r + z_r_ * z_r_), dv = std::sqrt(r * r + z_v_ * z_v_);
  const double real = z_r_ * (sigma_tr_ * dr + 1) * std::exp(-sigma_tr_ * dr) / (dr * dr * dr);
  const double virt = z_v_ * (sigma_tr_ * dv + 1) * std::exp(-sigma_tr_ * dv) / (dv * dv * dv);
  return alpha_ / (4 * std::numbers::pi) * (real + virt);
}

double Dipole::total_reflectance() const {
  const double s = std::sqrt(3 * (1 - alpha_));
  return alpha_ / 2 * (1 + std::exp(-4.0 / 3.0 * a_ * s)) * std::exp(-s);
}

}  // namespace tl::sim
