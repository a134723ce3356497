// What the photodiode sees of the scanner out of contact (thesis 2.3, 4.2, 6.5 step 1;
// THESIS_NOTES sections 1, 3, 10): the modal plant's "air" path. In contact the deflection path
// G(s) of the modal plant holds the scanner's modes; out of contact the cantilever is free and
// its base rides on the scanner, so the PSD reads the holder's tilt and the lever's own response
// to the base motion. The physical plant has the same path from its parts (physical_plant.hpp:
// the eccentric scanner's theta_y, the cantilever modes driven by u_b and th_b); this is its
// reduced form for a plant that is given as a transfer function.
//
// Model (SI; input u = the control volts after the plant's input-side effects; the scanner's z
// follows them through the Z amplifier, whose two 2nd-order sections the modal plant otherwise
// holds only inside G(s); thesis 6.9.2, THESIS_NOTES 1: 8 kHz, zeta 0.707):
//     z(s) = k_zp A(s)^2 u(s),  A = w_a^2 / (s^2 + 2 zeta_a w_a s + w_a^2)                  (m)
// (without A the held DAC steps would jerk the base and ring the free lever every sample).
//   holder tilt, first bending mode (the eccentric bore makes Vz bend the tube, thesis 2.3 / 3.3):
//     th_b(s) = share * tilt * w_b^2 / (s^2 + 2 zeta_b w_b s + w_b^2) * z(s)              (rad)
//   the free lever's tip deflection relative to its base (first clamped-free mode; positive in
//   the sense that raises the PSD in contact), driven by the base's translation z (towards the
//   sample) and rotation th_b (raising the free end):
//     q(s) = H_c(s) (Gamma_u z(s) - Gamma_th L th_b(s)),  H_c = s^2 / (s^2 + 2 zeta_c w_c s + w_c^2) (m)
//     Gamma_u = int(phi) / int(phi^2) = 1.5660, Gamma_th = int(x phi) / (L int(phi^2)) = 1.1377
//     (phi the first clamped-free mode shape with phi(L) = 1: Euler-Bernoulli, cantilever.hpp)
//   optical lever (the PSD reads the slope at the free end, 1.3765 / L per metre of tip
//   deflection for this mode, so S_rad = S_m L / 1.3765 volts per radian):
//     psd_air = S_rad th_b + S_m q                                                          (V)
//   with S_m the plant's PSD volts per metre of deflection (gain / k_zp). Below w_c the lever
//   follows its base (q ~ -(w/w_c)^2 Gamma_u z) and the PSD sees the tilt: a peak at the first
//   bending resonance w_b, the thesis's w_r1 (6.5 step 1: "in air, excite bending, find w_r1");
//   towards w_c the base acceleration term rises as w^2 and peaks at the lever's resonance.
//
// Size of the coupling (the defaults; thesis-rig-air): tilt -4 rad per metre of z is the thesis's
// eccentric coupling, 2e-5 rad of bending over 5 um of vertical motion (3.3; sign: a bore shifted
// towards +x, as ScannerModal::ThesisDefault), of which the first bending mode carries the share
// 0.9 (ThesisDefault's slope share); the Appendix A lever (350 um, 11.5 kHz, zeta 0.03 as the
// thesis-rig G(s)). On thesis-rig (S_m = 2.29 mV/nm, k_zp 131 nm/V): S_rad = 582 V/rad, the static
// tilt term 582 * 0.9 * 4 * 131e-9 = 2.7e-4 V per control volt, the 380 Hz peak 1 / (2 zeta_b) =
// 25 x that, 6.9 mV/V; the base-acceleration term at 380 Hz is 0.47 (380 / 11500)^2 = 5e-4 V/V.
// A small signal: 0.2 V RMS of white Vz gives some 30 uV RMS of PSD in the peak's band, against
// thesis-rig's 76 uV RMS of deflection noise over 10 kHz (SNR ~ 100 per 1.8 Hz bin at the peak).
//
// Discretisation: exact ZOH of the 8-state realisation (air_path.cpp) (Step convention of the plants:
// the output at the end of the held sample). Real-time Step: no allocation.
//
// Profile: optional section "air" of "modal": {"bending_f_hz", "bending_zeta", "tilt_rad_per_m",
// "bending_share", "cantilever_f_hz", "cantilever_zeta", "cantilever_length_um", "amplifier_f_hz",
// "amplifier_zeta"}; absent = no
// path (the PSD out of contact is offset + noise + drift + sensor effects, as before).
#pragma once
#include <complex>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

struct AirPathParams {
  double bending_f_hz = 380.0;          // first bending mode of the scanner (thesis Fig. 4-3), [1, 1e5] Hz
  double bending_zeta = 0.02;           // its damping ratio (OUR ASSUMPTION, as thesis-rig), [1e-4, 1]
  double tilt_rad_per_m = -4.0;         // holder tilt per metre of z, static (thesis 3.3), [-1e4, 1e4]
  double bending_share = 0.9;           // share of the tilt in the first bending mode, [0, 1]
  double cantilever_f_hz = 11500;       // the free lever's first mode (Appendix A), [10, 1e7] Hz
  double cantilever_zeta = 0.03;        // its damping ratio, [1e-4, 1]
  double cantilever_length_m = 350e-6;  // sets S_rad = S_m L / 1.3765, JSON cantilever_length_um [1, 1e4]
  double amplifier_f_hz = 8000;         // each of the Z amplifier's two sections (thesis 6.9.2), [10, 1e7] Hz
  double amplifier_zeta = 0.707;        // their damping ratio, [0.05, 1]

  static const FieldTable<AirPathParams>& Fields();
  Status Validate() const;
  static Result<AirPathParams> FromJson(const Json& j, const std::string& path);
};

// Participation factors of the first clamped-free mode (see the header comment).
inline constexpr double kAirGammaU = 1.565984;
inline constexpr double kAirGammaTheta = 1.137651;
inline constexpr double kAirEndSlope = 1.376505;  // end slope x L per unit tip deflection

// The continuous path u (control V) -> psd_air (V) for a plant of PSD gain s_m_V_per_m and
// k_zp_m_per_V: 8 states (two amplifier pairs, bending pair, lever pair), strictly proper.
Result<signal::StateSpace> AirPathStateSpace(const AirPathParams& p, double s_m_V_per_m, double k_zp_m_per_V);

// The same as a frequency response at f_hz (tests, and what a reader of this header can check).
std::complex<double> AirPathResponse(const AirPathParams& p, double s_m_V_per_m, double k_zp_m_per_V, double f_hz);

}  // namespace afm::physics
