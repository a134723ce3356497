// Robust adaptive output controller, RAOC (thesis 6.8-6.9, THESIS_NOTES section 12).
//
// Design model (6.95): the first bending pole-zero pair
//     G(s) = (b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)          (PSD volts per control volt)
// in series with a fictitious filter V = p/(s + p) u (V: the DAC command; u: the synthesised
// control), plus a constant input disturbance d_i that gives integral action. In observer form
// (n = 3, relative degree 1):
//     x' = A x - a' y + b' u + [d_i, 0, 0]^T,   y = x1 (+ d_o),   A = upper shift,
//     a' = [a1 + p, a0 + p a1, p a0],   b' = p [b2, b1, b0],   theta = [b'; a'] (6 parameters).
// K-filters (Kreisselmeier / Krstic-Kanellakopoulos-Kokotovic), A0 = A - k e1^T Hurwitz with a
// triple pole at the observer frequency (Appendix A pattern: 1 kHz):
//     eta' = A0 eta + e3 y,  lambda' = A0 lambda + e3 u,
//     xi = -A0^3 eta,  Xi = -[A0^2 eta, A0 eta, eta],  v_j = A0^j lambda,
//     x_hat = xi + Xi a' + sum_j b'_j v_j.
// Output dynamics y' = xi_2 + omega^T theta + b'_2 u + d_i + eps_2 with the regressor
//     omega = [v_{2,2}, v_{1,2}, v_{0,2}, Xi_{2,1} - y, Xi_{2,2}, Xi_{2,3}].
// Control (6.59-6.72, 6.93-6.94), z1 = y - y_s:
//     alpha1 = -xi_2 - omega^T theta_hat - d_hat,
//     u = rho_hat alpha1 + alpha2,   alpha2 = -(kz1 + g^2/(4 eps1) + 1/(4 eps2)) z1 / b'_2min,
// adaptation by projection onto the bounds (6.69-6.71):
//     theta_hat' = Proj(Gamma omega z1),  rho_hat' = Proj(-gamma_rho z1 alpha1)  (sgn b'_2 = +1),
//     d_hat' = gamma_d z1   (the integral action; rho_hat d_hat is the integrator's share of u).
// Anti-windup (6.9.1): -rho_hat d_hat is kept within the output range, d_hat does not integrate
// further into a saturated direction, and u itself is limited to the output range, so that the
// command V (a first-order low-pass of u) never leaves it.
//
// Discretisation at the loop period T (stable at 60 kHz): the K-filters and the p-filter are
// linear with constant matrices and are advanced exactly (zero-order hold of y[k] and u[k] over
// the sample, e^{A0 T} by the matrix exponential); the adaptation laws use a fixed-step forward
// Euler step followed by the projection (clamping to the box), which is exact projection for
// box constraints. The output V[k+1] = e^{-pT} V[k] + (1 - e^{-pT}) u[k] is returned, so the
// present sample acts at once (like the other controllers' direct feedthrough).
//
// Units: y, y_s, z1 in PSD volts; u, V in control volts; a1 1/s; a0 1/s^2; b2 V/V; b1 V/V/s;
// b0 V/V/s^2; kz1 1/s; g V/s (bound on the unmodelled part of y'); eps1 V^2/s; eps2 s;
// gamma_theta_i theta_i-units^2 / (V^2 s); gamma_rho rho-units^2 / (V^2 s) with rho in s;
// gamma_d 1/s^2.
#pragma once
#include <Eigen/Dense>
#include <array>

#include "afm/control/controller.hpp"

namespace afm::control {

struct RaocRange {
  double nominal = 0, min = 0, max = 0;  // initial estimate and projection bounds
};

struct RaocParams {
  RaocRange a1, a0, b2, b1, b0;  // physical design-model parameters (see header comment)
  double p_hz = 1000.0;          // fictitious filter p/(s + p)
  double observer_hz = 1000.0;   // K-filter triple pole
  double kz1_per_s = 3141.6;     // damping gain kz1
  double g_V_per_s = 0.0;        // robust-term bound g (0: no alpha21 term)
  double eps1_V2_per_s = 3.0;    // robust-term design constants
  double eps2_s = 1e3;
  std::array<double, 6> gamma_theta{};  // adaptation gains of theta = [b'2, b'1, b'0, a'2, a'1, a'0]
  double gamma_rho = 0.0;
  double gamma_d = 0.0;  // integral gain of the disturbance estimate, 1/s^2
  bool adapt = true;     // false: estimates frozen at their nominal values

