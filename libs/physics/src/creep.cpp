#include "afm/physics/creep.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <string>

#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"

namespace afm::physics {
namespace {

Status Bad(const std::string& field, const std::string& what) { return Status::InvalidArgument("creep: " + field + " " + what); }

// Indices of samples kept for a plot: all for short records, else about max_points indices,
// log-spaced (dense at the start) or uniform.
std::vector<size_t> PlotIndices(size_t n, size_t max_points, bool log_spacing) {
  std::vector<size_t> idx;
  if (n <= max_points) {
    idx.resize(n);
    std::iota(idx.begin(), idx.end(), size_t{0});
    return idx;
  }
  if (!log_spacing) {
    const size_t stride = (n + max_points - 1) / max_points;
    for (size_t k = 0; k < n; k += stride) idx.push_back(k);
    if (idx.back() != n - 1) idx.push_back(n - 1);
    return idx;
  }
  const double lmax = std::log(static_cast<double>(n));
  size_t last = static_cast<size_t>(-1);
  for (size_t j = 0; j < max_points; ++j) {
    const size_t k = static_cast<size_t>(std::exp(lmax * j / (max_points - 1))) - 1;
    const size_t kk = std::min(k, n - 1);
    if (kk != last) idx.push_back(kk);
    last = kk;
  }
  return idx;
}

CreepCurve MakeCurve(const std::string& label, const std::vector<double>& z, double dt, size_t max_points, bool log_spacing,
                     double t_offset = 0.0) {
  CreepCurve c;
  c.label = label;
  for (size_t k : PlotIndices(z.size(), max_points, log_spacing)) {
    c.t_s.push_back(k * dt + t_offset);
    c.z_nm.push_back(z[k]);
  }
  return c;
}

// Polynomial helpers (ascending coefficients).
std::vector<double> PolyMul(const std::vector<double>& a, const std::vector<double>& b) {
  std::vector<double> c(a.size() + b.size() - 1, 0.0);
  for (size_t i = 0; i < a.size(); ++i)
    for (size_t j = 0; j < b.size(); ++j) c[i + j] += a[i] * b[j];
  return c;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
double LtiCreepParams::FastGain() const {
  double g = 1.0;
  for (size_t i = 0; i < pole_hz.size() && i < zero_hz.size(); ++i) g *= pole_hz[i] / zero_hz[i];
  return g;
}

std::vector<double> LtiCreepParams::StepResidues() const {
  const size_t m = pole_hz.size();
  std::vector<double> c(m, 0.0);
  for (size_t i = 0; i < m; ++i) {
    double num = 1.0, den = 1.0;
    for (size_t j = 0; j < m; ++j) {
      num *= 1.0 - pole_hz[i] / zero_hz[j];
      if (j != i) den *= 1.0 - pole_hz[i] / pole_hz[j];
    }
    c[i] = num / den;
  }
  return c;
}

double LtiCreepParams::StepResponse(double t_s) const {
  if (t_s < 0) return 0.0;
  const std::vector<double> c = StepResidues();
  double g = 1.0;
  for (size_t i = 0; i < c.size(); ++i) g -= c[i] * std::exp(-TwoPi(pole_hz[i]) * t_s);
  return g;
}

signal::ModalTf LtiCreepParams::ToModalTf() const {
  signal::ModalTf m;
  m.gain = 1.0;
  m.real_poles_hz = pole_hz;
  m.real_zeros_hz = zero_hz;
  // Sorted alike, so the realisation pairs each pole with its neighbouring zero (sections of
  // gain near 1 instead of a product of large and small section gains).
  std::sort(m.real_poles_hz.begin(), m.real_poles_hz.end());
  std::sort(m.real_zeros_hz.begin(), m.real_zeros_hz.end());
  return m;
}

const FieldTable<LtiCreepParams>& LtiCreepParams::Fields() {
  static const FieldTable<LtiCreepParams> t{"creep",
                                            {},
                                            {{"pole_hz", "poles_hz", "Hz", 1e-12, 1e6, 0, 12, &LtiCreepParams::pole_hz,
                                              "real poles of G_creep(s) = prod (s/wz + 1)/(s/wp + 1) (thesis eq. 2.74)"},
                                             {"zero_hz", "zeros_hz", "Hz", 1e-12, 1e6, 0, 12, &LtiCreepParams::zero_hz,
                                              "real zeros, as many as poles (relative degree zero, unit DC gain)"}}};
  return t;
}

Status LtiCreepParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateFields(Fields(), *this));
  if (zero_hz.size() != pole_hz.size())
    return Bad("zero_hz", "must have as many entries as pole_hz (relative degree zero): " + std::to_string(zero_hz.size()) + " vs " +
                              std::to_string(pole_hz.size()));
  for (size_t i = 0; i < pole_hz.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (std::fabs(pole_hz[i] - pole_hz[j]) <= 1e-9 * pole_hz[i])
        return Bad("pole_hz[" + std::to_string(i) + "]", "repeats pole_hz[" + std::to_string(j) + "] (poles must be distinct)");
  return Status::Ok();
}

Result<LtiCreepParams> LtiCreepParams::FromJson(const Json& j, const std::string& path, const LtiCreepParams& base) {
  JsonReader r(j, path);
  LtiCreepParams p = base;
  ReadFields(Fields(), r, p);
  if (r.ok() && p.zero_hz.size() != p.pole_hz.size()) r.fail("zero_hz", "must have as many entries as pole_hz (relative degree zero)");
  return FinishFromJson(r, std::move(p), path);
}

Json LtiCreepParams::ToJson() const { return Json{{"pole_hz", pole_hz}, {"zero_hz", zero_hz}}; }

void ReadCreepSection(JsonReader& r, LtiCreepParams* creep) {
  if (const Json* c = r.object("creep", false)) {
    auto cp = LtiCreepParams::FromJson(*c, r.path_of("creep"), LtiCreepParams::None());
    if (cp.ok())
      *creep = *cp;
    else
      r.merge(cp.status());
  }
}

Result<LtiCreep> LtiCreep::Create(const LtiCreepParams& p, double dt_s) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (!(dt_s > 0 && dt_s < 1e3)) return Bad("dt_s", "= " + FormatNumber(dt_s) + " out of range (0, 1e3) s");
  auto ss = p.ToModalTf().ToStateSpace();
  if (!ss.ok()) return ss.status();
  LtiCreep c;
  c.p_ = p;
  c.dt_ = dt_s;
  c.stepper_.Configure(signal::ZohDiscretize(*ss, dt_s));
  return c;
}

void LtiCreep::Reset() { stepper_.Reset(); }
void LtiCreep::SetSteadyState(double u) { stepper_.SetSteadyState(u); }

// ---------------------------------------------------------------------------------------------
Status LogCreepParams::Validate() const {
  if (!(gamma >= 0 && gamma <= 10)) return Bad("gamma", "= " + FormatNumber(gamma) + " out of range [0, 10]");
  if (!(t0_s > 0 && t0_s <= 1e4)) return Bad("t0_s", "= " + FormatNumber(t0_s) + " out of range (0, 1e4] s");
  if (!(fast_gain > 0 && fast_gain <= 100)) return Bad("fast_gain", "= " + FormatNumber(fast_gain) + " out of range (0, 100]");
  return Status::Ok();
}

Result<LogCreepParams> LogCreepParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  LogCreepParams p;
  p.gamma = r.number_or("gamma", p.gamma, 0, 10);
  p.t0_s = r.number_or("t0_s", p.t0_s, 1e-12, 1e4);
  p.fast_gain = r.number_or("fast_gain", p.fast_gain, 1e-12, 100);
  const std::string rule = r.choice_or("rule", "time_explicit", {"time_explicit", "superposition"});
  p.rule = rule == "superposition" ? LogCreepRule::kSuperposition : LogCreepRule::kTimeExplicit;
  return FinishFromJson(r, std::move(p), path);
}

