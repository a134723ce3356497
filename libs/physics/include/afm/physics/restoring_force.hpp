// A mechanical mode whose restoring force is nonlinear (issue 14, "physics that sits inside the
// dynamics"): cubic stiffness (Duffing, as in the Silverbox benchmark) and hysteresis in the
// restoring force (the Bouc-Wen oscillator of the nonlinear system-identification benchmark,
// Noel & Schoukens 2016). Unlike the input-side maps (hysteresis.hpp, sensitivity.hpp) the
// nonlinearity acts on the mode's own deflection, so what it does depends on how strongly the
// input excites the mode.
//
// Normalised form (input units u, e.g. N or V; q is the mode's deflection in input units, so that
// the small-signal DC gain is 1; w = 2 pi f_hz in rad/s):
//   q'' + 2 zeta w q' + w^2 [ (1 - rho) q + k3 q^3 + z ] = w^2 u
//   z'  = rho q' - (bg |q'| z + bd q' |z|)                  (Bouc-Wen with nu = 1)
// With rho = k3 = 0 (or bg = bd = 0 and z starting at rho q) this is the linear mode
// w^2 / (s^2 + 2 zeta w s + w^2): the small-signal model is the nominal.
//
// Physical forms:
//  - Bouc-Wen benchmark  m y'' + c y' + k y + z_p = F,  z_p' = alpha y' - beta (gamma |y'| z_p +
//    delta y' |z_p|): with K0 = k + alpha (the small-signal stiffness), q = K0 y, u = F:
//    w^2 = K0 / m, zeta = c / (2 sqrt(m K0)), rho = alpha / K0, bg = beta gamma / K0,
//    bd = beta delta / K0 (1/N), and z = z_p (N).
//  - Duffing / Silverbox  m x'' + c x' + k x + k3' x^3 = F: q = k x, w^2 = k / m,
//    zeta = c / (2 sqrt(m k)), k3 = k3' / k^3 (1/N^2).
//
// Timing as the effects' (effect.hpp): Step(u[k]) holds u over [kT, (k+1)T) and returns q at
// t_{k+1}. Integration: classical Runge-Kutta 4 with substeps chosen per sample so that the
// local rate (stiffness, damping and the Bouc-Wen decay) times the substep stays below
// `max_rate_step` (0.25 by default; the generators of the tests use a fixed 15 kHz step), at
// most 256 substeps per sample (beyond that the step is coarser than asked).
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"

namespace afm::physics {

struct RestoringForceParams {
  double f_hz = 100.0;          // small-signal natural frequency, Hz, [1e-3, 1e7]
  double zeta = 0.01;           // small-signal damping ratio, [1e-5, 2]
  double rho = 0.0;             // hysteretic share of the small-signal stiffness (alpha / K0), [0, 0.99]
  double bg_per_u = 0.0;        // Bouc-Wen beta gamma / K0, 1/input unit, [-1e12, 1e12]
  double bd_per_u = 0.0;        // Bouc-Wen beta delta / K0, 1/input unit, [-1e12, 1e12]
  double k3_per_u2 = 0.0;       // cubic stiffness k3' / k^3, 1/input unit^2, [-1e24, 1e24]
  double max_rate_step = 0.25;  // largest local rate x substep (RK4 accuracy), [0.01, 1]

  bool nonlinear() const { return rho != 0.0 || k3_per_u2 != 0.0; }
  static const FieldTable<RestoringForceParams>& Fields();
  Status Validate() const;
  static Result<RestoringForceParams> FromJson(const Json& j, const std::string& path);
};

// The mode as an effect instance (effect.hpp's Reset / SetSteadyState / Step / Simulate; input u,
// output q, both in input units). Not registered in effect_list.inc: it is not a map at the
// plants' voltage or sensor sites but replaces one of their modes; the doctor places it inside
// its chain (doctor/model.hpp). Step is noexcept and allocates nothing.
class RestoringForceMode final : public Effect {
 public:
  // dt_s > 0; fixed_substeps > 0 forces that many RK4 substeps per sample (data generators).
  static Result<RestoringForceMode> Create(const RestoringForceParams& p, double dt_s, int fixed_substeps = 0);
  void Reset() noexcept override;
  // At rest at constant u: q solves (1 - rho) q + k3 q^3 + z = u with z = rho q (the virgin
  // small-signal branch), q' = 0.
  void SetSteadyState(double u) noexcept override;
  double Step(const EffectSignals& s) noexcept override;
  // The hysteretic force state z (input units) after the last Step.
  double z() const { return x_[2]; }
  double position() const { return x_[0]; }  // q, input units
  double velocity() const { return x_[1]; }  // q', input units per s

 private:
  void Rhs(const double* x, double u, double* dx) const noexcept;
  RestoringForceParams p_;
  double dt_ = 0, w2_ = 0, c1_ = 0;
  int fixed_ = 0;
  double x_[3] = {0, 0, 0};  // q, q', z
};

// q for a whole record in the doctor's sample convention (y[k] at t_k, driven by u up to k-1, as
// signal::LtiBatch): q[0] is the steady state at u[0], q[k] = Step(u[k-1]). Fails (message names
// the field) on invalid parameters, and on a non-finite state (diverged).
Status SimulateRestoringForce(const RestoringForceParams& p, const double* u, size_t n, double dt_s, double* q);

}  // namespace afm::physics
