#include "afm/signal/optimize.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <vector>

#include "afm/core/validate.hpp"

namespace afm::signal {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

bool SetError(std::string* error, const std::string& what) {
  if (error) *error = what;
  return false;
}

// Fills lo/hi with the bounds (+-inf when empty); false with a message on a bad box.
bool PrepareBounds(int n, const Vec& lower, const Vec& upper, Vec& lo, Vec& hi, std::string* err) {
  if (lower.size() != 0 && lower.size() != n)
    return SetError(err, "lower: has " + std::to_string(lower.size()) + " entries, expected 0 or " + std::to_string(n));
  if (upper.size() != 0 && upper.size() != n)
    return SetError(err, "upper: has " + std::to_string(upper.size()) + " entries, expected 0 or " + std::to_string(n));
  lo = lower.size() ? lower : Vec::Constant(n, -kInf);
  hi = upper.size() ? upper : Vec::Constant(n, kInf);
  for (int i = 0; i < n; ++i) {
    if (std::isnan(lo[i]) || std::isnan(hi[i])) return SetError(err, "bounds: entry " + std::to_string(i) + " is NaN");
    if (lo[i] > hi[i])
      return SetError(err, "bounds: lower[" + std::to_string(i) + "] = " + FormatNumber(lo[i]) + " > upper[" + std::to_string(i) +
                               "] = " + FormatNumber(hi[i]));
  }
  return true;
}

Vec Clamp(const Vec& p, const Vec& lo, const Vec& hi) { return p.cwiseMax(lo).cwiseMin(hi); }

bool ScaleFrom(const Vec& given, const Vec& p0, Vec& s, std::string* err) {
  const int n = static_cast<int>(p0.size());
  if (given.size() != 0) {
    if (given.size() != n)
      return SetError(err, "parameter_scale: has " + std::to_string(given.size()) + " entries, expected 0 or " + std::to_string(n));
    for (int i = 0; i < n; ++i)
      if (!(given[i] > 0 && std::isfinite(given[i])))
        return SetError(err, "parameter_scale[" + std::to_string(i) + "]: must be finite and > 0");
    s = given;
    return true;
  }
  s.resize(n);
  for (int i = 0; i < n; ++i) {
    const double a = std::fabs(p0[i]);
    s[i] = (a == 0.0 || !std::isfinite(a)) ? 1.0 : std::max(a, 1e-12);
  }
  return true;
}

bool AllFinite(const Vec& v) { return v.allFinite(); }

// What every solver checks before its first evaluation: at least one parameter, valid options
// (Options::IsValid), bounds of 0 or n entries with lower <= upper (lo, hi: the bounds, +-inf where
// none), a finite start point. False with s->message naming the first failure otherwise.
template <typename Options>
bool AcceptStart(const Vec& p, const Vec& lower, const Vec& upper, const Options& o, Vec& lo, Vec& hi, OptimizerSummary* s) {
  std::string err;
  const int n = static_cast<int>(p.size());
  if (n < 1) {
    s->message = "p: no parameters";
    return false;
  }
  if (!o.IsValid(&err)) {
    s->message = "options." + err;
    return false;
  }
  if (!PrepareBounds(n, lower, upper, lo, hi, &err) || !p.allFinite()) {
    s->message = err.empty() ? "p: start point not finite" : err;
    return false;
  }
  return true;
}

}  // namespace

const char* TerminationName(Termination t) {
  switch (t) {
    case Termination::kGradientTolerance:
      return "gradient_tolerance";
    case Termination::kFunctionTolerance:
      return "function_tolerance";
    case Termination::kParameterTolerance:
      return "parameter_tolerance";
    case Termination::kMaxIterations:
      return "max_iterations";
    case Termination::kMaxEvaluations:
      return "max_evaluations";
    case Termination::kNoProgress:
      return "no_progress";
    case Termination::kInvalidInput:
      return "invalid_input";
    case Termination::kNonFiniteStart:
      return "non_finite_start";
    case Termination::kResidualSizeChanged:
      return "residual_size_changed";
  }
  return "unknown";
}

bool OptimizerSummary::converged() const {
  return termination == Termination::kGradientTolerance || termination == Termination::kFunctionTolerance ||
         termination == Termination::kParameterTolerance;
}