Json LogCreepParams::ToJson() const {
  return Json{{"gamma", gamma},
              {"t0_s", t0_s},
              {"fast_gain", fast_gain},
              {"rule", rule == LogCreepRule::kSuperposition ? "superposition" : "time_explicit"}};
}

Result<LogCreep> LogCreep::Create(const LogCreepParams& p, double dt_s) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (!(dt_s > 0 && dt_s < 1e3)) return Bad("dt_s", "= " + FormatNumber(dt_s) + " out of range (0, 1e3) s");
  if (p.rule != LogCreepRule::kTimeExplicit) return Bad("rule", "superposition needs the input history: use LogCreepResponse (offline)");
  LogCreep c;
  c.p_ = p;
  c.dt_ = dt_s;
  return c;
}

void LogCreep::Reset() {
  started_ = false;
  t_ = 0;
  creep_ = 0;
}

double LogCreep::Step(double u) noexcept {
  if (!started_) {
    if (u == 0.0) return 0.0;
    started_ = true;
    t_ = 0.0;
  }
  const double z0 = p_.fast_gain * u;
  const double y = z0 + creep_;
  const double a = std::max(t_, p_.t0_s), b = std::max(t_ + dt_, p_.t0_s);
  if (b > a) creep_ += z0 * p_.gamma / std::log(10.0) * std::log(b / a);
  t_ += dt_;
  return y;
}

