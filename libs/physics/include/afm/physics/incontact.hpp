// In-contact Vz -> PSD dynamics and pole-zero flipping (thesis 4.6.1, Eq. 4.1-4.7, Fig. 4-5/4-6).
//
// Reduced model (first scanner bending mode, quasi-static extension, static cantilever):
//   input Vz in CONTROL volts (the DAC side of the x20 amplifier, whose dynamics are left out);
//   kz > 0: a positive Vz moves the holder away from the sample, so the DC gain is negative, the
//   thesis's (-kz Vz);
//   holder vertical motion      z_h(s) = kz Vz + kzb G(s) Vz          (m, positive away from the
//                                                                       sample)
//   holder tilt along the cantilever axis  th(s) = kth G(s) Vz          (rad, dz/dx along +x)
//   G(s) = w^2 / (s^2 + 2 zeta w s + w^2),  w = 2 pi f_bend (the first bending mode);
//   vertical motion under the tip (tip at x_tip from the holder's axis, along the cantilever)
//                               z_t = z_h + x_tip th;
//   cantilever deflection in contact (springs kc, ks in series, static):
//                               w = -r z_t,   r = ks / (ks + kc) = k / (1 + k),  k = ks / kc
//   (w > 0 bends the free end away from the sample); the optical lever reads the slope at the
//   free end, holder tilt plus the static end slope of an end-loaded cantilever:
//                               y = S (th + 3 w / (2 Lc))                (PSD volts).
// Collecting terms gives the thesis's form (Eq. 4.7)
//   y = [(b2 s^2 + b1 s + b0) / (s^2 + a1 s + a0)] (-kz Vz),
//   a1 = 2 zeta w, a0 = w^2, b2 = g, b1 = g a1, b0 = g a0 (1 + rho),
//   g = 3 r S / (2 Lc),  rho(r) = (kzb + x_tip kth) / kz - 2 Lc kth / (3 r kz).
// Poles: independent of k. Zeros: w_z = w sqrt(1 + rho), zeta_z = zeta / sqrt(1 + rho) when
// 1 + rho > 0; rho > 0 puts the zeros above the poles (pole-then-zero), rho < 0 below
// (zero-then-pole: pole-zero flipping), rho = 0 cancels the mode (it vanishes from the
// response). rho grows monotonically with r, so the flip happens at one ratio
//   k* : r* = 2 Lc kth / (3 (kzb + x_tip kth))   (kzb = 0: x_tip = 2 Lc (1 + k*) / (3 k*)),
// the same for every bending mode of a rigid holder when kzb = 0 (they all tilt the same
// cantilever), as in Fig. 4-6. For 1 + rho < 0 the zeros are real, one in the right half plane, and the DC gain has
// changed sign: with the thesis constants below this happens for k < 0.88 (outside the thesis's
// range, which goes down to 1 < k < 2).
// DC gains: contact force per volt  F/Vz = kc r (kz + kzb + x_tip kth) = (kc ks/(kc + ks)) z_t/Vz,
// limited by kc for k >> 1 and by ks for k << 1 (thesis 4.6.1); PSD
//   y/Vz(0) = -S [3 r (kz + kzb + x_tip kth) / (2 Lc) - kth].
//
// Model constants (InContactParams::ThesisDefault, from InContactTargets):
//   f_bend 380 Hz, zeta 0.02 (as profiles/thesis-rig.json), kz 131 nm per control volt, kzb = 0
//   (holder point on the tube axis; the geometry model gives 5e-13 m per electrode volt), Lc 350 um,
//   kc 0.038 N/m
//   (Appendix A cantilever A), and three targets:
//   - crossover k* = 4 (thesis 4.6.1: "for some value (k ~ 4), there is pole-zero cancelation")
//     -> x_tip = 2 Lc (1 + k*)/(3 k*) = 292 um;
//   - zeros at 430 Hz on a rigid sample (k -> inf; the thesis's 6.9.2 benchmark plant, and the
//     ~420 Hz zero identified on silicon in 6.5) -> rho(1) = (430/380)^2 - 1 = 0.280 ->
//     kth = rho(1) k* 3 kz / (2 Lc) = 6.3e-4 rad per control volt;
//   - DC gain 0.3 PSD volts per control volt on a rigid sample (thesis 6.5, thesis-rig profile)
//     -> S = 0.3 / (3 kz (1 + rho(1)) / (2 Lc)) = 417 V/rad.
// CAVEAT (a deviation we cannot resolve from the thesis): kth is an EFFECTIVE coupling. The
// thesis's own estimate of the holder tilt from Vz (3.3: 2e-5 rad over the 5 um range, i.e.
// 5.2e-7 rad per control volt; the geometry model gives 4.4e-7) is about 1200 times smaller, and
// with it the zeros move by only ~0.01 % - invisible. Visible flipping in this model structure
// needs the tilt term to be comparable to the deflection term, so kth lumps whatever else the
// thesis's full model feeds into the PSD from the bending mode (holder-slope couplings k_xsh,
// spot motion). Taken literally, kth would tilt the PSD out of contact by S kth = 0.26 V per
// control volt and move the tip by x_tip kth = 1.4 kz; use it only for in-contact dynamics.
//
// Full-order version (FullOrderInContactResponse, for plots): every mode of a ScannerModal -
// bending modes for the tilt th_m = -theta_y,m (cantilever along +x), scaled by one factor so
// that the dominant first bending mode's Vz tilt equals kth above; all modes for z_h (from the
// z row) - and the cantilever's first flexural mode (SDOF, base-excited, in contact):
//   m w'' + c w' + (kc + ks) w = -ks z_t - m z_t'',   m = kc / wc^2,  c = 2 zeta_c kc / wc,
//   W(s) = -(k + s^2/wc^2) / (s^2/wc^2 + 2 zeta_c s / wc + 1 + k) Z_t(s),
// so the cantilever mode stiffens to wc sqrt(1 + k) in contact (a point-mass approximation; the
// exact pinned-end limit is 4.4 wc). Scanner inputs in electrode volts = control volts times
// electrode_volts_per_control_volt (20).
#pragma once
#include <complex>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/scanner.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