bool OptimizerSummary::usable() const {
  return converged() || termination == Termination::kMaxIterations || termination == Termination::kMaxEvaluations ||
         termination == Termination::kNoProgress;
}

std::string OptimizerSummary::BriefReport() const {
  std::ostringstream os;
  os << TerminationName(termination) << ": cost " << initial_cost << " -> " << final_cost << " in " << iterations << " iterations, "
     << evaluations << " evaluations";
  if (!message.empty()) os << " (" << message << ")";
  return os.str();
}

bool LeastSquaresOptions::IsValid(std::string* error) const {
  if (max_iterations < 1) return SetError(error, "max_iterations: must be >= 1");
  if (max_evaluations < 1) return SetError(error, "max_evaluations: must be >= 1");
  if (!(function_tolerance >= 0 && function_tolerance < 1)) return SetError(error, "function_tolerance: must be in [0, 1)");
  if (!(gradient_tolerance >= 0)) return SetError(error, "gradient_tolerance: must be >= 0");
  if (!(parameter_tolerance >= 0)) return SetError(error, "parameter_tolerance: must be >= 0");
  if (!(initial_damping > 0 && std::isfinite(initial_damping))) return SetError(error, "initial_damping: must be finite and > 0");
  if (!(max_damping > initial_damping)) return SetError(error, "max_damping: must be > initial_damping");
  if (!(relative_step > 0 && relative_step <= 0.1)) return SetError(error, "relative_step: must be in (0, 0.1]");
  for (int i = 0; i < parameter_scale.size(); ++i)
    if (!(parameter_scale[i] > 0 && std::isfinite(parameter_scale[i])))
      return SetError(error, "parameter_scale[" + std::to_string(i) + "]: must be finite and > 0");
  return true;
}

bool NelderMeadOptions::IsValid(std::string* error) const {
  if (max_iterations < 1) return SetError(error, "max_iterations: must be >= 1");
  if (max_evaluations < 1) return SetError(error, "max_evaluations: must be >= 1");
  if (!(function_tolerance >= 0)) return SetError(error, "function_tolerance: must be >= 0");
  if (!(absolute_function_tolerance >= 0)) return SetError(error, "absolute_function_tolerance: must be >= 0");
  if (!(parameter_tolerance >= 0)) return SetError(error, "parameter_tolerance: must be >= 0");
  if (!(initial_step > 0 && initial_step <= 10)) return SetError(error, "initial_step: must be in (0, 10]");
  if (restarts < 0) return SetError(error, "restarts: must be >= 0");
  for (int i = 0; i < parameter_scale.size(); ++i)
    if (!(parameter_scale[i] > 0 && std::isfinite(parameter_scale[i])))
      return SetError(error, "parameter_scale[" + std::to_string(i) + "]: must be finite and > 0");
  return true;
}

bool NumericalJacobian(const ResidualFn& residuals, const Vec& p, const Vec& r0, const Vec& lower, const Vec& upper, const Vec& scale,
                       double relative_step, bool central, Mat& J, int* evaluations) {
  const int n = static_cast<int>(p.size());
  const int m = static_cast<int>(r0.size());
  J.resize(m, n);
  Vec q = p, rp(m), rm(m);
  for (int i = 0; i < n; ++i) {
    const double lo = lower.size() ? lower[i] : -kInf;
    const double hi = upper.size() ? upper[i] : kInf;
    double h = relative_step * (scale.size() ? scale[i] : std::max(std::fabs(p[i]), 1.0));
    const double room_up = hi - p[i], room_dn = p[i] - lo;
    if (room_up <= 0 && room_dn <= 0) {  // fixed parameter (lower == upper)
      J.col(i).setZero();
      continue;
    }
    if (central && room_up >= h && room_dn >= h) {
      q[i] = p[i] + h;
      residuals(q, rp);
      q[i] = p[i] - h;
      residuals(q, rm);
      q[i] = p[i];
      if (evaluations) *evaluations += 2;
      if (rp.size() != m || rm.size() != m || !AllFinite(rp) || !AllFinite(rm)) return false;
      J.col(i) = (rp - rm) / (2.0 * h);
      continue;
    }
    // One-sided, into the box; shrink the step if the box is narrower than h.
    double step;
    if (room_up >= h)
      step = h;
    else if (room_dn >= h)
      step = -h;
    else
      step = room_up >= room_dn ? room_up : -room_dn;
    q[i] = p[i] + step;
    residuals(q, rp);
    q[i] = p[i];
    if (evaluations) *evaluations += 1;
    if (rp.size() != m || !AllFinite(rp)) return false;
    J.col(i) = (rp - r0) / step;
  }
  return true;
}