std::vector<double> LogCreepResponse(const LogCreepParams& p, const std::vector<double>& u, double dt_s) {
  std::vector<double> y(u.size(), 0.0);
  if (p.rule == LogCreepRule::kTimeExplicit) {
    auto c = LogCreep::Create(p, dt_s);
    if (!c.ok()) return y;
    for (size_t k = 0; k < u.size(); ++k) y[k] = c->Step(u[k]);
    return y;
  }
  // Superposition: every change of the held input is a step with its own time origin.
  std::vector<std::pair<size_t, double>> steps;
  double prev = 0.0;
  for (size_t k = 0; k < u.size(); ++k) {
    if (u[k] != prev) steps.emplace_back(k, u[k] - prev);
    prev = u[k];
  }
  const double inv_t0 = 1.0 / p.t0_s;
  for (size_t k = 0; k < u.size(); ++k) {
    double s = 0.0;
    for (const auto& [kj, du] : steps) {
      if (kj > k) break;
      const double t = (k - kj) * dt_s;
      s += du * (1.0 + p.gamma * std::log10(std::max(t * inv_t0, 1.0)));
    }
    y[k] = p.fast_gain * s;
  }
  return y;
}

// ---------------------------------------------------------------------------------------------
Status CreepFitOptions::Validate() const {
  if (!(std::isfinite(t_step_s))) return Bad("fit.t_step_s", "must be finite");
  if (!(min_pole_hz >= 0)) return Bad("fit.min_pole_hz", "must be >= 0 Hz (0 = automatic)");
  if (!(max_pole_hz >= 0)) return Bad("fit.max_pole_hz", "must be >= 0 Hz (0 = automatic)");
  if (min_pole_hz > 0 && max_pole_hz > 0 && !(max_pole_hz > min_pole_hz)) return Bad("fit.max_pole_hz", "must exceed min_pole_hz");
  if (starts < 1 || starts > 100) return Bad("fit.starts", "must be in [1, 100]");
  std::string err;
  if (!lm.IsValid(&err)) return Bad("fit.lm." + err, "");
  return Status::Ok();
}