  Status Validate(const std::string& path, double dt_s) const;
  // JSON: {"a1": {"nominal", "min", "max"}, "a0": {...}, "b2": {...}, "b1": {...}, "b0": {...},
  //        "p_hz", "observer_hz", "kz1_per_s", "g_V_per_s", "eps1_V2_per_s", "eps2_s",
  //        "gamma_theta": [6 numbers], "gamma_rho", "gamma_d", "adapt"}
  static Result<RaocParams> FromJson(const Json& j, const std::string& path, double dt_s);
  Json ToJson() const;
};

// Measured characteristics of the instrument (6.9.1), in our signals' units.
struct RaocCharacteristics {
  double dc_gain_V_per_V = 0.3;  // Vz (control V) -> PSD (V), from approach/retract or the FRF
  double f_r1_hz = 380.0;        // first bending resonance
  double zeta_r1 = 0.02;         // its damping (only the nominal estimate; bounds below)
  double f_z1_hz = 430.0;        // the zero pair next to it
  double zeta_z1 = 0.02;
};

// Widths of the projection bounds (6.9.1 and the Appendix A pattern).
struct RaocBoundWidths {
  double freq_factor = 1.5;        // w_r1 and w_z1 each within [w / f, w f]
  double zeta_min = 0.001;         // damping of poles and zeros within [zeta_min, zeta_max]
  double zeta_max = 0.2;           //   (thesis: 0.1 % .. 20 %)
  double dc_gain_factor = 3.1623;  // DC gain within [G / f, G f]: an order of magnitude in all
  // b'_2 = p b2 sets the damping term's scale (alpha2 ~ 1 / b'_2min). Its lower bound is kept
  // close to the nominal (b2 / b2_low_factor) so that the nominal loop is not b2/b2min times
  // faster than designed; the upper bound follows the frequency and DC-gain widths.
  double b2_low_factor = 1.25;
};

// Tuning expressed relative to the first resonance. Pattern of Appendix A (380 Hz first mode):
// p = 1 kHz (2.63 f_r1), observer triple pole 1 kHz, kz1 = pi 1e3 1/s (1.3 w_r1) plus a robust term
// larger than kz1. Our defaults keep p = 2.63 f_r1 and the robust term equal to kz1, and were
// chosen by loop analysis of the frozen (linearised) controller on thesis-rig (docs/controllers.md):
// the observer at 1.8 f_r1 (684 Hz) instead of 2.63 f_r1 allows a faster loop for the same
// robustness; total damping rate 4 w_r1; integral ratio 0.5.
struct RaocTuning {
  double p_over_fr1 = 1000.0 / 380.0;       // fictitious filter frequency / f_r1
  double observer_over_fr1 = 1.8;           // K-filter triple pole / f_r1
  double rate_over_wr1 = 4.0;               // nominal z1 decay rate (kz1 + robust terms) b'2/b'2min / w_r1
  double robust_share = 0.5;                // fraction of the damping given by the g^2/(4 eps1) term
  double integral_ratio = 0.5;              // sqrt(gamma_d) / nominal rate
  double adaptation_rate_over_wr1 = 0.005;  // normalised adaptation speed / w_r1
  double y_ref_V = 0.05;                    // typical PSD excursion used to normalise the adaptation gains
  double g_over_wr1_V = 1.0;                // g = g_over_wr1_V * w_r1 (V/s): 1 V of unmodelled deflection per radian
};

// The thesis 6.9.1 parameter selection: a0 = w_r1^2, a1 = 2 zeta w_r1, b0 = G(0) a0,
// b2 = G(0) (w_r1 / w_z1)^2, b1 = 2 zeta_z w_z1 b2, with bounds from the widths; gains from the
// tuning (see docs/controllers.md for every formula). Returns the "raoc" JSON parameters.
Result<Json> RaocDesignFromCharacteristics(const RaocCharacteristics& c, const RaocBoundWidths& w = {}, const RaocTuning& t = {});
// The same under the spelling of the issue brief.
inline Result<Json> RaoCDesignFromCharacteristics(const RaocCharacteristics& c, const RaocBoundWidths& w = {}, const RaocTuning& t = {}) {
  return RaocDesignFromCharacteristics(c, w, t);
}

class RaocController final : public Controller {
 public:
  std::string name() const override { return "raoc"; }
  // Linearisation at the present estimates (theta_hat, rho_hat frozen; the d_hat integrator,
  // K-filters and p-filter included): exact for adapt = false and no saturation.
  Result<ControllerLti> Linearize() const override;
  std::vector<std::pair<std::string, double>> Internals() const override;

  struct Estimates {
    std::array<double, 6> theta;  // [b'2, b'1, b'0, a'2, a'1, a'0]
    double rho = 0, d = 0;
    // Physical parameters recovered from theta (p known): b2, b1, b0, a1, a0.
    double b2 = 0, b1 = 0, b0 = 0, a1 = 0, a0 = 0;
  };
  Estimates estimates() const;
  const std::array<double, 6>& theta_min() const { return th_min_; }
  const std::array<double, 6>& theta_max() const { return th_max_; }
  double rho_min() const { return rho_min_; }
  double rho_max() const { return rho_max_; }
  const RaocParams& design() const { return p_; }
  double last_z1() const { return z1_; }
  double last_u() const { return u_; }            // synthesised (fictitious) control, V
  double damping_gain() const { return kgain_; }  // alpha2 = -damping_gain z1

 protected:
  Status DoConfigure(JsonReader& r, const ControllerContext& ctx) override;
  void DoReset() override;
  void DoPreset(double u, double psd, double sp) override;
  void DoShift(double d) noexcept override;
  double Step(const Measurement& m) noexcept override;

 private:
  using V3 = Eigen::Vector3d;
  using M3 = Eigen::Matrix3d;
  double Alpha1WithoutD(double y, std::array<double, 6>* omega, double* xi2) const noexcept;
  RaocParams p_;
  double pw_ = 0, wo_ = 0;  // p and the observer frequency, rad/s
  M3 A0_, Phi_;             // scaled A0~ and e^{A0~ T} (see Configure)
  V3 Gam_, dc_;             // int_0^T e^{A0~ s} ds wo e3, fixed point per unit constant input
  double ap_ = 0;           // e^{-pT}
  double kgain_ = 0;
  std::array<double, 6> th_min_{}, th_max_{}, th0_{}, th_{};
  double rho_min_ = 0, rho_max_ = 0, rho0_ = 0, rho_ = 0;
  V3 eta_, lam_;
  double d_ = 0, v_ = 0, z1_ = 0, u_ = 0, alpha1_ = 0;
  std::array<double, 6> omega_{};
};

}  // namespace afm::control
