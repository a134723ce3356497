#include "afm/physics/restoring_force.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/units.hpp"

namespace afm::physics {

const FieldTable<RestoringForceParams>& RestoringForceParams::Fields() {
  static const FieldTable<RestoringForceParams> t{
      "restoring_force",
      {{"f_hz", "Hz", 1e-3, 1e7, &RestoringForceParams::f_hz, "small-signal natural frequency of the mode"},
       {"zeta", "1", 1e-5, 2.0, &RestoringForceParams::zeta, "small-signal damping ratio"},
       {"rho", "1", 0.0, 0.99, &RestoringForceParams::rho, "hysteretic share of the small-signal stiffness (Bouc-Wen alpha / (k + alpha))"},
       {"bg_per_u", "1/input unit", -1e12, 1e12, &RestoringForceParams::bg_per_u, "Bouc-Wen beta gamma / (k + alpha)"},
       {"bd_per_u", "1/input unit", -1e12, 1e12, &RestoringForceParams::bd_per_u, "Bouc-Wen beta delta / (k + alpha)"},
       {"k3_per_u2", "1/input unit^2", -1e24, 1e24, &RestoringForceParams::k3_per_u2, "cubic stiffness over k^3 (Duffing)"},
       {"max_rate_step", "1", 0.01, 1.0, &RestoringForceParams::max_rate_step, "largest local rate times RK4 substep"}},
      {}};
  return t;
}

Status RestoringForceParams::Validate() const { return ValidateFields(Fields(), *this); }

Result<RestoringForceParams> RestoringForceParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  RestoringForceParams p;
  ReadFields(Fields(), r, p);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

Result<RestoringForceMode> RestoringForceMode::Create(const RestoringForceParams& p, double dt_s, int fixed_substeps) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (!(dt_s > 0)) return Status::InvalidArgument("restoring_force: sample period must be > 0 s");
  if (fixed_substeps < 0) return Status::InvalidArgument("restoring_force: fixed_substeps must be >= 0");
  RestoringForceMode m;
  m.p_ = p;
  m.dt_ = dt_s;
  const double w = TwoPi(p.f_hz);
  m.w2_ = w * w;
  m.c1_ = 2.0 * p.zeta * w;
  m.fixed_ = fixed_substeps;
  return m;
}

void RestoringForceMode::Reset() noexcept { x_[0] = x_[1] = x_[2] = 0.0; }

void RestoringForceMode::SetSteadyState(double u) noexcept {
  // (1 - rho) q + k3 q^3 + rho q = q + k3 q^3 = u: Newton from q = u (monotone for k3 >= 0; for
  // a softening k3 < 0 the root nearest u).
  double q = u;
  for (int it = 0; it < 50; ++it) {
    const double f = q + p_.k3_per_u2 * q * q * q - u, d = 1.0 + 3.0 * p_.k3_per_u2 * q * q;
    if (!(std::fabs(d) > 1e-12)) break;
    const double dq = f / d;
    q -= dq;
    if (std::fabs(dq) <= 1e-14 * (1.0 + std::fabs(q))) break;
  }
  if (!std::isfinite(q)) q = u;
  x_[0] = q;
  x_[1] = 0.0;
  x_[2] = p_.rho * q;
}

void RestoringForceMode::Rhs(const double* x, double u, double* dx) const noexcept {
  const double q = x[0], v = x[1], z = x[2];
  dx[0] = v;
  dx[1] = w2_ * (u - (1.0 - p_.rho) * q - p_.k3_per_u2 * q * q * q - z) - c1_ * v;
  dx[2] = p_.rho * v - (p_.bg_per_u * std::fabs(v) * z + p_.bd_per_u * v * std::fabs(z));
}

double RestoringForceMode::Step(const EffectSignals& s) noexcept {
  int m = fixed_;
  if (m <= 0) {
    // Local rate: the stiffened natural frequency, the damping and the Bouc-Wen decay |dz'/dz|.
    const double q = x_[0], v = std::fabs(x_[1]);
    const double stiff = std::fabs(1.0 + 3.0 * p_.k3_per_u2 * q * q);
    const double rate = std::sqrt(w2_ * stiff) + c1_ + (std::fabs(p_.bg_per_u) + std::fabs(p_.bd_per_u)) * v;
    m = static_cast<int>(std::ceil(rate * dt_ / p_.max_rate_step));
    m = std::clamp(m, 1, 256);
  }
  const double h = dt_ / m;
  double k1[3], k2[3], k3[3], k4[3], t[3];
  for (int i = 0; i < m; ++i) {
    Rhs(x_, s.v, k1);
    for (int j = 0; j < 3; ++j) t[j] = x_[j] + 0.5 * h * k1[j];
    Rhs(t, s.v, k2);
    for (int j = 0; j < 3; ++j) t[j] = x_[j] + 0.5 * h * k2[j];
    Rhs(t, s.v, k3);
    for (int j = 0; j < 3; ++j) t[j] = x_[j] + h * k3[j];
    Rhs(t, s.v, k4);
    for (int j = 0; j < 3; ++j) x_[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j]);
  }
  return x_[0];
}

Status SimulateRestoringForce(const RestoringForceParams& p, const double* u, size_t n, double dt_s, double* q) {
  auto m = RestoringForceMode::Create(p, dt_s);
  if (!m.ok()) return m.status();
  if (n == 0) return Status::Ok();
  m->SetSteadyState(u[0]);
  q[0] = m->position();  // settled at u[0]
  for (size_t k = 1; k < n; ++k) {
    q[k] = m->Step({u[k - 1]});
    if (!std::isfinite(q[k])) return Status::FailedPrecondition("restoring_force: simulation diverged at sample " + std::to_string(k));
  }
  return Status::Ok();
}

}  // namespace afm::physics