Result<CreepLtiFit> FitCreepLti(const std::vector<double>& t_s, const std::vector<double>& z, int order, const CreepFitOptions& o) {
  AFM_RETURN_IF_ERROR(o.Validate());
  if (order < 1 || order > 8) return Bad("fit order", "= " + std::to_string(order) + " out of range [1, 8]");
  if (t_s.size() != z.size()) return Bad("fit z", "must have as many samples as t");
  if (!o.weights.empty() && o.weights.size() != t_s.size()) return Bad("fit weights", "must have as many entries as t (or none)");
  for (double w : o.weights)
    if (!(w > 0 && std::isfinite(w))) return Bad("fit weights", "must be positive and finite");
  auto weight = [&](size_t k) { return o.weights.empty() ? 1.0 : o.weights[k]; };
  // Baseline from the samples before the step; samples from the step on are fitted.
  double base = 0.0;
  int nbase = 0;
  std::vector<double> tau, y, since_first;  // since_first: t - t_first (prior_tail)
  std::vector<char> after;                  // prior_tail: the sample is at or after the step
  std::vector<double> wt;                   // the fitted samples' weights
  double min_dt = 1e300;
  for (size_t k = 0; k < t_s.size(); ++k) {
    if (!std::isfinite(t_s[k]) || !std::isfinite(z[k])) return Bad("fit data", "contains a non-finite sample");
    if (k > 0) {
      const double d = t_s[k] - t_s[k - 1];
      if (!(d > 0)) return Bad("fit t", "must be strictly increasing");
      min_dt = std::min(min_dt, d);
    }
    if (o.prior_tail) {                   // every sample is fitted
      if (t_s[k] >= o.t_step_s) ++nbase;  // counts the samples after the step here
      tau.push_back(t_s[k] - o.t_step_s);
      since_first.push_back(t_s[k] - t_s.front());
      after.push_back(t_s[k] >= o.t_step_s ? 1 : 0);
      y.push_back(z[k]);
      wt.push_back(weight(k));
    } else if (t_s[k] < o.t_step_s) {
      base += z[k];
      ++nbase;
    } else {
      tau.push_back(t_s[k] - o.t_step_s);
      y.push_back(z[k]);
      wt.push_back(weight(k));
    }
  }
  if (o.prior_tail) {
    const int n_after = nbase;
    if (n_after < 3 * order + 2)
      return Bad("fit data", "has " + std::to_string(n_after) + " samples after the step, need >= " + std::to_string(3 * order + 2));
    if (static_cast<int>(y.size()) - n_after < order + 1)
      return Bad("fit data", "has too few samples before the step for the prior tail (need >= order + 1)");
    base = y.front();
  } else if (nbase > 0) {
    base /= nbase;
  }
  for (double& v : y) v -= base;
  const int m = static_cast<int>(y.size());
  if (!o.prior_tail && m < 3 * order + 2)
    return Bad("fit data", "has " + std::to_string(m) + " samples after the step, need >= " + std::to_string(3 * order + 2));
  const double span = o.prior_tail ? since_first.back() : tau.back() - tau.front();
  if (!(span > 0)) return Bad("fit t", "must span a positive time after the step");
  const double fmin = o.min_pole_hz > 0 ? o.min_pole_hz : 0.05 / span;
  const double fmax = o.max_pole_hz > 0 ? o.max_pole_hz : 0.25 / min_dt;
  if (!(fmax > fmin)) return Bad("fit max_pole_hz", "must exceed min_pole_hz");
  double yscale = 0.0;
  for (double v : y) yscale = std::max(yscale, std::fabs(v));
  if (!(yscale > 0)) return Bad("fit z", "shows no step (constant data)");

  const Eigen::Map<const Eigen::VectorXd> T(tau.data(), m);
  const Eigen::VectorXd Y = Eigen::Map<const Eigen::VectorXd>(y.data(), m) / yscale;
  // Variable projection: for log pole frequencies theta (ln Hz), the amplitudes solve a linear
  // least-squares problem in the basis [1, -exp(-wp_i tau)]; with prior_tail [1, H(tau),
  // -H(tau) exp(-wp_i tau), exp(-wp_i (t - t_first))], Hv the step (off = 1: K is amplitude 1).
  const int off = o.prior_tail ? 1 : 0;
  Eigen::VectorXd Hv, S;
  if (o.prior_tail) {
    Hv.resize(m);
    for (int k = 0; k < m; ++k) Hv[k] = after[k] ? 1.0 : 0.0;
    S = Eigen::Map<const Eigen::VectorXd>(since_first.data(), m);
  }
  auto basis = [&](const signal::Vec& theta, Eigen::MatrixXd& Phi) {
    Phi.resize(m, 1 + off + order * (1 + off));
    Phi.col(0).setOnes();
    if (off) Phi.col(1) = Hv;
    for (int i = 0; i < order; ++i) {
      const double w = TwoPi(std::exp(theta[i]));
      if (off) {
        // exp of max(tau, 0): no overflow before the step, where H zeroes the column.
        Phi.col(off + 1 + i) = -(Hv.array() * (-w * T.array().max(0.0)).exp()).matrix();
        Phi.col(1 + off + order + i) = (-w * S.array()).exp().matrix();
      } else {
        Phi.col(i + 1) = -(-w * T.array()).exp().matrix();
      }
    }
  };
  const Eigen::VectorXd W = Eigen::Map<const Eigen::VectorXd>(wt.data(), m);
  const Eigen::VectorXd WY = W.cwiseProduct(Y);
  auto amplitudes = [&](const Eigen::MatrixXd& Phi) -> Eigen::VectorXd { return (W.asDiagonal() * Phi).colPivHouseholderQr().solve(WY); };
  Eigen::MatrixXd Phi;
  const signal::ResidualFn res = [&](const signal::Vec& theta, signal::Vec& r) {
    basis(theta, Phi);
    r = W.cwiseProduct(Phi * amplitudes(Phi) - Y);
  };
  const double L = std::log(fmin), H = std::log(fmax);
  signal::Vec lo = signal::Vec::Constant(order, L), hi = signal::Vec::Constant(order, H);
  // Initial pole spreads: sub-intervals [L + a (H - L), H - b (H - L)], poles log-uniform inside.
  const double margins[][2] = {{0.10, 0.10}, {0.20, 0.20}, {0.30, 0.05}, {0.05, 0.30},
                               {0.35, 0.35}, {0.15, 0.45}, {0.45, 0.15}, {0.25, 0.25}};
  signal::LeastSquaresOptions lm = o.lm;
  if (lm.parameter_scale.size() == 0) lm.parameter_scale = signal::Vec::Ones(order);
  CreepLtiFit best;
  signal::Vec best_theta;
  double best_cost = std::numeric_limits<double>::infinity();
  for (int s = 0; s < o.starts; ++s) {
    const double a = margins[s % 8][0], b = margins[s % 8][1];
    const double l0 = L + a * (H - L), h0 = H - b * (H - L);
    signal::Vec theta(order);
    for (int i = 0; i < order; ++i) theta[i] = order == 1 ? 0.5 * (l0 + h0) : l0 + (h0 - l0) * i / (order - 1);
    const signal::OptimizerSummary sum = signal::SolveLeastSquares(res, theta, lo, hi, lm);
    if (sum.usable() && sum.final_cost < best_cost) {
      best_cost = sum.final_cost;
      best_theta = theta;
      best.summary = sum;
    }
  }
  if (best_theta.size() == 0) return Bad("fit", "least squares failed: " + best.summary.BriefReport());
  basis(best_theta, Phi);
  const Eigen::VectorXd a = amplitudes(Phi) * yscale;
  const double K = a[off];
  if (!(std::fabs(K) > 0)) return Bad("fit", "final value is zero");
  // Sort poles ascending with their amplitudes.
  std::vector<int> ord(order);
  std::iota(ord.begin(), ord.end(), 0);
  std::sort(ord.begin(), ord.end(), [&](int i, int j) { return best_theta[i] < best_theta[j]; });
  std::vector<double> wp(order), b(order);
  for (int k = 0; k < order; ++k) {
    wp[k] = TwoPi(std::exp(best_theta[ord[k]]));
    b[k] = a[off + ord[k] + 1] / K;
  }
  if (o.prior_tail) {
    best.tail.resize(order);
    for (int k = 0; k < order; ++k) best.tail[k] = a[1 + off + order + ord[k]];
    best.t_first_s = t_s.front();
  }
  // Numerator of G(s)/K = 1 - sum_i b_i s / (s + wp_i):  N(s) = prod(s + wp) - sum b_i s prod_{j!=i}.
  std::vector<double> N{1.0};
  for (int i = 0; i < order; ++i) N = PolyMul(N, {wp[i], 1.0});
  for (int i = 0; i < order; ++i) {
    std::vector<double> q{0.0, -b[i]};
    for (int j = 0; j < order; ++j)
      if (j != i) q = PolyMul(q, {wp[j], 1.0});
    for (size_t k = 0; k < q.size(); ++k) N[k] += q[k];
  }
  const double lead = N[order];
  if (!(lead > 0))
    return Bad("fit", "fast gain " + FormatNumber(lead) +
                          " is not positive: the data has no instantaneous "
                          "response for a relative-degree-zero model of order " +
                          std::to_string(order));
  Eigen::MatrixXd Cm = Eigen::MatrixXd::Zero(order, order);
  for (int i = 0; i < order; ++i) Cm(0, i) = -N[order - 1 - i] / lead;
  for (int i = 1; i < order; ++i) Cm(i, i - 1) = 1.0;
  Eigen::EigenSolver<Eigen::MatrixXd> es(Cm);
  std::vector<double> wz;
  for (int i = 0; i < order; ++i) {
    const std::complex<double> root = es.eigenvalues()[i];
    if (std::fabs(root.imag()) > 1e-6 * std::abs(root) || !(root.real() < 0))
      return Bad("fit", "zero at s = " + FormatNumber(root.real()) + (root.imag() >= 0 ? "+" : "") + FormatNumber(root.imag()) +
                            "j rad/s is not real and in the left half plane: "
                            "order " +
                            std::to_string(order) + " is not supported by the data");
    wz.push_back(-root.real());
  }
  std::sort(wz.begin(), wz.end());
  best.model.pole_hz.resize(order);
  best.model.zero_hz.resize(order);
  for (int i = 0; i < order; ++i) {
    best.model.pole_hz[i] = wp[i] / TwoPi(1.0);
    best.model.zero_hz[i] = wz[i] / TwoPi(1.0);
  }
  AFM_RETURN_IF_ERROR(best.model.Validate());
  best.final_value = K;
  best.initial_value = o.prior_tail ? base + a[0] : base;
  best.rms_residual = std::sqrt(2.0 * best_cost / W.squaredNorm()) * yscale;  // per recorded sample (weights: sqrt of their counts)
  return best;
}