struct InContactParams {
  double bend_f_hz = 380.0;      // first bending mode, Hz, (0, 1e6]
  double bend_zeta = 0.02;       // its damping ratio, [0, 5]
  double kz_m_per_V = 131e-9;    // static vertical holder motion per control volt, (0, 1e-3]
  double bend_kz_m_per_V = 0.0;  // bending mode's vertical holder motion, [-1e-3, 1e-3]
  // Effective tilt per control volt (see CAVEAT), [-1, 1]: rho(1) k* 3 kz / (2 Lc) = 6.30e-4.
  double k_theta_rad_per_V = ((430.0 / 380.0) * (430.0 / 380.0) - 1.0) * 4.0 * 3.0 * 131e-9 / (2.0 * 350e-6);
  double tip_offset_m = 2.0 * 350e-6 * 5.0 / 12.0;  // x_tip = 2 Lc (1 + k*)/(3 k*) = 292 um, [-0.1, 0.1]
  double cantilever_length_m = 350e-6;              // Lc, (0, 0.01]
  double kc_n_per_m = 0.038;                        // cantilever stiffness, (0, 1e3]
  // Optical lever sensitivity S, V/rad, (0, 1e7]: 0.3 / (3 kz (430/380)^2 / (2 Lc)) = 417.
  double psd_V_per_rad = 0.3 / (3.0 * 131e-9 * (430.0 / 380.0) * (430.0 / 380.0) / (2.0 * 350e-6));
  double cantilever_f_hz = 11.5e3;                             // free first flexural mode (full order), (0, 1e8]
  double cantilever_zeta = 0.03;                               // its damping ratio (full order), [0, 5]
  double electrode_volts_per_control_volt = kHvAmplifierGain;  // full order, (0, 1e4]

  // The thesis constants: InContactParamsFromTargets(InContactTargets{}) (equal to the member
  // defaults above).
  static InContactParams ThesisDefault();
  Status Validate() const;
  // All fields optional (defaults: ThesisDefault()); unknown fields rejected.
  static Result<InContactParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

// Targets from which the model constants are derived (InContactParams::FromTargets).
struct InContactTargets {
  double bend_f_hz = 380.0, bend_zeta = 0.02;
  double kz_m_per_V = 131e-9;
  double cantilever_length_m = 350e-6, kc_n_per_m = 0.038;
  double crossover_ratio = 4.0;        // k* where zeros cancel the poles, (0, 1e6]
  double rigid_zero_hz = 430.0;        // zero frequency for k -> inf, > 0
  double rigid_dc_gain_V_per_V = 0.3;  // |PSD DC gain| for k -> inf, PSD V per control V, > 0
};
Result<InContactParams> InContactParamsFromTargets(const InContactTargets& t);

// `base` with the scanner-derived constants taken from a ScannerModal: bend_f_hz, bend_zeta and
// bend_kz_m_per_V from the dominant first bending mode (ScannerModal::DominantMode for
// Vz -> theta_y), kz_m_per_V from the static Vz -> z of all other modes, per control volt
// (times base.electrode_volts_per_control_volt). The effective tilt, x_tip, Lc, kc and S stay.
Result<InContactParams> InContactParamsForScanner(const ScannerModal& scanner, const InContactParams& base);

// The reduced model at one stiffness ratio.
struct InContactReduced {
  double ratio = 0;       // k = ks / kc
  double r = 0;           // ks / (ks + kc)
  double kz_m_per_V = 0;  // the kz in (-kz Vz)
  // Thesis Eq. 4.7 coefficients (s in rad/s; b in PSD volts per metre of kz Vz).
  double b2 = 0, b1 = 0, b0 = 0, a1 = 0, a0 = 0;
  double rho = 0;          // b0 / (b2 a0) - 1
  signal::ModalPair pole;  // independent of the ratio
  bool zeros_complex = true;
  signal::ModalPair zero;              // valid when zeros_complex
  std::complex<double> zero_roots[2];  // the two zeros, rad/s (complex or real)
  double zero_to_pole_ratio = 0;       // w_z / w_p when zeros_complex, else NaN
  double dc_gain_V_per_V = 0;          // PSD volts per control volt
  double dc_force_n_per_V = 0;         // contact force per control volt, N/V
  // Vz (control volts) -> PSD (volts).
  std::complex<double> Response(double f_hz) const;
  // As a ModalTf (gain = DC gain; real zeros as signed real_zeros_hz, negative = RHP). Fails when
  // the DC gain is zero (a zero at the origin).
  Result<signal::ModalTf> ToModalTf() const;
};
Result<InContactReduced> ReduceInContact(const InContactParams& p, double ratio);

// Full-order Vz (control volts) -> PSD (volts) frequency response (header comment).
Result<std::vector<std::complex<double>>> FullOrderInContactResponse(const ScannerModal& scanner, const InContactParams& p, double ratio,
                                                                     const std::vector<double>& f_hz);

}  // namespace afm::physics
