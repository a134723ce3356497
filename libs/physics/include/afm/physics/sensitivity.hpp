// Nonlinear voltage-to-displacement sensitivity of the piezo scanner (thesis 4.8, Fig. 4-21;
// THESIS_NOTES section 4): the anhysteretic curve z = f(V), whose sensitivity grows with the
// amplitude (typical of PZT-5H: 20-25 % nonlinearity over the full range).
//
// Model (x = V / v_ref, V the electrode voltage in volts after the HV amplifier):
//   z(V) = s1 v_ref (x + k2 x^2 + k3 x^3 + k5 x^5)          [m]
//   dz/dV = s1 (1 + 2 k2 x + 3 k3 x^2 + 5 k5 x^4)            [m/V]
// s1 is the low-field sensitivity, the odd terms k3, k5 make the sensitivity grow with |V| on
// both sides, the even term k2 makes it differ between the two polarities (poling direction).
// The thesis measured the amplitude of the response to 10 Hz sines of 20..400 V, i.e. the half
// peak-to-peak
//   Z(A) = (z(A) - z(-A)) / 2 = s1 (A + k3 A^3 / v_ref^2 + k5 A^5 / v_ref^4),
// which does not see k2; so k2 defaults to 0 (no data for it). k3 and k5 are calibrated so that
// the thesis's two statements hold for Z(A) sampled at A = 20, 40, .., 400 V:
//   - a line through the origin fitted to the low-voltage points (A <= 60 V) errs by 24 % at
//     400 V: (Z(400) - s_lin 400) / Z(400) = 0.24;
//   - a 2nd-order polynomial (with constant term) fitted by least squares to all points has a
//     maximum relative error of 7 % over 40..400 V (the thesis's range).
// A cubic alone cannot meet both (with k5 = 0 the quadratic fit errs by only 4.3 %): the
// measured sensitivity grows faster at high fields than a cubic allows. CalibrateToThesis gives
// k3 = 0.2214, k5 = 0.0996 (the defaults). s1 = 8.04 nm/V puts z(400 V) at 4.25 um, the thesis
// scanner's vertical range. Beyond v_ref the polynomial is extrapolated (the real material
// saturates there, thesis 4.8; Validate only checks monotonicity on [-v_ref, v_ref]).
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"

namespace afm::physics {

// JSON: {"low_field_nm_per_v", "v_ref_v", "k2", "k3", "k5"}, all optional.
struct SensitivityParams {
  double low_field_m_per_V = 8.04e-9;                    // s1, m/V, (0, 1e-5]
  double v_ref_V = 400.0;                                // V, normalisation voltage (full range), (0, 1e5]
  double k2 = 0.0;                                       // even coefficient, [-1, 1]
  double k3 = 0.2214;                                    // odd cubic coefficient, [-1, 10]
  double k5 = 0.0996;                                    // odd quintic coefficient, [-1, 10]
  static const FieldTable<SensitivityParams>& Fields();  // the ranges above (effect.hpp)
  // Checks ranges and that dz/dV > 0 on [-v_ref, v_ref] (a monotone curve).
  Status Validate() const;
  static Result<SensitivityParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

// Real-time evaluation: no allocation, no exceptions.
class NonlinearSensitivity {
 public:
  NonlinearSensitivity() = default;
  static Result<NonlinearSensitivity> Create(const SensitivityParams& p);
  double Evaluate(double v) const noexcept {  // z (m) at electrode voltage v (V)
    const double x = v * inv_ref_, x2 = x * x;
    return s1_ref_ * x * (1.0 + p_.k2 * x + x2 * (p_.k3 + p_.k5 * x2));
  }
  // z / s1 (V): the voltage that would give the same z at the low-field sensitivity.
  double EvaluateNormalized(double v) const noexcept { return Evaluate(v) / p_.low_field_m_per_V; }
  double Slope(double v) const noexcept {  // dz/dV (m/V)
    const double x = v * inv_ref_, x2 = x * x;
    return p_.low_field_m_per_V * (1.0 + 2.0 * p_.k2 * x + x2 * (3.0 * p_.k3 + 5.0 * p_.k5 * x2));
  }
  const SensitivityParams& params() const { return p_; }

 private:
  SensitivityParams p_;
  double inv_ref_ = 1.0 / 400.0, s1_ref_ = 0.0;
};

// The thesis's calibration experiment (4.8, Fig. 4-21) on the model.
struct SensitivityExperimentOptions {
  double amplitude_min_V = 20.0, amplitude_max_V = 400.0, amplitude_step_V = 20.0;
  double low_voltage_max_V = 60.0;  // points used by the linear (through-origin) fit
  double error_range_min_V = 40.0;  // quadratic-fit error evaluated over [this, amplitude_max]
  Status Validate() const;
};

struct SensitivityExperiment {
  std::vector<double> amplitude_V;                              // sine amplitudes A (V)
  std::vector<double> displacement_m;                           // Z(A), half peak-to-peak (m)
  double linear_slope_m_per_V = 0;                              // through-origin fit to A <= low_voltage_max
  double linear_error_full_range = 0;                           // (Z - linear) / Z at the largest amplitude
  double quadratic_c0 = 0, quadratic_c1 = 0, quadratic_c2 = 0;  // Z ~ c0 + c1 A + c2 A^2 (m, m/V, m/V^2)
  double quadratic_max_rel_error = 0;                           // over [error_range_min, amplitude_max]
  std::vector<double> linear_fit_m, quadratic_fit_m;            // fits at amplitude_V
};

Result<SensitivityExperiment> RunSensitivityExperiment(const SensitivityParams& p, const SensitivityExperimentOptions& o = {});

// k3 and k5 such that the linear-fit error at full range equals linear_target (thesis 0.24) and
// the quadratic fit's maximum relative error equals quadratic_target (thesis 0.07): nested
// bisection (k3 for the linear error at given k5; k5 in [0, 1] for the quadratic error). Other
// parameters are taken from p. Fails if the targets cannot be met in that range.
struct CubicQuintic {
  double k3 = 0, k5 = 0;
};
Result<CubicQuintic> CalibrateToThesis(const SensitivityParams& p, double linear_target = 0.24, double quadratic_target = 0.07,
                                       const SensitivityExperimentOptions& o = {});

}  // namespace afm::physics