OptimizerSummary SolveLeastSquares(const ResidualFn& residuals, Vec& p, const Vec& lower, const Vec& upper, const LeastSquaresOptions& o) {
  OptimizerSummary s;
  std::string err;
  const int n = static_cast<int>(p.size());
  Vec lo, hi, scale;
  if (!AcceptStart(p, lower, upper, o, lo, hi, &s)) return s;
  if (!ScaleFrom(o.parameter_scale, p, scale, &err)) {
    s.message = err;
    return s;
  }
  Vec x = Clamp(p, lo, hi);
  Vec r;
  residuals(x, r);
  s.evaluations = 1;
  const int m = static_cast<int>(r.size());
  s.num_residuals = m;
  if (m < 1) {
    s.message = "residual functor produced no residuals";
    return s;
  }
  if (!AllFinite(r)) {
    s.termination = Termination::kNonFiniteStart;
    s.message = "residuals not finite at the start point";
    return s;
  }
  double cost = 0.5 * r.squaredNorm();
  s.initial_cost = s.final_cost = cost;
  bool size_changed = false;
  const ResidualFn checked = [&](const Vec& q, Vec& out) {
    residuals(q, out);
    if (out.size() != m) size_changed = true;
  };

  Mat J, A;
  Vec g, r_new;
  double mu = -1.0, nu = 2.0;
  bool need_jacobian = true;
  s.termination = Termination::kMaxIterations;
  for (s.iterations = 0; s.iterations < o.max_iterations;) {
    if (need_jacobian) {
      if (!NumericalJacobian(checked, x, r, lo, hi, scale, o.relative_step, o.central_differences, J, &s.evaluations)) {
        s.termination = size_changed ? Termination::kResidualSizeChanged : Termination::kNoProgress;
        s.message = size_changed ? "residual count changed while differentiating" : "non-finite residual while differentiating";
        break;
      }
      g = J.transpose() * r;
      A = J.transpose() * J;
      need_jacobian = false;
      if (mu < 0) mu = o.initial_damping * std::max(A.diagonal().maxCoeff(), 1e-300);
      // Projected-gradient (KKT) test.
      const double pg = (x - Clamp(x - g, lo, hi)).cwiseAbs().maxCoeff();
      if (pg <= o.gradient_tolerance) {
        s.termination = Termination::kGradientTolerance;
        break;
      }
    }
    if (s.evaluations >= o.max_evaluations) {
      s.termination = Termination::kMaxEvaluations;
      break;
    }
    // Active set: on a bound with the descent direction -g pointing out of the box.
    std::vector<int> free;
    for (int i = 0; i < n; ++i) {
      const bool at_lo = x[i] <= lo[i] && g[i] > 0;
      const bool at_hi = x[i] >= hi[i] && g[i] < 0;
      if (!(at_lo || at_hi) && lo[i] < hi[i]) free.push_back(i);
    }
    if (free.empty()) {
      s.termination = Termination::kGradientTolerance;
      s.message = "all parameters held by their bounds";
      break;
    }
    const int nf = static_cast<int>(free.size());
    Mat Af(nf, nf);
    Vec gf(nf);
    const double maxdiag = std::max(A.diagonal().maxCoeff(), 1e-300);
    for (int a = 0; a < nf; ++a) {
      gf[a] = g[free[a]];
      for (int b = 0; b < nf; ++b) Af(a, b) = A(free[a], free[b]);
      Af(a, a) += mu * std::max(A(free[a], free[a]), 1e-15 * maxdiag);
    }
    Eigen::LDLT<Mat> ldlt(Af);
    Vec step = Vec::Zero(n);
    bool solved = ldlt.info() == Eigen::Success;
    if (solved) {
      Vec df = ldlt.solve(-gf);
      solved = df.allFinite();
      for (int a = 0; a < nf && solved; ++a) step[free[a]] = df[a];
    }
    ++s.iterations;
    if (!solved) {
      mu *= nu;
      nu *= 2;
      if (mu > o.max_damping) {
        s.termination = Termination::kNoProgress;
        s.message = "damped normal equations not solvable";
        break;
      }
      continue;
    }
    const Vec x_new = Clamp(x + step, lo, hi);
    const Vec h = x_new - x;
    if (h.norm() <= o.parameter_tolerance * (x.norm() + o.parameter_tolerance)) {
      s.termination = Termination::kParameterTolerance;
      break;
    }
    residuals(x_new, r_new);
    ++s.evaluations;
    if (r_new.size() != m) {
      s.termination = Termination::kResidualSizeChanged;
      s.message = "residual count changed from " + std::to_string(m) + " to " + std::to_string(r_new.size());
      break;
    }
    const double cost_new = AllFinite(r_new) ? 0.5 * r_new.squaredNorm() : kInf;
    const double predicted = -(g.dot(h) + 0.5 * h.dot(A * h));
    const double actual = cost - cost_new;
    if (std::isfinite(cost_new) && actual > 0 && predicted > 0) {
      const double rho = actual / predicted;
      const double cost_old = cost;
      x = x_new;
      r = r_new;
      cost = cost_new;
      mu *= std::max(1.0 / 3.0, 1.0 - std::pow(2.0 * rho - 1.0, 3));
      nu = 2.0;
      need_jacobian = true;
      if (actual <= o.function_tolerance * cost_old) {
        s.termination = Termination::kFunctionTolerance;
        break;
      }
    } else {
      mu *= nu;
      nu *= 2.0;
      if (mu > o.max_damping) {
        s.termination = Termination::kNoProgress;
        s.message = "no descent step found (damping limit)";
        break;
      }
    }
    if (s.evaluations >= o.max_evaluations) {
      s.termination = Termination::kMaxEvaluations;
      break;
    }
  }
  p = x;
  s.final_cost = cost;
  return s;
}

