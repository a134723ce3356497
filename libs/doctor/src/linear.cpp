// Separable least squares for the doctor: the linear part of every trial model, and evaluation.
#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "afm/doctor/candidates.hpp"
#include "afm/signal/lti.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::doctor {

namespace {

// min c'Gc - 2 b'c subject to c_i >= 0 for i in `cons` (Lawson-Hanson active set on the Gram form).
Eigen::VectorXd Nnls(const Eigen::MatrixXd& G, const Eigen::VectorXd& b, const std::vector<int>& cons) {
  const int k = static_cast<int>(b.size());
  std::vector<char> is_cons(k, 0), passive(k, 1);
  for (int i : cons) {
    is_cons[i] = 1;
    passive[i] = 0;
  }
  auto solve_passive = [&](const std::vector<char>& P) {
    std::vector<int> idx;
    for (int i = 0; i < k; ++i)
      if (P[i]) idx.push_back(i);
    Eigen::VectorXd c = Eigen::VectorXd::Zero(k);
    if (idx.empty()) return c;
    const int m = static_cast<int>(idx.size());
    Eigen::MatrixXd Gp(m, m);
    Eigen::VectorXd bp(m);
    for (int i = 0; i < m; ++i) {
      bp(i) = b(idx[i]);
      for (int j = 0; j < m; ++j) Gp(i, j) = G(idx[i], idx[j]);
    }
    const double ridge = 1e-12 * std::max(1e-300, Gp.diagonal().maxCoeff());
    Gp.diagonal().array() += ridge;
    Eigen::VectorXd cp = Gp.ldlt().solve(bp);
    for (int i = 0; i < m; ++i) c(idx[i]) = cp(i);
    return c;
  };
  Eigen::VectorXd c = solve_passive(passive);
  if (cons.empty()) return c;
  for (int outer = 0; outer < 3 * k + 10; ++outer) {
    const Eigen::VectorXd w = b - G * c;
    int best = -1;
    double wmax = 1e-12 * std::max(1.0, b.cwiseAbs().maxCoeff());
    for (int i = 0; i < k; ++i)
      if (is_cons[i] && !passive[i] && w(i) > wmax) {
        wmax = w(i);
        best = i;
      }
    if (best < 0) break;
    passive[best] = 1;
    for (int inner = 0; inner < 3 * k + 10; ++inner) {
      Eigen::VectorXd z = solve_passive(passive);
      bool feasible = true;
      for (int i = 0; i < k; ++i)
        if (is_cons[i] && passive[i] && z(i) <= 0) feasible = false;
      if (feasible) {
        c = z;
        break;
      }
      double alpha = 1.0;
      for (int i = 0; i < k; ++i)
        if (is_cons[i] && passive[i] && z(i) <= 0) {
          const double den = c(i) - z(i);
          if (den > 0) alpha = std::min(alpha, c(i) / den);
        }
      c = c + alpha * (z - c);
      for (int i = 0; i < k; ++i)
        if (is_cons[i] && passive[i] && c(i) <= 1e-14 * std::max(1.0, std::fabs(z(i)))) {
          passive[i] = 0;
          c(i) = 0;
        }
    }
  }
  return c;
}

}  // namespace

