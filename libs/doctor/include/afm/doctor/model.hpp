// The doctor's model of a recording: the nominal linear modal model plus the effects the
// candidates add, simulated in free run from the recorded input alone (model-doctor issue, 1-3).
//
//   v(t)  = u + hysteresis(u) + sensitivity(u)             (input side, input units)
//   s     = G1(s) C(s) L(s) M(s) e^{-s tau} v               (LTI chain, exact ZOH, unit DC gain G1)
//   y_hat = a s + o + sum_j d_j (t / T)^j                  (gain, offset, drift: linear, by LS)
//
// G1 is the nominal G with its gain set to 1 and its offset removed (a and o re-estimate the
// nominal's own gain and offset, which is calibration, not missing physics); C is creep (LTI,
// relative degree zero, thesis 4.9), L an extra first-order lag, M an extra (unmodelled) mode,
// tau an extra delay; contact stiffness moves the nominal's zero pairs (thesis 4.6). The
// simulation starts at rest at the first input sample (steady state of v[0]).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"
#include "afm/physics/hysteresis.hpp"
#include "afm/physics/restoring_force.hpp"
#include "afm/signal/lti.hpp"

namespace afm::doctor {

// The input-side hysteresis law the doctor fits: the physics hysteresis module's
// Prandtl-Ishlinskii form (physics/hysteresis.hpp, thesis 2.3.5).
using physics::PlayHysteresis;

// Anhysteretic nonlinear sensitivity (thesis 4.8), the curve of physics/sensitivity.hpp with
// v_ref = U = scale (input units, the largest |u|): contribution U (c2 x^2 + c3 x^3 + c5 x^5),
// x = u / U (c2, c3, c5 are that module's k2, k3, k5 at v_ref = U).
struct PolySensitivity {
  double scale = 1;
  double c2 = 0, c3 = 0, c5 = 0;  // dimensionless
  bool enabled() const { return c2 != 0 || c3 != 0 || c5 != 0; }
  void AddTo(const double* u, size_t n, double* v) const;
  // Small-signal sensitivity ratio d v / d u at u relative to that at 0.
  double SlopeRatio(double u) const;
};

// Everything the candidates can add to the nominal.
struct ModelSpec {
  signal::ModalTf nominal;  // as read (gain, offset, delay included)
  PlayHysteresis hysteresis;
  PolySensitivity sensitivity;
  std::vector<double> creep_poles_hz;                          // C(s) = 1 - sum a_i + sum a_i / (1 + s / p_i)
  std::vector<double> creep_fractions;                         // a_i (creep fraction per pole), dimensionless
  double extra_delay_s = 0;                                    // tau, s (may be negative down to -nominal.delay_s)
  double lag_hz = 0;                                           // extra first-order lag corner, Hz (0 = none)
  std::vector<signal::ModalPair> mode_poles, mode_zeros;       // extra modes (pole and zero pairs)
  std::vector<std::pair<int, signal::ModalPair>> moved_zeros;  // nominal zero pair i -> new pair
  std::vector<std::pair<int, signal::ModalPair>> moved_poles;  // nominal pole pair i -> new pair
  int drift_order = 0;                                         // polynomial drift terms t^1 .. t^order
  // Sensor-site effects added to the output (physics/effect.hpp), y_hat += c_k e_k(u, contact)
  // with c_k solved with the linear part (1 when the effect's own strength is fitted).
  std::vector<physics::EffectConfig> sensor_effects;
  // A nonlinear restoring force inside one mode (physics/restoring_force.hpp: Duffing, Bouc-Wen):
  // when restoring_pair >= 0, the chain's pole pair of that index (a nominal pole pair) is
  // simulated as that mode (its f_hz and zeta are restoring.f_hz, .zeta), in input units, and
  // the rest of the chain R (which must then be strictly proper, or a unit gain without delay)
  // acts on its output q (SimulateChain).
  int restoring_pair = -1;
  physics::RestoringForceParams restoring;
  // Coupling of the lateral axes into Z (cand_lateral.cpp): input-side signals phi_k(x, y) (input
  // units, full length) added to the input with weights solved with the linear part,
  // y_hat += sum_k c_k LTI(phi_k) (the chain's linear form, ChainTf). Shared: specs are copied often.
  std::shared_ptr<const std::vector<std::vector<double>>> lateral_basis;

  // The LTI chain G1 C L M e^{-s tau} as one modal model (unit DC gain from G1; offset 0).
  Result<signal::ModalTf> ChainTf() const;
};

// Zeros of the creep function C(s) for poles p_i (Hz) and fractions a_i (sum < 1, a_i >= 0):
// real, interlaced with the poles, above them. Returns Hz, ascending.
std::vector<double> CreepZerosHz(const std::vector<double>& poles_hz, const std::vector<double>& fractions);

// Simulate s (the unit-gain chain output, before a, o, drift) for the whole input. With a
// restoring-force mode: q = mode(v) (q[k] at t_k), then s = R(w) with w[k] = (q[k] + q[k+1]) / 2
// held over [t_k, t_{k+1}) (the interval mean of a smooth q, second order), so that s[k] depends
// on q up to k as the ZOH chain's output depends on v up to k - 1.
Status SimulateChain(const ModelSpec& spec, const std::vector<double>& u, double dt, std::vector<double>& s,
                     std::vector<double>* v_scratch = nullptr);

}  // namespace afm::doctor
