// Helpers shared by the doctor's candidate fits (candidates.hpp): information criterion, exact
// ZOH regressors of lags and modes, interpolated shifts, the base chain applied to an input-side
// signal, and a 1-D grid-then-golden search. Internal to libs/doctor.
#pragma once
#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "afm/doctor/candidates.hpp"

namespace afm::doctor::fitutil {

std::string Fmt(double x, int prec = 3);
// BIC on the fitting part with the effective sample count.
double BicFit(const FitContext& c, double sse, int k);
// x_{k+1} = alpha x_k + (1 - alpha) u_k, x_0 = u_0 (exact ZOH of 1/(1 + s/w)).
void Lowpass1(const double* u, size_t n, double f_hz, double dt, double* y);
// Regressors of an extra mode: r0 = w^2 / den u, r1 = w s / den u, den = s^2 + 2 zeta w s + w^2
// (ZOH of the balanced realisation; starts at rest at u[0]).
void ModeRegressors(const double* u, size_t n, double f_hz, double zeta, double dt, double* r0, double* r1);
// out[k] = x(k - tau/dt) by cubic (Catmull-Rom) interpolation, x held at x[0] before the start.
void Shift(const double* x, size_t n, double tau_samples, double* out);
// Simulate the LTI part of `base` applied to an input-side signal x.
Status BaseLti(const FitContext& c, const ModelSpec& base, const std::vector<double>& x, std::vector<double>& out);
// Runs [first, last) of consecutive entries of loc above thr; the `most` most energetic (sum of
// loc^2), in time order (the loud windows of a local-RMS profile).
std::vector<std::pair<size_t, size_t>> LoudRuns(const std::vector<double>& loc, double thr, size_t most);
inline double SignOf(double a) { return a < 0 ? -1.0 : 1.0; }

// Golden-section search of a unimodal-ish 1D function on [a, b] after a grid scan.
template <class F>
double GridThenGolden(F f, double a, double b, int grid, int golden, double* fbest) {
  double best = a, fb = std::numeric_limits<double>::infinity();
  int ib = 0;
  std::vector<double> xs(grid), fs(grid);
  for (int i = 0; i < grid; ++i) {
    xs[i] = a + (b - a) * i / (grid - 1);
    fs[i] = f(xs[i]);
    if (fs[i] < fb) {
      fb = fs[i];
      best = xs[i];
      ib = i;
    }
  }
  double lo = xs[std::max(0, ib - 1)], hi = xs[std::min(grid - 1, ib + 1)];
  const double g = 0.5 * (std::sqrt(5.0) - 1.0);
  double x1 = hi - g * (hi - lo), x2 = lo + g * (hi - lo);
  double f1 = f(x1), f2 = f(x2);
  for (int it = 0; it < golden; ++it) {
    if (f1 < f2) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - g * (hi - lo);
      f1 = f(x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + g * (hi - lo);
      f2 = f(x2);
    }
  }
  if (f1 < fb) {
    fb = f1;
    best = x1;
  }
  if (f2 < fb) {
    fb = f2;
    best = x2;
  }
  if (fbest) *fbest = fb;
  return best;
}

// The candidates, one file each (cand_*.cpp).
std::unique_ptr<Candidate> MakeCreepCandidate();
std::unique_ptr<Candidate> MakeHysteresisCandidate();
std::unique_ptr<Candidate> MakeSensitivityCandidate();
std::unique_ptr<Candidate> MakeDriftCandidate();
std::unique_ptr<Candidate> MakeModeCandidate();
std::unique_ptr<Candidate> MakeLagCandidate();
std::unique_ptr<Candidate> MakeContactCandidate();
// Nonlinear restoring forces inside the nominal's lowest mode (cand_restoring.cpp).
std::unique_ptr<Candidate> MakeBoucWenCandidate();
std::unique_ptr<Candidate> MakeDuffingCandidate();
// Coupling of the lateral axes into Z (cand_lateral.cpp).
std::unique_ptr<Candidate> MakeLateralCandidate();
// A registered sensor-site effect (physics/effect.hpp) as a candidate (cand_sensor_effect.cpp).
std::unique_ptr<Candidate> MakeSensorEffectCandidate(const physics::EffectKind& kind);

}  // namespace afm::doctor::fitutil