LinearPart SolveLinear(const FitContext& c, const double* s, int drift_order, const std::vector<const double*>& extra,
                       const std::vector<int>& nonneg_extra, double sign) {
  LinearPart lp;
  const int nd = std::max(0, drift_order);
  const int k = 2 + nd + static_cast<int>(extra.size());
  const std::vector<double>& y = c.Y();
  const size_t i0 = c.fit0, i1 = c.fit1;
  const double N = static_cast<double>(i1 - i0);
  if (N < k + 2) return lp;
  // Centre y and s on the fitting part for conditioning.
  double ym = 0, sm = 0;
  for (size_t i = i0; i < i1; ++i) {
    ym += y[i];
    sm += s[i];
  }
  ym /= N;
  sm /= N;
  std::vector<double> em(extra.size(), 0.0);
  for (size_t e = 0; e < extra.size(); ++e) {
    double m = 0;
    for (size_t i = i0; i < i1; ++i) m += extra[e][i];
    em[e] = m / N;
  }
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(k, k);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(k);
  double yy = 0;
  std::vector<double> x(k);
  const double invT = 1.0 / std::max(c.duration_s, 1e-300);
  for (size_t i = i0; i < i1; ++i) {
    x[0] = s[i] - sm;
    x[1] = 1.0;
    const double tn = static_cast<double>(i) * c.dt * invT;
    double p = 1.0;
    for (int j = 0; j < nd; ++j) {
      p *= tn;
      x[2 + j] = p;
    }
    for (size_t e = 0; e < extra.size(); ++e) x[2 + nd + e] = extra[e][i] - em[e];
    const double yi = y[i] - ym;
    yy += yi * yi;
    for (int a = 0; a < k; ++a) {
      b(a) += x[a] * yi;
      const double xa = x[a];
      for (int bb = a; bb < k; ++bb) G(a, bb) += xa * x[bb];
    }
  }
  for (int a = 0; a < k; ++a)
    for (int bb = 0; bb < a; ++bb) G(a, bb) = G(bb, a);
  // Column scaling.
  Eigen::VectorXd sc(k);
  for (int a = 0; a < k; ++a) sc(a) = G(a, a) > 0 ? 1.0 / std::sqrt(G(a, a)) : 1.0;
  Eigen::MatrixXd Gs = sc.asDiagonal() * G * sc.asDiagonal();
  Eigen::VectorXd bs = sc.asDiagonal() * b;
  std::vector<int> cons;
  for (int e : nonneg_extra) cons.push_back(2 + nd + e);
  if (sign < 0)
    for (int ci : cons) {
      Gs.row(ci) *= -1.0;
      Gs.col(ci) *= -1.0;
      bs(ci) *= -1.0;
    }
  Eigen::VectorXd cs = Nnls(Gs, bs, cons);
  const double sse = yy - 2.0 * cs.dot(bs) + cs.dot(Gs * cs);
  if (sign < 0)
    for (int ci : cons) cs(ci) *= -1.0;
  Eigen::VectorXd coef = sc.asDiagonal() * cs;
  lp.coef.assign(coef.data(), coef.data() + k);
  // Undo the centring: y = ym + a (s - sm) + o' + sum c_e (r_e - m_e)  =>  o = ym + o' - a sm - ...
  double o = ym + lp.coef[1] - lp.coef[0] * sm;
  for (size_t e = 0; e < extra.size(); ++e) o -= lp.coef[2 + nd + e] * em[e];
  lp.coef[1] = o;
  lp.sse_fit = std::max(0.0, sse);
  lp.ok = std::isfinite(lp.sse_fit) && std::all_of(lp.coef.begin(), lp.coef.end(), [](double v) { return std::isfinite(v); });
  return lp;
}

double LinearPart::At(const FitContext& c, const double* s, size_t i, int drift_order, const std::vector<const double*>& extra) const {
  double v = a() * s[i] + o();
  const double tn = static_cast<double>(i) * c.dt * (1.0 / c.duration_s);
  double pw = 1.0;
  for (int j = 0; j < drift_order; ++j) {
    pw *= tn;
    v += coef[2 + j] * pw;
  }
  for (size_t k = 0; k < extra.size(); ++k) v += coef[2 + drift_order + k] * extra[k][i];
  return v;
}

std::vector<double> Evaluation::ValResidual(const FitContext& c) const {
  std::vector<double> e(c.n_val());
  for (size_t i = 0; i < e.size(); ++i) e[i] = c.Y()[c.val0 + i] - yhat[c.val0 + i];
  return e;
}

