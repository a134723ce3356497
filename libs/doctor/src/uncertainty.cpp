// Parameter uncertainty of a fitted model; contract in uncertainty.hpp.
#include "afm/doctor/uncertainty.hpp"

#include "afm/core/validate.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

namespace afm::doctor {

namespace {
struct Param {
  std::string name, unit;
  std::function<double&(ModelSpec&)> ref;  // the parameter in a copy of the spec
};

std::vector<Param> ParamsOf(const ModelSpec& s) {
  std::vector<Param> ps;
  auto add = [&](std::string name, std::string unit, std::function<double&(ModelSpec&)> ref) {
    Param p;
    p.name = std::move(name);
    p.unit = std::move(unit);
    p.ref = std::move(ref);
    ps.push_back(std::move(p));
  };
  for (size_t i = 0; i < s.creep_poles_hz.size(); ++i) {
    add("creep_pole_hz[" + std::to_string(i) + "]", "Hz", [i](ModelSpec& m) -> double& { return m.creep_poles_hz[i]; });
    if (i < s.creep_fractions.size())
      add("creep_fraction[" + std::to_string(i) + "]", "1", [i](ModelSpec& m) -> double& { return m.creep_fractions[i]; });
  }
  if (s.extra_delay_s != 0) add("extra_delay_s", "s", [](ModelSpec& m) -> double& { return m.extra_delay_s; });
  if (s.lag_hz != 0) add("lag_hz", "Hz", [](ModelSpec& m) -> double& { return m.lag_hz; });
  auto pairs = [&](const char* what, auto member, size_t n) {
    for (size_t i = 0; i < n; ++i) {
      const std::string b = std::string(what) + "[" + std::to_string(i) + "]";
      add(b + ".f_hz", "Hz", [member, i](ModelSpec& m) -> double& { return member(m, i).f_hz; });
      add(b + ".zeta", "1", [member, i](ModelSpec& m) -> double& { return member(m, i).zeta; });
    }
  };
  pairs(
      "mode_pole", [](ModelSpec& m, size_t i) -> signal::ModalPair& { return m.mode_poles[i]; }, s.mode_poles.size());
  pairs(
      "mode_zero", [](ModelSpec& m, size_t i) -> signal::ModalPair& { return m.mode_zeros[i]; }, s.mode_zeros.size());
  pairs(
      "moved_zero", [](ModelSpec& m, size_t i) -> signal::ModalPair& { return m.moved_zeros[i].second; }, s.moved_zeros.size());
  pairs(
      "moved_pole", [](ModelSpec& m, size_t i) -> signal::ModalPair& { return m.moved_poles[i].second; }, s.moved_poles.size());
  if (s.sensitivity.c2 != 0) add("sensitivity_c2", "1", [](ModelSpec& m) -> double& { return m.sensitivity.c2; });
  if (s.sensitivity.c3 != 0) add("sensitivity_c3", "1", [](ModelSpec& m) -> double& { return m.sensitivity.c3; });
  if (s.sensitivity.c5 != 0) add("sensitivity_c5", "1", [](ModelSpec& m) -> double& { return m.sensitivity.c5; });
  return ps;
}

// r = y - yhat on the fitting samples, or empty when the model does not evaluate.
std::vector<double> FitResidual(const FitContext& c, const ModelSpec& s, int k) {
  const Evaluation ev = Evaluate(c, s, k);
  if (!ev.ok || ev.yhat.size() < c.fit1) return {};
  std::vector<double> r(c.n_fit());
  for (size_t i = c.fit0; i < c.fit1; ++i) r[i - c.fit0] = c.Y()[i] - ev.yhat[i];
  return r;
}
}  // namespace

Json ParameterUncertainty(const FitContext& c, const ModelSpec& spec, int effect_params) {
  Json out{{"method",
            "linearised least squares on the fitting samples: cov = s^2 tau (J^T J)^-1, J by central differences (step 1e-3 |p|), "
            "the linear part re-solved at every step, tau the residual's autocorrelation time in samples"},
           {"parameters", Json::array()}};
  const std::vector<Param> ps = ParamsOf(spec);
  if (ps.empty()) return out;
  const std::vector<double> r0 = FitResidual(c, spec, effect_params);
  if (r0.empty()) return out;
  const size_t n = r0.size(), k = ps.size();
  Eigen::MatrixXd J(n, k);
  for (size_t j = 0; j < k; ++j) {
    ModelSpec up = spec, dn = spec;
    const double p = ps[j].ref(up);
    const double h = std::max(1e-3 * std::fabs(p), 1e-12);
    ps[j].ref(up) = p + h;
    ps[j].ref(dn) = p - h;
    const std::vector<double> ru = FitResidual(c, up, effect_params), rd = FitResidual(c, dn, effect_params);
    if (ru.size() != n || rd.size() != n) {
      out["note"] = "the model did not evaluate at " + ps[j].name + " +- " + FormatNumber(h);
      return out;
    }
    for (size_t i = 0; i < n; ++i) J(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(j)) = (ru[i] - rd[i]) / (2 * h);
  }
  double sse = 0;
  for (double v : r0) sse += v * v;
  const double dof = std::max(1.0, static_cast<double>(n) - static_cast<double>(k) - 2.0);
  const Eigen::MatrixXd JtJ = J.transpose() * J;
  Eigen::FullPivLU<Eigen::MatrixXd> lu(JtJ);
  if (!lu.isInvertible()) {
    out["note"] = "J^T J is singular: the parameters are not separately determined by this recording";
    return out;
  }
  const Eigen::MatrixXd cov = lu.inverse() * (sse / dof * std::max(1.0, c.tau_noise));
  for (size_t j = 0; j < k; ++j) {
    const double var = cov(static_cast<Eigen::Index>(j), static_cast<Eigen::Index>(j));
    ModelSpec s = spec;
    out["parameters"].push_back(
        {{"name", ps[j].name}, {"value", ps[j].ref(s)}, {"std", var > 0 ? std::sqrt(var) : 0.0}, {"unit", ps[j].unit}});
  }
  return out;
}

}  // namespace afm::doctor
