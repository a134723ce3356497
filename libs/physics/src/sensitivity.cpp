#include "afm/physics/sensitivity.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <string>

#include "afm/core/validate.hpp"

namespace afm::physics {
namespace {
Status Bad(const std::string& field, const std::string& what) { return Status::InvalidArgument("sensitivity: " + field + " " + what); }
}  // namespace

const FieldTable<SensitivityParams>& SensitivityParams::Fields() {
  static const FieldTable<SensitivityParams> t{
      "sensitivity",
      {{"low_field_nm_per_v", "nm/V", 1e-9, 1e4, &SensitivityParams::low_field_m_per_V, "s1, the low-field sensitivity dz/dV at V = 0",
        1e-9},
       {"v_ref_v", "V", 1e-9, 1e5, &SensitivityParams::v_ref_V, "normalisation voltage x = V / v_ref (the full range)"},
       {"k2", "1", -1, 1, &SensitivityParams::k2, "even coefficient (polarity asymmetry)"},
       {"k3", "1", -1, 10, &SensitivityParams::k3, "odd cubic coefficient"},
       {"k5", "1", -1, 10, &SensitivityParams::k5, "odd quintic coefficient"}},
      {}};
  return t;
}

Status SensitivityParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateFields(Fields(), *this));
  // dz/dV / s1 = 1 + 2 k2 x + 3 k3 x^2 + 5 k5 x^4 > 0 on [-1, 1] (checked on a fine grid).
  double mn = 1e300, xmn = 0;
  for (int i = -1000; i <= 1000; ++i) {
    const double x = i / 1000.0;
    const double sl = 1.0 + 2.0 * k2 * x + x * x * (3.0 * k3 + 5.0 * k5 * x * x);
    if (sl < mn) {
      mn = sl;
      xmn = x;
    }
  }
  if (!(mn > 0))
    return Bad("k2", "with k3, k5 makes the curve non-monotone on [-v_ref, v_ref] (relative slope " + FormatNumber(mn) +
                         " at V = " + FormatNumber(xmn * v_ref_V) + " V)");
  return Status::Ok();
}

Result<SensitivityParams> SensitivityParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  SensitivityParams p;
  ReadFields(Fields(), r, p);
  return FinishFromJson(r, std::move(p), path);
}

Json SensitivityParams::ToJson() const { return FieldsToJson(Fields(), *this); }

Result<NonlinearSensitivity> NonlinearSensitivity::Create(const SensitivityParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  NonlinearSensitivity s;
  s.p_ = p;
  s.inv_ref_ = 1.0 / p.v_ref_V;
  s.s1_ref_ = p.low_field_m_per_V * p.v_ref_V;
  return s;
}

Status SensitivityExperimentOptions::Validate() const {
  if (!(amplitude_min_V > 0)) return Bad("experiment.amplitude_min_v", "must be > 0");
  if (!(amplitude_max_V > amplitude_min_V)) return Bad("experiment.amplitude_max_v", "must exceed amplitude_min_v");
  if (!(amplitude_step_V > 0 && (amplitude_max_V - amplitude_min_V) / amplitude_step_V <= 1e5))
    return Bad("experiment.amplitude_step_v", "must be > 0 (at most 1e5 points)");
  if (!(low_voltage_max_V >= amplitude_min_V && low_voltage_max_V < amplitude_max_V))
    return Bad("experiment.low_voltage_max_v", "must be in [amplitude_min_v, amplitude_max_v)");
  if (!(error_range_min_V >= amplitude_min_V && error_range_min_V < amplitude_max_V))
    return Bad("experiment.error_range_min_v", "must be in [amplitude_min_v, amplitude_max_v)");
  return Status::Ok();
}

