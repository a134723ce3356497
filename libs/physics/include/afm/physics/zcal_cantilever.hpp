// A piezoresistive cantilever on the scanner, used as an accelerometer for the full-range
// vertical calibration (thesis Ch. 3, 3.2; THESIS_NOTES section 13). Far from any sample its tip
// deflection relative to its base, q (m, positive away from the sample), obeys (3.1)
//   q'' + (w_c / Q) q' + w_c^2 q = -(z_p'' + s g)
// with z_p the scanner's extension at the cantilever's base (m) and s = +1 or -1 the mounting
// orientation (the thesis: flip the cantilever to calibrate its sensitivity with gravity, 3.2).
// For z_p = A sin(w t), w << w_c: |q| = A (w / w_c)^2 (3.2); gravity adds the static deflection
// -s g / w_c^2. The Wheatstone bridge reads V = S q + offset + noise (3.11-3.12), S in V per metre
// of deflection; the noise is white, stated as a deflection density (m / sqrt(Hz)), which the
// Johnson noise of the piezoresistor dominates below resonance (3.4-3.13: "thermomechanical noise
// is seldom the dominant noise source").
//
// Defaults: the thesis's design example (3.2): Lc = 600 um, w = 50 um, t = 0.2 um, f_c = 785 Hz,
// 2.9 nm RMS of deflection noise in 100-400 Hz (3.13), i.e. 2.9 nm / sqrt(300 Hz) = 1.67e-10
// m / sqrt(Hz); Q = 5 ("typically Qc > 5"); S = 73 V/m from (3.11)-(3.12) with a 5 V bridge bias,
// pi_L = 4.5e-10 1/Pa, E = 169 GPa and a 100 um leg: dR/R = 3 pi_L E t (Lc - L_leg / 2) / (2 Lc^3)
// = 58 per metre of deflection, V = V_B / 4 dR/R. Not modelled: the offsets of the base from the
// scanner's axis and the bending angle (3.3: 0.4 % + 0.4 % + 0.2 % + 0.3 % of the full range),
// 1/f (Hooge) noise, the bridge's drift.
#pragma once
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

// Profile section "zcal": {"f_c_hz", "q", "sensitivity_V_per_m", "noise_m_per_sqrt_hz",
// "orientation" (+1 | -1), "offset_V"}, all optional (the defaults above).
struct ZCalCantileverParams {
  double f_c_hz = 785.0;                   // (0, 1e6) Hz
  double q = 5.0;                          // [0.5, 1e5]
  double sensitivity_V_per_m = 73.0;       // (0, 1e9] V/m
  double noise_m_per_sqrt_hz = 1.674e-10;  // [0, 1e-6] m / sqrt(Hz)
  double orientation = 1.0;                // +1 or -1
  double offset_V = 0.0;                   // [-10, 10] V
  static constexpr double kGravity_m_s2 = 9.80665;
  Status Validate() const;
  static Result<ZCalCantileverParams> FromJson(const Json& j, const std::string& path);
};

class ZCalCantilever {
 public:
  // dt_s: the plant's sample period (s); the base moves linearly from the previous step's z_p to
  // this step's over each period (a smooth scanner motion, one sample behind the command).
  static Result<ZCalCantilever> Create(const ZCalCantileverParams& p, double dt_s);
  void Reset(uint64_t seed);
  // At rest with the base at z_p (m): q = -s g / w_c^2.
  void SetSteadyState(double z_p_m);
  // The bridge voltage at the end of the period over which the base is at z_p_m (V). Real-time safe.
  double Step(double z_p_m) noexcept;
  double deflection_m() const { return q_; }  // the last step's q (m), noise-free
  const ZCalCantileverParams& params() const { return p_; }

 private:
  ZCalCantileverParams p_;
  signal::LtiStepper h_;  // z_p -> q + s g / w_c^2: -s^2 / (s^2 + (w_c / Q) s + w_c^2)
  double q_static_ = 0, q_ = 0, noise_sigma_V_ = 0;
  Rng rng_;
};

}  // namespace afm::physics
