#pragma once
// The classical dipole diffusion profile of a homogeneous material (Jensen et al. 2001).
//
// For reduced scattering sigma_s', absorption sigma_a (both per mm) and relative index eta:
//   sigma_t' = sigma_a + sigma_s',  alpha' = sigma_s' / sigma_t',
//   sigma_tr = sqrt(3 sigma_a sigma_t'),
//   F_dr = -1.440/eta^2 + 0.710/eta + 0.668 + 0.0636 eta,  A = (1 + F_dr) / (1 - F_dr),
//   z_r = 1/sigma_t',  z_v = z_r (1 + 4A/3),  d_{r,v} = sqrt(r^2 + z_{r,v}^2),
//   R(r) = alpha'/(4 pi) [ z_r (sigma_tr d_r + 1) e^{-sigma_tr d_r} / d_r^3
//                        + z_v (sigma_tr d_v + 1) e^{-sigma_tr d_v} / d_v^3 ]   [1/mm^2]
// and its integral over the plane, the total diffuse reflectance,
//   R_total = alpha'/2 (1 + e^{-4/3 A sqrt(3(1 - alpha'))}) e^{-sqrt(3(1 - alpha'))}.

namespace tl::sim {

struct Optical {
  double sigma_a = 0;        // absorption, per mm
  double sigma_s_prime = 0;  // reduced scattering, per mm
  double eta = 1.3;          // relative index of refraction
};

class Dipole {
 public:
  explicit Dipole(const Optical& o);
  // Diffuse reflectance at distance r (mm) from the point of incidence, per mm^2.
  double profile(double r_mm) const;
  // The closed-form integral of profile() over the plane.
  double total_reflectance() const;
  double sigma_tr() const { return sigma_tr_; }
  double reduced_albedo() const { return alpha_; }

 private:
  double alpha_, sigma_tr_, z_r_, z_v_, a_;
};

}  // namespace tl::sim
