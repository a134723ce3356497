// The scanner's first bending mode seen by the PSD out of contact (thesis 2.3, 4.2; THESIS_NOTES
// section 3), a sensor-site effect (effect.hpp), registered as "bending_psd".
//
// Physics: the tube's bore is eccentric, so the vertical voltage Vz also bends the tube (thesis
// 2.3: the Vz -> theta_y coupling); the holder tilts, and a free cantilever on it turns the laser
// beam by the same angle, which the PSD reads as a signal although the tip deflects nothing. The
// tilt follows the first bending mode (thesis Fig. 4-3: 380 Hz), so a step of Vz out of contact
// shows a ring in the PSD at that frequency. In contact the deflection signal dominates and the
// modal plant's G(s) already holds the scanner's modes, so by default the path is seen only out
// of contact (in_contact_fraction = 0).
//
// Model (control volts Vz in, PSD volts out):
//   b(s) = strength w^2 / (s^2 + 2 zeta w s + w^2) Vz,   w = 2 pi f_hz,
//   psd += (in contact ? in_contact_fraction : 1) b,
// discretised exactly (ZOH, the plants' convention: Step returns b at the end of the sample).
// strength is the static PSD volts per control volt of the tilt. A step Vz = V0 out of contact
// gives psd = strength V0 (1 - e^{-zeta w t} (cos w_d t + zeta/sqrt(1-zeta^2) sin w_d t)),
// w_d = w sqrt(1 - zeta^2): a ring at f_hz sqrt(1 - zeta^2) decaying as e^{-zeta w t}.
// Scale of strength: the physical plant's scanner gives theta_y / z = 1.45 rad/m (scanner.hpp),
// at 131 nm/V and 582 V/rad that is 1.1e-4 V/V (the default).
//
// Profile: an optional section "bending_psd": {"f_hz", "zeta", "strength_V_per_V",
// "in_contact_fraction"} in "modal" or "physical"; absent = off.
#pragma once
#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"

namespace afm::physics {

struct BendingPsdParams {
  double f_hz = 380.0;               // first bending mode, Hz, [1, 1e5]
  double zeta = 0.02;                // damping ratio, [1e-4, 1]
  double strength_V_per_V = 1.1e-4;  // static PSD volts per control volt of Vz, [-10, 10]
  double in_contact_fraction = 0.0;  // share of the path seen in contact, [0, 1]

  static const FieldTable<BendingPsdParams>& Fields();
  Status Validate() const;
  static Result<BendingPsdParams> FromJson(const Json& j, const std::string& path);
};

// The registered kind (effect_list.inc).
EffectKind BendingPsdEffectKind();

}  // namespace afm::physics