Result<SensitivityExperiment> RunSensitivityExperiment(const SensitivityParams& p, const SensitivityExperimentOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  auto s = NonlinearSensitivity::Create(p);
  if (!s.ok()) return s.status();
  SensitivityExperiment e;
  for (double a = o.amplitude_min_V; a <= o.amplitude_max_V + 1e-9 * o.amplitude_max_V; a += o.amplitude_step_V) {
    e.amplitude_V.push_back(a);
    e.displacement_m.push_back(0.5 * (s->Evaluate(a) - s->Evaluate(-a)));
  }
  const int n = static_cast<int>(e.amplitude_V.size());
  if (n < 3) return Bad("experiment", "needs at least 3 amplitudes");
  double num = 0, den = 0;
  for (int i = 0; i < n; ++i)
    if (e.amplitude_V[i] <= o.low_voltage_max_V) {
      num += e.amplitude_V[i] * e.displacement_m[i];
      den += e.amplitude_V[i] * e.amplitude_V[i];
    }
  e.linear_slope_m_per_V = num / den;
  const double zmax = e.displacement_m.back();
  e.linear_error_full_range = (zmax - e.linear_slope_m_per_V * e.amplitude_V.back()) / zmax;
  // Quadratic least squares in scaled variables (A / v_ref) for conditioning.
  Eigen::MatrixXd X(n, 3);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) {
    const double x = e.amplitude_V[i] / p.v_ref_V;
    X(i, 0) = 1.0;
    X(i, 1) = x;
    X(i, 2) = x * x;
    y[i] = e.displacement_m[i];
  }
  const Eigen::VectorXd c = X.colPivHouseholderQr().solve(y);
  e.quadratic_c0 = c[0];
  e.quadratic_c1 = c[1] / p.v_ref_V;
  e.quadratic_c2 = c[2] / (p.v_ref_V * p.v_ref_V);
  for (int i = 0; i < n; ++i) {
    const double a = e.amplitude_V[i];
    const double q = e.quadratic_c0 + a * (e.quadratic_c1 + a * e.quadratic_c2);
    e.linear_fit_m.push_back(e.linear_slope_m_per_V * a);
    e.quadratic_fit_m.push_back(q);
    if (a >= o.error_range_min_V)
      e.quadratic_max_rel_error = std::max(e.quadratic_max_rel_error, std::fabs(q - e.displacement_m[i]) / e.displacement_m[i]);
  }
  return e;
}

Result<CubicQuintic> CalibrateToThesis(const SensitivityParams& p, double linear_target, double quadratic_target,
                                       const SensitivityExperimentOptions& o) {
  if (!(linear_target > 0 && linear_target < 0.9)) return Bad("linear_target", "must be in (0, 0.9)");
  if (!(quadratic_target > 0 && quadratic_target < 0.9)) return Bad("quadratic_target", "must be in (0, 0.9)");
  SensitivityParams q = p;
  q.k2 = 0.0;  // the amplitude experiment does not depend on k2
  // k3 for the linear-fit error at the present k5 (the error grows with k3).
  auto k3_for = [&](double k5, double& k3, double& quad_err) -> Status {
    double lo = -1.0, hi = 10.0;
    q.k5 = k5;
    for (int it = 0; it < 80; ++it) {
      q.k3 = 0.5 * (lo + hi);
      auto e = RunSensitivityExperiment(q, o);
      const bool low = e.ok() ? e->linear_error_full_range < linear_target : q.k3 < 0;
      (low ? lo : hi) = q.k3;
    }
    q.k3 = k3 = 0.5 * (lo + hi);
    auto e = RunSensitivityExperiment(q, o);
    if (!e.ok()) return e.status();
    if (std::fabs(e->linear_error_full_range - linear_target) > 1e-6)
      return Bad("linear_target", "cannot be met with k3 in [-1, 10] at k5 = " + FormatNumber(k5));
    quad_err = e->quadratic_max_rel_error;
    return Status::Ok();
  };
  double lo = 0.0, hi = 1.0, k3 = 0, qe = 0;
  AFM_RETURN_IF_ERROR(k3_for(lo, k3, qe));
  if (qe > quadratic_target) return Bad("quadratic_target", "below the error of a pure cubic (" + FormatNumber(qe) + ")");
  for (int it = 0; it < 60; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (!k3_for(mid, k3, qe).ok() || qe > quadratic_target)
      hi = mid;
    else
      lo = mid;
  }
  CubicQuintic out;
  out.k5 = 0.5 * (lo + hi);
  AFM_RETURN_IF_ERROR(k3_for(out.k5, out.k3, qe));
  if (std::fabs(qe - quadratic_target) > 1e-4)
    return Bad("quadratic_target", "cannot be met with k5 in [0, 1] (reached " + FormatNumber(qe) + ")");
  return out;
}

}  // namespace afm::physics