Status SensorRegressors(const FitContext& c, const ModelSpec& spec, std::vector<std::vector<double>>& out) {
  out.clear();
  if (spec.sensor_effects.empty()) return Status::Ok();
  auto es = physics::CreateEffects(spec.sensor_effects, c.dt);
  if (!es.ok()) return es.status();
  for (auto& e : *es) {
    out.emplace_back();
    SimulateSensorEffect(*e, c, out.back());
  }
  return Status::Ok();
}

Status ExtraRegressors(const FitContext& c, const ModelSpec& spec, std::vector<std::vector<double>>& out) {
  AFM_RETURN_IF_ERROR(SensorRegressors(c, spec, out));
  if (!spec.lateral_basis || spec.lateral_basis->empty()) return Status::Ok();
  auto tf = spec.ChainTf();
  if (!tf.ok()) return tf.status();
  auto sim = signal::LtiBatch::Create(*tf, c.dt);
  if (!sim.ok()) return sim.status();
  for (const auto& phi : *spec.lateral_basis) {
    out.emplace_back(phi.size());
    sim->Run(phi.data(), phi.size(), out.back().data());
  }
  return Status::Ok();
}

void SimulateSensorEffect(physics::Effect& e, const FitContext& c, std::vector<double>& out) {
  const size_t n = c.n;
  out.assign(n, 0.0);
  if (n == 0) return;
  // Step k (input u[k]) ends at t_{k+1}: it sees the contact state recorded at k + 1.
  std::vector<double> contact;
  if (c.in_contact.size() == n) {
    contact.assign(c.in_contact.begin() + 1, c.in_contact.end());
    contact.push_back(c.in_contact.back());
  }
  std::vector<double> ahead(n);
  e.Simulate(c.U().data(), n, contact.empty() ? nullptr : contact.data(), ahead.data());
  out[0] = ahead[0];  // settled at u[0]
  for (size_t k = 1; k < n; ++k) out[k] = ahead[k - 1];
}

Evaluation Evaluate(const FitContext& c, const ModelSpec& spec, int effect_params) {
  Evaluation ev;
  ev.spec = spec;
  std::vector<double> s;
  Status st = SimulateChain(spec, c.U(), c.dt, s);
  if (!st.ok()) {
    ev.error = st.message();
    return ev;
  }
  std::vector<std::vector<double>> sr;
  st = ExtraRegressors(c, spec, sr);
  if (!st.ok()) {
    ev.error = st.message();
    return ev;
  }
  std::vector<const double*> ex;
  for (const auto& r : sr) ex.push_back(r.data());
  ev.lin = SolveLinear(c, s.data(), spec.drift_order, ex);
  if (!ev.lin.ok) {
    ev.error = "linear least squares failed";
    return ev;
  }
  ev.yhat.resize(c.n);
  for (size_t i = 0; i < c.n; ++i) ev.yhat[i] = ev.lin.At(c, s.data(), i, spec.drift_order, ex);
  const auto& y = c.Y();
  double sf = 0, sv = 0;
  for (size_t i = c.fit0; i < c.fit1; ++i) sf += (y[i] - ev.yhat[i]) * (y[i] - ev.yhat[i]);
  for (size_t i = c.val0; i < c.val1; ++i) sv += (y[i] - ev.yhat[i]) * (y[i] - ev.yhat[i]);
  ev.mse_fit = sf / c.n_fit();
  ev.mse_val = sv / c.n_val();
  ev.fit_fit_percent = signal::FitPercent(y.data() + c.fit0, ev.yhat.data() + c.fit0, c.n_fit());
  ev.fit_val_percent = signal::FitPercent(y.data() + c.val0, ev.yhat.data() + c.val0, c.n_val());
  ev.params = 2 + spec.drift_order + effect_params;
  ev.ok = std::isfinite(ev.mse_val) && std::isfinite(ev.mse_fit);
  if (!ev.ok) ev.error = "non-finite residual";
  return ev;
}

}  // namespace afm::doctor