double CreepLtiFit::Evaluate(double t_s, double t_step_s) const {
  double v = initial_value + (t_s >= t_step_s ? final_value * model.StepResponse(t_s - t_step_s) : 0.0);
  for (size_t i = 0; i < tail.size() && i < model.pole_hz.size(); ++i)
    v += tail[i] * std::exp(-TwoPi(model.pole_hz[i]) * (t_s - t_first_s));
  return v;
}

// ---------------------------------------------------------------------------------------------
Status CreepReplayOptions::Validate() const {
  if (!(duration_s > 1 && duration_s <= 1e4)) return Bad("replay.duration_s", "out of range (1, 1e4] s");
  if (!(dt_s > 0 && dt_s <= 0.1)) return Bad("replay.dt_s", "out of range (0, 0.1] s");
  if (!(ramp_dt_s > 0 && ramp_dt_s <= ramp_fast_s / 4))
    return Bad("replay.ramp_dt_s", "must be in (0, ramp_fast_s / 4] to resolve the fast ramp");
  if (!(ramp_slow_s > ramp_fast_s && ramp_fast_s > 0)) return Bad("replay.ramp_slow_s", "must exceed ramp_fast_s > 0");
  if (!(ramp_duration_s > ramp_slow_s + 1 && ramp_duration_s / ramp_dt_s <= 1e8))
    return Bad("replay.ramp_duration_s", "must exceed ramp_slow_s + 1 s, at most 1e8 samples");
  if (!(ramp_amplitude_nm > 0)) return Bad("replay.ramp_amplitude_nm", "must be > 0");
  if (!(linearity_large_nm > linearity_small_nm && linearity_small_nm > 0))
    return Bad("replay.linearity_large_nm", "must exceed linearity_small_nm > 0");
  if (!(linearity_rate_nm_per_s > 0)) return Bad("replay.linearity_rate_nm_per_s", "must be > 0");
  if (!(linearity_large_nm / linearity_rate_nm_per_s + 1 < duration_s))
    return Bad("replay.linearity_rate_nm_per_s", "too slow: the ramp does not end within the record");
  if (!(double_step_nm > 0)) return Bad("replay.double_step_nm", "must be > 0");
  if (!(second_step_s > 0 && second_step_s < duration_s - 1)) return Bad("replay.second_step_s", "must be in (0, duration_s - 1) s");
  return Status::Ok();
}

