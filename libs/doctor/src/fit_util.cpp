#include "afm/doctor/candidates.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"
#include "fit_util.hpp"

namespace afm::doctor::fitutil {

std::string Fmt(double x, int prec) {
  std::ostringstream o;
  o.precision(prec);
  o << x;
  return o.str();
}

// BIC on the fitting part with the effective sample count.
double BicFit(const FitContext& c, double sse, int k) { return signal::Bic(c.n_eff_fit(), sse / c.n_fit(), k); }

// x_{k+1} = alpha x_k + (1 - alpha) u_k, x_0 = u_0 (exact ZOH of 1/(1 + s/w)).
void Lowpass1(const double* u, size_t n, double f_hz, double dt, double* y) {
  const double al = std::exp(-TwoPi(f_hz) * dt);
  double x = u[0];
  for (size_t k = 0; k < n; ++k) {
    y[k] = x;
    x = al * x + (1.0 - al) * u[k];
  }
}

// Regressors of an extra mode: r0 = w^2 / den u, r1 = w s / den u, den = s^2 + 2 zeta w s + w^2
// (ZOH of the balanced realisation; starts at rest at u[0]).
void ModeRegressors(const double* u, size_t n, double f_hz, double zeta, double dt, double* r0, double* r1) {
  const double w = TwoPi(f_hz);
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  M(0, 1) = w;
  M(1, 0) = -w;
  M(1, 1) = -2.0 * zeta * w;
  M(1, 2) = w;
  const Eigen::Matrix3d E = (M * dt).exp();
  const double a00 = E(0, 0), a01 = E(0, 1), a10 = E(1, 0), a11 = E(1, 1), b0 = E(0, 2), b1 = E(1, 2);
  double x0 = u[0], x1 = 0.0;
  for (size_t k = 0; k < n; ++k) {
    r0[k] = x0;
    r1[k] = x1;
    const double nx0 = a00 * x0 + a01 * x1 + b0 * u[k];
    const double nx1 = a10 * x0 + a11 * x1 + b1 * u[k];
    x0 = nx0;
    x1 = nx1;
  }
}

// out[k] = x(k - tau/dt) by cubic (Catmull-Rom) interpolation, x held at x[0] before the start.
void Shift(const double* x, size_t n, double tau_samples, double* out) {
  const long D = static_cast<long>(std::floor(tau_samples));
  const double f = tau_samples - D;
  const double t = 1.0 - f;  // position between x[i-1] (t = 0) and x[i] (t = 1)
  const long last = static_cast<long>(n) - 1;
  auto at = [&](long i) { return x[std::clamp<long>(i, 0, last)]; };
  for (size_t k = 0; k < n; ++k) {
    const long i = static_cast<long>(k) - D;
    const double p0 = at(i - 2), p1 = at(i - 1), p2 = at(i), p3 = at(i + 1);
    out[k] = 0.5 * (2.0 * p1 + (p2 - p0) * t + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t * t + (3.0 * (p1 - p2) + p3 - p0) * t * t * t);
  }
}

// Simulate the LTI part of `base` applied to an input-side signal x.
Status BaseLti(const FitContext& c, const ModelSpec& base, const std::vector<double>& x, std::vector<double>& out) {
  auto tf = base.ChainTf();
  if (!tf.ok()) return tf.status();
  auto sim = signal::LtiBatch::Create(*tf, c.dt);
  if (!sim.ok()) return sim.status();
  out.resize(x.size());
  sim->Run(x.data(), x.size(), out.data());
  return Status::Ok();
}

std::vector<std::pair<size_t, size_t>> LoudRuns(const std::vector<double>& loc, double thr, size_t most) {
  std::vector<std::pair<size_t, size_t>> runs;
  for (size_t w = 0; w < loc.size(); ++w) {
    if (!(loc[w] > thr)) continue;
    if (!runs.empty() && runs.back().second == w)
      runs.back().second = w + 1;
    else
      runs.push_back({w, w + 1});
  }
  std::vector<std::pair<double, size_t>> en;
  for (size_t r = 0; r < runs.size(); ++r) {
    double s = 0;
    for (size_t w = runs[r].first; w < runs[r].second; ++w) s += loc[w] * loc[w];
    en.push_back({s, r});
  }
  std::sort(en.rbegin(), en.rend());
  std::vector<size_t> keep;
  for (size_t i = 0; i < en.size() && i < most; ++i) keep.push_back(en[i].second);
  std::sort(keep.begin(), keep.end());
  std::vector<std::pair<size_t, size_t>> out;
  for (size_t r : keep) out.push_back(runs[r]);
  return out;
}

}  // namespace afm::doctor::fitutil