OptimizerSummary MinimizeNelderMead(const ObjectiveFn& objective, Vec& p, const Vec& lower, const Vec& upper, const NelderMeadOptions& o) {
  OptimizerSummary s;
  std::string err;
  const int n = static_cast<int>(p.size());
  Vec lo, hi, scale;
  if (!AcceptStart(p, lower, upper, o, lo, hi, &s)) return s;
  if (o.parameter_scale.size() != 0) {
    if (!ScaleFrom(o.parameter_scale, p, scale, &err)) {
      s.message = "options." + err;
      return s;
    }
  } else {
    scale.resize(n);
    for (int i = 0; i < n; ++i) scale[i] = std::max(std::fabs(p[i]), 1.0);
  }
  const double alpha = 1.0;
  const bool adaptive = o.adaptive && n >= 2;  // Gao-Han reduce to degenerate values for n = 1
  const double gamma = adaptive ? 1.0 + 2.0 / n : 2.0;
  const double rho = adaptive ? 0.75 - 0.5 / n : 0.5;
  const double sigma = adaptive ? 1.0 - 1.0 / n : 0.5;

  auto eval = [&](const Vec& v) {
    ++s.evaluations;
    const double f = objective(v);
    return std::isfinite(f) ? f : kInf;
  };
  Vec best = Clamp(p, lo, hi);
  double fbest = eval(best);
  s.initial_cost = fbest;
  if (!std::isfinite(fbest)) {
    s.termination = Termination::kNonFiniteStart;
    s.message = "objective not finite at the start point";
    return s;
  }
  std::vector<Vec> v(n + 1, Vec(n));
  std::vector<double> f(n + 1);
  std::vector<int> idx(n + 1);
  auto build_simplex = [&](const Vec& x0, double f0) {
    v[0] = x0;
    f[0] = f0;
    for (int j = 0; j < n; ++j) {
      Vec y = x0;
      const double h = o.initial_step * scale[j];
      y[j] = (x0[j] + h <= hi[j]) ? x0[j] + h : x0[j] - h;
      y = Clamp(y, lo, hi);
      v[j + 1] = y;
      f[j + 1] = eval(y);
    }
  };
  build_simplex(best, fbest);
  int restarts_left = o.restarts;
  s.termination = Termination::kMaxIterations;
  Vec c(n), xr(n), xe(n), xc(n);
  for (s.iterations = 0; s.iterations < o.max_iterations;) {
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return f[a] < f[b]; });
    const int ib = idx[0], iw = idx[n], is = idx[n - 1];
    double fspread = 0.0, diam = 0.0;
    for (int j = 1; j <= n; ++j) {
      fspread = std::max(fspread, f[idx[j]] - f[ib]);
      diam = std::max(diam, ((v[idx[j]] - v[ib]).cwiseAbs().cwiseQuotient(scale)).maxCoeff());
    }
    if (!std::isfinite(fspread)) fspread = kInf;
    const bool conv = fspread <= o.function_tolerance * std::fabs(f[ib]) + o.absolute_function_tolerance && diam <= o.parameter_tolerance;
    if (conv) {
      const bool improved = f[ib] < fbest - o.function_tolerance * std::fabs(fbest) - o.absolute_function_tolerance;
      const bool first = restarts_left == o.restarts;
      best = v[ib];
      fbest = f[ib];
      if (restarts_left > 0 && (first || improved)) {
        --restarts_left;
        build_simplex(best, fbest);
        continue;
      }
      s.termination = (fspread <= o.function_tolerance * std::fabs(f[ib]) + o.absolute_function_tolerance)
                          ? Termination::kFunctionTolerance
                          : Termination::kParameterTolerance;
      break;
    }
    if (s.evaluations >= o.max_evaluations) {
      s.termination = Termination::kMaxEvaluations;
      break;
    }
    ++s.iterations;
    c.setZero();
    for (int j = 0; j < n; ++j) c += v[idx[j]];
    c /= n;
    xr = Clamp(c + alpha * (c - v[iw]), lo, hi);
    const double fr = eval(xr);
    if (fr < f[ib]) {
      xe = Clamp(c + gamma * (xr - c), lo, hi);
      const double fe = eval(xe);
      if (fe < fr) {
        v[iw] = xe;
        f[iw] = fe;
      } else {
        v[iw] = xr;
        f[iw] = fr;
      }
      continue;
    }
    if (fr < f[is]) {
      v[iw] = xr;
      f[iw] = fr;
      continue;
    }
    bool shrink = false;
    if (fr < f[iw]) {  // outside contraction
      xc = Clamp(c + rho * (xr - c), lo, hi);
      const double fc = eval(xc);
      if (fc <= fr) {
        v[iw] = xc;
        f[iw] = fc;
      } else {
        shrink = true;
      }
    } else {  // inside contraction
      xc = Clamp(c + rho * (v[iw] - c), lo, hi);
      const double fc = eval(xc);
      if (fc < f[iw]) {
        v[iw] = xc;
        f[iw] = fc;
      } else {
        shrink = true;
      }
    }
    if (shrink) {
      for (int j = 1; j <= n; ++j) {
        const int k = idx[j];
        v[k] = Clamp(v[ib] + sigma * (v[k] - v[ib]), lo, hi);
        f[k] = eval(v[k]);
      }
    }
  }
  for (int j = 0; j <= n; ++j)
    if (f[j] < fbest) {
      fbest = f[j];
      best = v[j];
    }
  p = best;
  s.final_cost = fbest;
  return s;
}

Vec ParameterStdErrors(const Mat& J, double cost) {
  const int m = static_cast<int>(J.rows()), n = static_cast<int>(J.cols());
  Vec out = Vec::Constant(n, kInf);
  if (m <= n || n == 0) return out;
  Eigen::JacobiSVD<Mat> svd(J, Eigen::ComputeThinU | Eigen::ComputeThinV);
  const Vec& sv = svd.singularValues();
  const double tol = std::max(m, n) * std::numeric_limits<double>::epsilon() * (sv.size() ? sv[0] : 0.0);
  const double sigma2 = 2.0 * cost / (m - n);
  const Mat& V = svd.matrixV();
  for (int i = 0; i < n; ++i) {
    double var = 0.0;
    bool ok = true;
    for (int k = 0; k < sv.size(); ++k) {
      if (sv[k] <= tol) {
        if (std::fabs(V(i, k)) > 1e-12) ok = false;
        continue;
      }
      var += V(i, k) * V(i, k) / (sv[k] * sv[k]);
    }
    if (ok) out[i] = std::sqrt(var * sigma2);
  }
  return out;
}

}  // namespace afm::signal