Result<CreepReplay> ReplayThesisCreepExperiments(const LtiCreepParams& lti_p, const LogCreepParams& log_p_in, const CreepReplayOptions& o) {
  AFM_RETURN_IF_ERROR(lti_p.Validate());
  AFM_RETURN_IF_ERROR(log_p_in.Validate());
  AFM_RETURN_IF_ERROR(o.Validate());
  CreepReplay out;
  const double dt = o.dt_s;
  const size_t n = static_cast<size_t>(std::llround(o.duration_s / dt)) + 1;
  auto lti = LtiCreep::Create(lti_p, dt);
  if (!lti.ok()) return lti.status();
  auto run_lti = [&](LtiCreep& c, const std::vector<double>& u) {
    c.Reset();
    std::vector<double> y(u.size());
    for (size_t k = 0; k < u.size(); ++k) y[k] = c.Step(u[k]);
    return y;
  };
  const size_t kPlot = 2500;

  // 1. Step responses (Figs. 4-28, 4-29), 2 x 170 nm = 340 nm at t = 0.
  const double A = 2.0 * o.double_step_nm;
  const std::vector<double> u_step(n, A);
  const std::vector<double> z_lti = run_lti(*lti, u_step);
  out.fast_over_final = z_lti[0] / A;
  out.lti_creep_fraction_180s = (z_lti[n - 1] - z_lti[0]) / z_lti[n - 1];
  LogCreepParams log_p = log_p_in;
  log_p.rule = LogCreepRule::kTimeExplicit;
  if (o.fit_log_fast_gain) {
    double num = 0, den = 0;
    for (size_t k = 0; k < n; ++k) {
      const double t = k * dt;
      if (t < log_p.t0_s) continue;
      const double gl = 1.0 + log_p.gamma * std::log10(t / log_p.t0_s);
      num += gl * z_lti[k] / A;
      den += gl * gl;
    }
    log_p.fast_gain = num / den;
  }
  out.log_fast_gain = log_p.fast_gain;
  const std::vector<double> z_log = LogCreepResponse(log_p, u_step, dt);
  {
    double ss = 0;
    int cnt = 0;
    for (size_t k = 0; k < n; ++k)
      if (k * dt >= log_p.t0_s) {
        ss += std::pow((z_log[k] - z_lti[k]) / A, 2);
        ++cnt;
      }
    out.log_vs_lti_step_rms = std::sqrt(ss / std::max(cnt, 1));
  }
  out.step.push_back(MakeCurve("LTI creep model, 340 nm step", z_lti, dt, kPlot, true));
  out.step.push_back(MakeCurve("log model (gamma " + FormatNumber(log_p.gamma) + ", t0 " + FormatNumber(log_p.t0_s) + " s), 340 nm step",
                               z_log, dt, kPlot, true));

  // 2. Linearity (Fig. 4-26): saturated ramps at the same rate.
  {
    std::vector<double> u_big(n), u_small(n);
    for (size_t k = 0; k < n; ++k) {
      const double r = o.linearity_rate_nm_per_s * k * dt;
      u_big[k] = std::min(r, o.linearity_large_nm);
      u_small[k] = std::min(r, o.linearity_small_nm);
    }
    const std::vector<double> zb = run_lti(*lti, u_big);
    std::vector<double> zs = run_lti(*lti, u_small);
    const double ratio = o.linearity_large_nm / o.linearity_small_nm;
    for (double& v : zs) v *= ratio;
    const double t_after = o.linearity_large_nm / o.linearity_rate_nm_per_s + 1.0;
    for (size_t k = 0; k < n; ++k)
      if (k * dt >= t_after)
        out.linearity_max_rel_diff = std::max(out.linearity_max_rel_diff, std::fabs(zb[k] - zs[k]) / o.linearity_large_nm);
    out.linearity.push_back(MakeCurve(FormatNumber(o.linearity_large_nm) + " nm", zb, dt, kPlot, false));
    out.linearity.push_back(MakeCurve(FormatNumber(o.linearity_small_nm) + " nm x " + FormatNumber(ratio), zs, dt, kPlot, false));
  }

  // 3. Ramp rate (Fig. 4-27): same amplitude ramped over 200 us and 10 ms.
  {
    auto fine = LtiCreep::Create(lti_p, o.ramp_dt_s);
    if (!fine.ok()) return fine.status();
    const size_t nr = static_cast<size_t>(std::llround(o.ramp_duration_s / o.ramp_dt_s)) + 1;
    std::vector<double> zf(nr), zsl(nr);
    for (int which = 0; which < 2; ++which) {
      const double tr = which == 0 ? o.ramp_fast_s : o.ramp_slow_s;
      fine->Reset();
      std::vector<double>& zz = which == 0 ? zf : zsl;
      for (size_t k = 0; k < nr; ++k) {
        const double t = k * o.ramp_dt_s;
        zz[k] = fine->Step(o.ramp_amplitude_nm * std::min(t / tr, 1.0));
      }
    }
    const double t_after = o.ramp_slow_s + 0.1;
    for (size_t k = 0; k < nr; ++k)
      if (k * o.ramp_dt_s >= t_after)
        out.ramp_max_rel_diff_after = std::max(out.ramp_max_rel_diff_after, std::fabs(zf[k] - zsl[k]) / o.ramp_amplitude_nm);
    out.ramp_rel_diff_end = std::fabs(zf[nr - 1] - zsl[nr - 1]) / o.ramp_amplitude_nm;
    out.ramps.push_back(MakeCurve("ramp over " + FormatNumber(o.ramp_fast_s * 1e6) + " us", zf, o.ramp_dt_s, kPlot, true));
    out.ramps.push_back(MakeCurve("ramp over " + FormatNumber(o.ramp_slow_s * 1e3) + " ms", zsl, o.ramp_dt_s, kPlot, true));
  }

  // 4. Double step (Fig. 4-30).
  {
    const size_t k1 = static_cast<size_t>(std::llround(o.second_step_s / dt));
    std::vector<double> u2(n);
    for (size_t k = 0; k < n; ++k) u2[k] = k < k1 ? o.double_step_nm : 2.0 * o.double_step_nm;
    const std::vector<double> z2_lti = run_lti(*lti, u2);
    const std::vector<double> z2_log = LogCreepResponse(log_p, u2, dt);
    LogCreepParams sup = log_p;
    sup.rule = LogCreepRule::kSuperposition;
    const std::vector<double> z2_sup = LogCreepResponse(sup, u2, dt);
    const double D = lti_p.FastGain();
    const double t1 = k1 * dt;
    out.double_creep_at_t1_nm = o.double_step_nm * (lti_p.StepResponse(t1) - D);
    // Thesis's graphical LTI prediction: the 340 nm curve from t* where its creep equals the
    // creep state at t1 (bisection on the monotone step response).
    const double target = D + out.double_creep_at_t1_nm / A;  // g(t*) = target
    double ta = 0.0, tb = t1;
    for (int it = 0; it < 200; ++it) {
      const double tm = 0.5 * (ta + tb);
      (lti_p.StepResponse(tm) < target ? ta : tb) = tm;
    }
    const double t_star = 0.5 * (ta + tb);
    std::vector<double> z2_state(n, 0.0);
    for (size_t k = 0; k < n; ++k) z2_state[k] = k < k1 ? z2_lti[k] : A * lti_p.StepResponse(t_star + (k - k1) * dt);
    out.double_creep_after_lti_nm = z2_lti[n - 1] - z2_lti[k1];
    out.double_creep_after_log_nm = z2_log[n - 1] - z2_log[k1];
    out.double_creep_after_superposition_nm = z2_sup[n - 1] - z2_sup[k1];
    for (size_t k = k1; k < n; ++k) {
      const double c_lti = z2_lti[k] - z2_lti[k1];
      out.double_max_discrepancy_log_nm = std::max(out.double_max_discrepancy_log_nm, std::fabs((z2_log[k] - z2_log[k1]) - c_lti));
      out.state_matched_max_diff_nm = std::max(out.state_matched_max_diff_nm, std::fabs(z2_state[k] - z2_lti[k]));
    }
    auto after = [&](const std::string& label, const std::vector<double>& z) {
      std::vector<double> rel(z.begin() + static_cast<long>(k1), z.end());
      const double z1 = rel.front();
      for (double& x : rel) x -= z1;
      return MakeCurve(label, rel, dt, kPlot, true);
    };
    out.double_step_after.push_back(after("LTI (170 + 170 nm)", z2_lti));
    out.double_step_after.push_back(after("log, time-explicit (thesis's reading)", z2_log));
    out.double_step_after.push_back(after("log, superposition", z2_sup));
    out.double_step_after.push_back(after("340 nm curve from the matching creep state", z2_state));
    // Full curves.
    out.double_step.push_back(MakeCurve("LTI, 340 nm at t = 0", z_lti, dt, kPlot, false));
    out.double_step.push_back(MakeCurve("LTI, 170 nm + 170 nm at " + FormatNumber(t1) + " s", z2_lti, dt, kPlot, false));
    out.double_step.push_back(MakeCurve("log (time-explicit, thesis), 170 + 170 nm", z2_log, dt, kPlot, false));
    out.double_step.push_back(MakeCurve("log (superposition), 170 + 170 nm", z2_sup, dt, kPlot, false));
    out.double_step.push_back(MakeCurve("340 nm curve from the matching creep state (thesis f(e,V))", z2_state, dt, kPlot, false));
  }
  return out;
}

}  // namespace afm::physics
