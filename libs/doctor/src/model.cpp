#include "afm/doctor/model.hpp"

#include <algorithm>
#include <cmath>

#include "afm/physics/creep.hpp"
#include "afm/physics/sensitivity.hpp"

namespace afm::doctor {

void PolySensitivity::AddTo(const double* u, size_t n, double* v) const {
  if (!enabled()) return;
  // The instrument model's sensitivity curve when its parameters are valid (monotone on
  // [-U, U]); the same polynomial evaluated here otherwise (a trial point of a search).
  physics::SensitivityParams sp;
  sp.low_field_m_per_V = 1e-9;
  sp.v_ref_V = scale;
  sp.k2 = c2;
  sp.k3 = c3;
  sp.k5 = c5;
  auto mod = physics::NonlinearSensitivity::Create(sp);
  if (mod.ok()) {
    for (size_t k = 0; k < n; ++k) v[k] += mod->EvaluateNormalized(u[k]) - u[k];
    return;
  }
  const double U = scale, iu = 1.0 / scale;
  for (size_t k = 0; k < n; ++k) {
    const double x = u[k] * iu, x2 = x * x;
    v[k] += U * x * (c2 * x + x2 * (c3 + c5 * x2));
  }
}

double PolySensitivity::SlopeRatio(double u) const {
  const double x = u / scale, x2 = x * x;
  return 1.0 + 2.0 * c2 * x + x2 * (3.0 * c3 + 5.0 * c5 * x2);
}

std::vector<double> CreepZerosHz(const std::vector<double>& poles_hz, const std::vector<double>& fractions) {
  std::vector<std::pair<double, double>> pa;
  double sum = 0;
  for (size_t i = 0; i < poles_hz.size(); ++i) {
    pa.push_back({poles_hz[i], fractions[i]});
    sum += fractions[i];
  }
  std::sort(pa.begin(), pa.end());
  const double c_inf = 1.0 - sum;
  // C at s = -2 pi f (real axis): c_inf + sum a_i / (1 - f / p_i).
  auto C = [&](double f) {
    double c = c_inf;
    for (const auto& [p, a] : pa) c += a / (1.0 - f / p);
    return c;
  };
  std::vector<double> z;
  for (size_t i = 0; i < pa.size(); ++i) {
    if (pa[i].second <= 0) continue;
    double lo = pa[i].first * (1.0 + 1e-12);
    double hi;
    if (i + 1 < pa.size())
      hi = pa[i + 1].first * (1.0 - 1e-12);
    else {
      if (!(c_inf > 0)) continue;
      hi = pa[i].first * 2.0;
      while (C(hi) < 0 && hi < pa[i].first * 1e12) hi *= 2.0;
    }
    // C(lo) < 0 < C(hi); bisection in log f.
    for (int it = 0; it < 200; ++it) {
      const double mid = std::sqrt(lo * hi);
      if (C(mid) < 0)
        lo = mid;
      else
        hi = mid;
      if (hi / lo - 1.0 < 1e-13) break;
    }
    z.push_back(std::sqrt(lo * hi));
  }
  return z;
}

Result<signal::ModalTf> ModelSpec::ChainTf() const {
  signal::ModalTf tf = nominal;
  tf.gain = 1.0;
  tf.offset = 0.0;
  for (const auto& [i, p] : moved_zeros) {
    if (i < 0 || i >= static_cast<int>(tf.zeros.size())) {
      if (i == static_cast<int>(tf.zeros.size()))
        tf.zeros.push_back(p);  // a new zero pair
      else
        return Status::Internal("model: moved zero index out of range");
    } else {
      tf.zeros[i] = p;
    }
  }
  for (const auto& [i, p] : moved_poles) {
    if (i < 0 || i >= static_cast<int>(tf.poles.size())) return Status::Internal("model: moved pole index out of range");
    tf.poles[i] = p;
  }
  for (const auto& p : mode_poles) tf.poles.push_back(p);
  for (const auto& z : mode_zeros) tf.zeros.push_back(z);
  if (!creep_poles_hz.empty()) {
    // The creep block of the instrument model (physics/creep.hpp), from poles and fractions.
    physics::LtiCreepParams cp;
    cp.pole_hz.clear();
    for (size_t i = 0; i < creep_poles_hz.size(); ++i)
      if (creep_fractions[i] > 0) cp.pole_hz.push_back(creep_poles_hz[i]);
    std::vector<double> pos_f;
    for (double a : creep_fractions)
      if (a > 0) pos_f.push_back(a);
    cp.zero_hz = CreepZerosHz(cp.pole_hz, pos_f);
    if (cp.zero_hz.size() != cp.pole_hz.size()) return Status::FailedPrecondition("model: creep zeros not found");
    const signal::ModalTf c = cp.ToModalTf();
    for (double p : c.real_poles_hz) tf.real_poles_hz.push_back(p);
    for (double z : c.real_zeros_hz) tf.real_zeros_hz.push_back(z);
  }
  if (lag_hz > 0) tf.real_poles_hz.push_back(lag_hz);
  tf.delay_s = std::max(0.0, nominal.delay_s + extra_delay_s);
  return tf;
}

Status SimulateChain(const ModelSpec& spec, const std::vector<double>& u, double dt, std::vector<double>& s,
                     std::vector<double>* v_scratch) {
  const size_t n = u.size();
  std::vector<double> local;
  std::vector<double>& v = v_scratch ? *v_scratch : local;
  const double* vin = u.data();
  if (spec.hysteresis.enabled() || spec.sensitivity.enabled()) {
    v.assign(u.begin(), u.end());
    spec.hysteresis.AddTo(u.data(), n, v.data());
    spec.sensitivity.AddTo(u.data(), n, v.data());
    vin = v.data();
  }
  auto tf = spec.ChainTf();
  if (!tf.ok()) return tf.status();
  if (spec.restoring_pair >= 0) {
    if (spec.restoring_pair >= static_cast<int>(tf->poles.size())) return Status::Internal("model: restoring-force pole pair out of range");
    tf->poles.erase(tf->poles.begin() + spec.restoring_pair);
    std::vector<double> q(n);
    AFM_RETURN_IF_ERROR(physics::SimulateRestoringForce(spec.restoring, vin, n, dt, q.data()));
    s.resize(n);
    if (tf->order() == 0 && tf->relative_degree() == 0 && tf->delay_s == 0) {
      s = std::move(q);
      return Status::Ok();
    }
    if (tf->relative_degree() < 1)
      return Status::FailedPrecondition("model: the chain beside a restoring-force mode is not strictly proper");
    std::vector<double> w(n);
    for (size_t k = 0; k + 1 < n; ++k) w[k] = 0.5 * (q[k] + q[k + 1]);
    w[n - 1] = q[n - 1];
    auto rs = signal::LtiBatch::Create(*tf, dt);
    if (!rs.ok()) return rs.status();
    rs->Run(w.data(), n, s.data());
    for (size_t k = 0; k < n; ++k)
      if (!std::isfinite(s[k])) return Status::FailedPrecondition("model: simulation diverged");
    return Status::Ok();
  }
  auto sim = signal::LtiBatch::Create(*tf, dt);
  if (!sim.ok()) return sim.status();
  s.resize(n);
  sim->Run(vin, n, s.data());
  for (size_t k = 0; k < n; ++k)
    if (!std::isfinite(s[k])) return Status::FailedPrecondition("model: simulation diverged");
  return Status::Ok();
}

}  // namespace afm::doctor
