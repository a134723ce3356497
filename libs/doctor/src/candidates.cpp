#include "afm/doctor/candidates.hpp"

#include <unsupported/Eigen/MatrixFunctions>

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/signal/optimize.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::doctor {

namespace {

using Vec = Eigen::VectorXd;

std::string Fmt(double x, int prec = 3) {
  std::ostringstream o;
  o.precision(prec);
  o << x;
  return o.str();
}

// BIC on the fitting part with the effective sample count.
double BicFit(const FitContext& c, double sse, int k) {
  return signal::Bic(c.n_eff_fit(), sse / c.n_fit(), k);
}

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
void ModeRegressors(const double* u, size_t n, double f_hz, double zeta, double dt, double* r0,
                    double* r1) {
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
    out[k] = 0.5 * (2.0 * p1 + (p2 - p0) * t + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t * t +
                    (3.0 * (p1 - p2) + p3 - p0) * t * t * t);
  }
}

// Simulate the LTI part of `base` applied to an input-side signal x.
Status BaseLti(const FitContext& c, const ModelSpec& base, const std::vector<double>& x,
               std::vector<double>& out) {
  auto tf = base.ChainTf();
  if (!tf.ok()) return tf.status();
  auto sim = LtiSim::Create(*tf, c.dt);
  if (!sim.ok()) return sim.status();
  out.resize(x.size());
  sim->Run(x.data(), x.size(), out.data());
  return Status::Ok();
}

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

double SignOf(double a) { return a < 0 ? -1.0 : 1.0; }

// ------------------------------------------------------------------------------------------
// Drift: y += d1 (t/T) + d2 (t/T)^2 (does not follow the input; thesis 4.9: ~1.4 A/s).
class DriftCandidate final : public Candidate {
 public:
  std::string effect() const override { return "drift"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<DriftCandidate>(*this); }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    double best = std::numeric_limits<double>::infinity();
    for (int ord = 1; ord <= 2; ++ord) {
      LinearPart lp = SolveLinear(c, s.data(), base.drift_order + ord);
      if (!lp.ok) continue;
      const double ic = BicFit(c, lp.sse_fit, 2 + base.drift_order + ord);
      if (ic < best) {
        best = ic;
        order_ = ord;
      }
    }
    variant_ = order_ == 1 ? "linear in time" : "quadratic in time";
    return std::isfinite(best) ? Status::Ok() : Status::Error("drift: no fit");
  }
  void Apply(ModelSpec& spec) const override { spec.drift_order += order_; }
  int params() const override { return order_; }
  JointRole joint_role() const override { return JointRole::kOutput; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    const int o0 = ev.spec.drift_order - order_;
    const double T = c.duration_s;
    const double d1 = ev.lin.coef[2 + o0];
    j["rate_per_s"] = d1 / T;  // output units per second at t = 0
    if (order_ >= 2) j["curvature_per_s2"] = 2.0 * ev.lin.coef[3 + o0] / (T * T);
    double total = 0;
    for (int k = 0; k < order_; ++k) total += ev.lin.coef[2 + o0 + k];
    j["change_over_record"] = total;  // output units, from t = 0 to t = T
    j["order"] = order_;
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    const int o0 = ev.spec.drift_order - order_;
    double total = 0;
    for (int k = 0; k < order_; ++k) total += ev.lin.coef[2 + o0 + k];
    return "The output wanders with time independently of the input: a " + variant_ +
           " drift of " + Fmt(total) + " output units over the " + Fmt(c.duration_s) +
           " s record (" + Fmt(ev.lin.coef[2 + o0] / c.duration_s) +
           " per s), which the nominal model, having no term in time alone, leaves out.";
  }

 private:
  int order_ = 1;
};

// ------------------------------------------------------------------------------------------
// Anhysteretic nonlinear sensitivity (thesis 4.8; physics/sensitivity.hpp):
// v = u + U (c2 x^2 + c3 x^3 + c5 x^5), x = u / U; variants odd (c3, c5), cubic (c2, c3), full.
class SensitivityCandidate final : public Candidate {
 public:
  std::string effect() const override { return "sensitivity_nonlinearity"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<SensitivityCandidate>(*this); }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    const double U = c.u_absmax;
    const auto& u = c.U();
    std::vector<double> x2(c.n), x3(c.n), x5(c.n), r2, r3, r5;
    for (size_t i = 0; i < c.n; ++i) {
      const double x = u[i] / U;
      x2[i] = U * x * x;
      x3[i] = U * x * x * x;
      x5[i] = x3[i] * x * x;
    }
    AFM_RETURN_IF_ERROR(BaseLti(c, base, x2, r2));
    AFM_RETURN_IF_ERROR(BaseLti(c, base, x3, r3));
    AFM_RETURN_IF_ERROR(BaseLti(c, base, x5, r5));
    struct Var {
      const char* name;
      std::vector<int> terms;  // 2, 3, 5
    };
    const Var vars[] = {{"odd (x^3, x^5)", {3, 5}}, {"cubic (x^2, x^3)", {2, 3}}, {"full (x^2, x^3, x^5)", {2, 3, 5}}};
    double best = std::numeric_limits<double>::infinity();
    const int nd = base.drift_order;
    for (const auto& v : vars) {
      std::vector<const double*> ex;
      for (int t : v.terms) ex.push_back(t == 2 ? r2.data() : t == 3 ? r3.data() : r5.data());
      LinearPart lp = SolveLinear(c, s.data(), nd, ex);
      if (!lp.ok || lp.a() == 0) continue;
      const double ic = BicFit(c, lp.sse_fit, 2 + nd + static_cast<int>(v.terms.size()));
      if (!(ic < best)) continue;
      best = ic;
      s_ = PolySensitivity{};
      s_.scale = U;
      for (size_t k = 0; k < v.terms.size(); ++k) {
        const double cc = std::clamp(lp.coef[2 + nd + k] / lp.a(), -2.0, 10.0);
        (v.terms[k] == 2 ? s_.c2 : v.terms[k] == 3 ? s_.c3 : s_.c5) = cc;
      }
      variant_ = v.name;
      k_ = static_cast<int>(v.terms.size());
      terms_ = v.terms;
    }
    if (!std::isfinite(best)) return Status::Error("sensitivity: no fit");
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    spec.sensitivity.scale = s_.scale;
    spec.sensitivity.c2 += s_.c2;
    spec.sensitivity.c3 += s_.c3;
    spec.sensitivity.c5 += s_.c5;
  }
  int params() const override { return k_; }
  JointRole joint_role() const override { return JointRole::kInputMap; }
  void InputBasis(const FitContext& c, std::vector<std::vector<double>>& phi, bool* nonneg,
                  bool* part_of_gain) const override {
    const double U = s_.scale;
    phi.assign(terms_.size(), std::vector<double>(c.n));
    for (size_t t = 0; t < terms_.size(); ++t)
      for (size_t i = 0; i < c.n; ++i) phi[t][i] = U * std::pow(c.U()[i] / U, terms_[t]);
    *nonneg = false;
    *part_of_gain = false;
  }
  void SetInputWeights(const std::vector<double>& coef, double gain) override {
    if (gain == 0) return;
    for (size_t t = 0; t < terms_.size() && t < coef.size(); ++t)
      (terms_[t] == 2 ? s_.c2 : terms_[t] == 3 ? s_.c3 : s_.c5) = std::clamp(coef[t] / gain, -2.0, 10.0);
  }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["form"] = variant_;
    j["v_ref_input_units"] = s_.scale;  // physics::SensitivityParams with v_ref = this
    j["k2"] = s_.c2;
    j["k3"] = s_.c3;
    j["k5"] = s_.c5;
    j["slope_change_at_max_input"] = s_.SlopeRatio(c.u_max) - 1.0;
    j["slope_change_at_min_input"] = s_.SlopeRatio(c.u_min) - 1.0;
    j["gain_small_signal"] = ev.lin.a();
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    const double hi = 100.0 * (s_.SlopeRatio(c.u_max) - 1.0), lo = 100.0 * (s_.SlopeRatio(c.u_min) - 1.0);
    return "The sensitivity (output per unit input) is not constant: it changes by " + Fmt(hi, 2) +
           " % at the largest input and by " + Fmt(lo, 2) +
           " % at the smallest, relative to small signals, along one single-valued curve (no loop, thesis 4.8); "
           "the nominal model is linear in the input.";
  }

 private:
  PolySensitivity s_;
  int k_ = 2;
  std::vector<int> terms_;  // powers of x in the map (2, 3, 5)
};

// ------------------------------------------------------------------------------------------
// Rate-independent hysteresis (thesis 2.3.5, 4.8): Prandtl-Ishlinskii play operators.
class HysteresisCandidate final : public Candidate {
 public:
  std::string effect() const override { return "hysteresis"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<HysteresisCandidate>(*this); }
  bool Applicable(const FitContext& c, std::string* why) const override {
    if (!(c.u_max > c.u_min)) {
      if (why) *why = "the input is constant";
      return false;
    }
    return true;
  }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    const int K = std::max(2, c.play_operators);
    const double R = 0.5 * (c.u_max - c.u_min);
    h_ = PlayHysteresis{};
    // Radii denser at small values: small loops need small radii, the weight of large radii is
    // only identifiable from large excursions.
    for (int i = 1; i <= K; ++i) h_.radii.push_back(R * std::pow(i / (K + 1.0), 2.0));
    const double sign = SignOf(SolveLinear(c, s.data(), base.drift_order).a());
    const auto& u = c.U();
    std::vector<std::vector<double>> q(K);
    std::vector<double> p(c.n);
    Status err = Status::Ok();
    auto fit_at = [&](double m0, LinearPart* out) {
      for (int i = 0; i < K; ++i) {
        const double r = h_.radii[i];
        PlayHysteresis::Play(u.data(), c.n, r, std::clamp(u[0] + m0, u[0] - r, u[0] + r), p.data());
        Status st = BaseLti(c, base, p, q[i]);
        if (!st.ok()) {
          err = st;
          return std::numeric_limits<double>::infinity();
        }
      }
      std::vector<const double*> ex;
      std::vector<int> nn;
      for (int i = 0; i < K; ++i) {
        ex.push_back(q[i].data());
        nn.push_back(i);
      }
      LinearPart lp = SolveLinear(c, s.data(), base.drift_order, ex, nn, sign);
      if (out) *out = lp;
      return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
    };
    // The initial memory matters only if the record starts long before the input has swept its
    // range (then the plays' states are set by the input alone).
    size_t k_swept = c.n;
    {
      double lo = u[0], hi = u[0];
      for (size_t k = 0; k < c.n; ++k) {
        lo = std::min(lo, u[k]);
        hi = std::max(hi, u[k]);
        if (hi - lo >= 2.0 * h_.radii[K / 2]) {  // most plays' states are then set by the input
          k_swept = k;
          break;
        }
      }
    }
    h_.initial_memory = 0.0;
    if (k_swept > c.n_fit() / 50) {
      double fb = 0;
      h_.initial_memory = R * GridThenGolden([&](double g) { return fit_at(g * R, nullptr); }, -2.0, 2.0, 9, 7, &fb);
    }
    LinearPart best_lp;
    const double best = fit_at(h_.initial_memory, &best_lp);
    AFM_RETURN_IF_ERROR(err);
    if (!std::isfinite(best)) return Status::Error("hysteresis: no fit");
    // Normalise: a = A + sum c_i carries the gain, w_0 = A / a, w_i = c_i / a.
    double atot = best_lp.a();
    for (int i = 0; i < K; ++i) atot += best_lp.coef[2 + base.drift_order + i];
    if (atot == 0) return Status::Error("hysteresis: zero gain");
    h_.linear_weight = best_lp.a() / atot;
    h_.weights.resize(K);
    int used = 0;
    for (int i = 0; i < K; ++i) {
      h_.weights[i] = std::max(0.0, best_lp.coef[2 + base.drift_order + i] / atot);
      used += h_.weights[i] > 0;
    }
    k_ = used + 1;
    variant_ = "Prandtl-Ishlinskii, " + std::to_string(K) + " play operators";
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    for (size_t i = 0; i < h_.radii.size(); ++i) {
      spec.hysteresis.radii.push_back(h_.radii[i]);
      spec.hysteresis.weights.push_back(h_.weights[i]);
    }
    spec.hysteresis.linear_weight = h_.linear_weight;
    spec.hysteresis.initial_memory = h_.initial_memory;
  }
  int params() const override { return k_; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["model"] = "prandtl_ishlinskii";
    j["radii_input_units"] = h_.radii;
    j["weights"] = h_.weights;
    j["linear_weight"] = h_.linear_weight;
    j["initial_memory_input_units"] = h_.initial_memory;
    double gap = 0;
    const double lw = LoopWidthFraction(h_, ev.spec.sensitivity, c.u_min, c.u_max, &gap);
    j["loop_width_fraction"] = lw;
    j["loop_opening_output_units"] = gap * std::fabs(ev.lin.a());
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    const double lw = LoopWidthFraction(h_, ev.spec.sensitivity, c.u_min, c.u_max);
    return "The output depends on the direction of the input, not only on its value: rising and falling "
           "branches differ by up to " + Fmt(100.0 * lw, 3) +
           " % of the output range (a rate-independent hysteresis loop, as of a piezo's polarisation); the "
           "nominal linear model has a single-valued input-output relation.";
  }
  Vec Theta() const override { return {}; }
  JointRole joint_role() const override { return JointRole::kInputMap; }
  void InputBasis(const FitContext& c, std::vector<std::vector<double>>& phi, bool* nonneg,
                  bool* part_of_gain) const override {
    const auto& u = c.U();
    phi.assign(h_.radii.size(), std::vector<double>(c.n));
    for (size_t i = 0; i < h_.radii.size(); ++i) {
      const double r = h_.radii[i];
      PlayHysteresis::Play(u.data(), c.n, r, std::clamp(u[0] + h_.initial_memory, u[0] - r, u[0] + r), phi[i].data());
    }
    *nonneg = true;
    *part_of_gain = true;
  }
  void SetInputWeights(const std::vector<double>& coef, double gain) override {
    if (gain == 0 || coef.size() != h_.radii.size()) return;
    double tot = 0;
    int used = 0;
    h_.weights.assign(coef.size(), 0.0);
    for (size_t i = 0; i < coef.size(); ++i) {
      h_.weights[i] = std::max(0.0, coef[i] / gain);
      tot += h_.weights[i];
      used += h_.weights[i] > 0;
    }
    h_.linear_weight = 1.0 - tot;
    k_ = used + 1;
  }

 private:
  PlayHysteresis h_;
  int k_ = 1;
};

// ------------------------------------------------------------------------------------------
// Creep (thesis 4.9): LTI, relative degree zero, C(s) = 1 - sum a_i + sum a_i / (1 + s / p_i).
class CreepCandidate final : public Candidate {
 public:
  std::string effect() const override { return "creep"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<CreepCandidate>(*this); }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    Limits(c);
    const double sign = SignOf(SolveLinear(c, s.data(), base.drift_order).a());
    std::vector<std::vector<double>> L(3, std::vector<double>(c.n));
    auto sse_for = [&](const std::vector<double>& lp10, LinearPart* out) {
      std::vector<const double*> ex;
      std::vector<int> nn;
      for (size_t i = 0; i < lp10.size(); ++i) {
        Lowpass1(s.data(), c.n, std::pow(10.0, lp10[i]), c.dt, L[i].data());
        ex.push_back(L[i].data());
        nn.push_back(static_cast<int>(i));
      }
      LinearPart lp = SolveLinear(c, s.data(), base.drift_order, ex, nn, sign);
      if (out) *out = lp;
      return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
    };
    const double a = std::log10(plo_), b = std::log10(phi_);
    std::vector<double> poles;
    double best_ic = std::numeric_limits<double>::infinity();
    std::vector<double> cur;
    for (int m = 1; m <= 3; ++m) {
      // Add one pole by grid + golden search with the others fixed, then polish all.
      std::vector<double> trial = cur;
      trial.push_back(a);
      const double pm = GridThenGolden(
          [&](double x) {
            trial.back() = x;
            return sse_for(trial, nullptr);
          },
          a, b, 25, 12, nullptr);
      trial.back() = pm;
      if (m >= 2) {
        Vec p(m);
        for (int i = 0; i < m; ++i) p(i) = trial[i];
        Vec lo = Vec::Constant(m, a), hi = Vec::Constant(m, b);
        signal::NelderMeadOptions o;
        o.max_evaluations = 40 * m;
        o.restarts = 0;
        o.initial_step = 0.05;
        o.parameter_scale = Vec::Constant(m, 1.0);
        signal::MinimizeNelderMead(
            [&](const Vec& x) {
              std::vector<double> t(x.data(), x.data() + m);
              return sse_for(t, nullptr);
            },
            p, lo, hi, o);
        for (int i = 0; i < m; ++i) trial[i] = p(i);
      }
      LinearPart lp;
      const double sse = sse_for(trial, &lp);
      int active = 0;
      for (int i = 0; i < m; ++i) active += lp.coef[2 + base.drift_order + i] != 0.0;
      const double ic = BicFit(c, sse, 2 + base.drift_order + 2 * active);
      if (!(ic < best_ic) || active < m) break;
      best_ic = ic;
      cur = trial;
      const double A = lp.a() + [&] {
        double t = 0;
        for (int i = 0; i < m; ++i) t += lp.coef[2 + base.drift_order + i];
        return t;
      }();
      poles_.clear();
      fr_.clear();
      for (int i = 0; i < m; ++i) {
        poles_.push_back(std::pow(10.0, trial[i]));
        fr_.push_back(A != 0 ? std::clamp(lp.coef[2 + base.drift_order + i] / A, 0.0, kMaxFraction) : 0.0);
      }
    }
    if (poles_.empty()) return Status::Error("creep: no pole improved the fit");
    Normalise();
    variant_ = std::to_string(poles_.size()) + (poles_.size() == 1 ? " time constant" : " time constants");
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    for (size_t i = 0; i < poles_.size(); ++i) {
      spec.creep_poles_hz.push_back(poles_[i]);
      spec.creep_fractions.push_back(fr_[i]);
    }
  }
  int params() const override { return 2 * static_cast<int>(poles_.size()); }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["poles_hz"] = poles_;
    j["zeros_hz"] = CreepZerosHz(poles_, fr_);
    j["fractions"] = fr_;
    double tot = 0;
    std::vector<double> tau;
    for (size_t i = 0; i < poles_.size(); ++i) {
      tot += fr_[i];
      tau.push_back(1.0 / TwoPi(poles_[i]));
    }
    j["time_constants_s"] = tau;
    j["creep_fraction"] = tot;  // share of the static response that arrives slowly
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    double tot = 0;
    std::string taus;
    for (size_t i = 0; i < poles_.size(); ++i) {
      tot += fr_[i];
      taus += (i ? ", " : "") + Fmt(1.0 / TwoPi(poles_[i])) + " s";
    }
    return "After each change of the input the output keeps moving slowly in the same direction: " +
           Fmt(100.0 * tot, 3) + " % of the static response arrives with time constants " + taus +
           " (linear creep, relative degree zero, thesis 4.9); the nominal model reaches its final value at once.";
  }
  Vec Theta() const override {
    Vec t(2 * poles_.size());
    for (size_t i = 0; i < poles_.size(); ++i) {
      t(2 * i) = std::log10(poles_[i]);
      t(2 * i + 1) = fr_[i];
    }
    return t;
  }
  void SetTheta(const Vec& t) override {
    for (size_t i = 0; i < poles_.size(); ++i) {
      poles_[i] = std::pow(10.0, t(2 * i));
      fr_[i] = t(2 * i + 1);
    }
    Normalise();
  }
  JointRole joint_role() const override { return JointRole::kLtiFactor; }
  void FilterFactor(const FitContext& c, const double* x, double* out) const override {
    double keep = 1.0;
    for (double f : fr_) keep -= f;
    for (size_t i = 0; i < c.n; ++i) out[i] = keep * x[i];
    std::vector<double> l(c.n);
    for (size_t j = 0; j < poles_.size(); ++j) {
      Lowpass1(x, c.n, poles_[j], c.dt, l.data());
      for (size_t i = 0; i < c.n; ++i) out[i] += fr_[j] * l[i];
    }
  }
  // The creep fitted alone takes up part of a rate-independent loop (both lag the input after
  // each reversal): also start with its fractions halved.
  std::vector<Vec> JointStarts() const override {
    Vec t = Theta();
    for (size_t i = 0; i < poles_.size(); ++i) t(2 * i + 1) *= 0.5;
    return {t};
  }
  std::vector<std::unique_ptr<Candidate>> Simpler() const override {
    std::vector<std::unique_ptr<Candidate>> v;
    if (poles_.size() < 2) return v;
    double tot = 0;
    for (double f : fr_) tot += f;
    for (size_t d = 0; d < poles_.size(); ++d) {
      auto k = std::make_unique<CreepCandidate>(*this);
      k->poles_.erase(k->poles_.begin() + d);
      k->fr_.erase(k->fr_.begin() + d);
      double rest = 0;
      for (double f : k->fr_) rest += f;
      for (double& f : k->fr_) f = rest > 0 ? f * tot / rest : tot / k->fr_.size();
      k->Normalise();
      k->variant_ = std::to_string(k->poles_.size()) + (k->poles_.size() == 1 ? " time constant" : " time constants");
      v.push_back(std::move(k));
    }
    return v;
  }
  void Bounds(Vec& lo, Vec& hi) const override {
    const int m = static_cast<int>(poles_.size());
    lo.resize(2 * m);
    hi.resize(2 * m);
    for (int i = 0; i < m; ++i) {
      lo(2 * i) = std::log10(plo_);
      hi(2 * i) = std::log10(phi_);
      lo(2 * i + 1) = 0.0;
      hi(2 * i + 1) = kMaxFraction;
    }
  }

 private:
  void Limits(const FitContext& c) {
    plo_ = 1.0 / (TwoPi(1.0) * 3.0 * c.duration_s);
    phi_ = 0.02 / c.dt;
    if (c.lowest_pole_hz > 0) phi_ = std::min(phi_, 0.3 * c.lowest_pole_hz);
    phi_ = std::max(phi_, plo_ * 10.0);
  }
  // Physical bounds: creep is a fraction of the static response (thesis 4.9: > 20 %, 22.5 % for
  // the 3rd-order fit); more than 60 % arriving slowly is not a piezo's creep.
  static constexpr double kMaxFraction = 0.6;
  void Normalise() {
    double s = 0;
    for (double f : fr_) s += f;
    if (s > kMaxFraction)
      for (double& f : fr_) f *= kMaxFraction / s;
  }
  std::vector<double> poles_, fr_;
  double plo_ = 1e-3, phi_ = 10;
};

// ------------------------------------------------------------------------------------------
// Actuator lag: an extra delay tau or an extra first-order lag between the input and the response.
class LagCandidate final : public Candidate {
 public:
  std::string effect() const override { return "actuator_lag"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<LagCandidate>(*this); }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    Limits(c, base);
    std::vector<double> w(c.n);
    // Delay: surrogate by interpolation, then exact polish.
    double sse_d = 0;
    const double tau = GridThenGolden(
        [&](double t) {
          Shift(s.data(), c.n, t / c.dt, w.data());
          LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
          return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
        },
        tlo_, thi_, 41, 14, &sse_d);
    double sse_l = 0;
    const double lf = GridThenGolden(
        [&](double l10) {
          Lowpass1(s.data(), c.n, std::pow(10.0, l10), c.dt, w.data());
          LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
          return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
        },
        std::log10(flo_), std::log10(fhi_), 31, 14, &sse_l);
    if (sse_d <= sse_l) {
      delay_ = true;
      tau_ = tau;
      variant_ = "delay";
    } else {
      delay_ = false;
      lag_hz_ = std::pow(10.0, lf);
      variant_ = "first-order lag";
    }
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    if (delay_) spec.extra_delay_s += tau_;
    else spec.lag_hz = lag_hz_;
  }
  int params() const override { return 1; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["kind"] = delay_ ? "delay" : "first_order_lag";
    if (delay_) {
      j["delay_s"] = tau_;
      j["delay_samples"] = tau_ / c.dt;
    } else {
      j["corner_hz"] = lag_hz_;
      j["time_constant_s"] = 1.0 / TwoPi(lag_hz_);
    }
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    if (delay_)
      return "The response comes " + Fmt(tau_ * 1e6, 3) + " us (" + Fmt(tau_ / c.dt, 3) +
             " samples) later than the nominal model predicts: an extra delay between the input and the "
             "response (converter latency, transport).";
    return "The response lags the nominal model's like a first-order low-pass with corner " +
           Fmt(lag_hz_, 4) + " Hz (time constant " + Fmt(1e6 / TwoPi(lag_hz_), 3) +
           " us) between the input and the response (amplifier or actuator bandwidth).";
  }
  Vec Theta() const override {
    Vec t(1);
    t(0) = delay_ ? tau_ / c_dt_ : std::log10(lag_hz_);
    return t;
  }
  void SetTheta(const Vec& t) override {
    if (delay_) tau_ = t(0) * c_dt_;
    else lag_hz_ = std::pow(10.0, t(0));
  }
  JointRole joint_role() const override { return JointRole::kLtiFactor; }
  void FilterFactor(const FitContext& c, const double* x, double* out) const override {
    if (delay_) Shift(x, c.n, tau_ / c.dt, out);
    else Lowpass1(x, c.n, lag_hz_, c.dt, out);
  }
  void Bounds(Vec& lo, Vec& hi) const override {
    lo.resize(1);
    hi.resize(1);
    if (delay_) {
      lo(0) = tlo_ / c_dt_;
      hi(0) = thi_ / c_dt_;
    } else {
      lo(0) = std::log10(flo_);
      hi(0) = std::log10(fhi_);
    }
  }

 private:
  void Limits(const FitContext& c, const ModelSpec& base) {
    c_dt_ = c.dt;
    tlo_ = -std::max(0.0, base.nominal.delay_s + base.extra_delay_s);
    thi_ = std::max(30.0 * c.dt, c.lowest_pole_hz > 0 ? 0.25 / c.lowest_pole_hz : 0.0);
    thi_ = std::min(thi_, c.duration_s / 20.0);
    flo_ = std::max(10.0 / c.duration_s, 1e-3 / c.dt);
    if (c.lowest_pole_hz > 0) flo_ = std::max(flo_, 0.2 * c.lowest_pole_hz);
    fhi_ = 0.45 / c.dt;
    flo_ = std::min(flo_, fhi_ / 10.0);
  }
  bool delay_ = true;
  double tau_ = 0, lag_hz_ = 0, c_dt_ = 1;
  double tlo_ = 0, thi_ = 1, flo_ = 1, fhi_ = 2;
};

// ------------------------------------------------------------------------------------------
// Unmodelled mode: an extra lightly damped pole pair with its zero pair, M(s) = (s^2/wz^2 +
// 2 zz s/wz + 1) / (s^2/wp^2 + 2 zp s/wp + 1) (thesis 4.1: a small unexplained 540 Hz resonance).
class ModeCandidate final : public Candidate {
 public:
  std::string effect() const override { return "unmodeled_mode"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<ModeCandidate>(*this); }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    flo_ = std::max(20.0 / c.duration_s, 2e-4 / c.dt);
    fhi_ = 0.45 / c.dt;
    std::vector<double> r0(c.n), r1(c.n);
    auto sse_at = [&](double f, double z, LinearPart* out) {
      ModeRegressors(s.data(), c.n, f, z, c.dt, r0.data(), r1.data());
      LinearPart lp = SolveLinear(c, s.data(), base.drift_order, {r0.data(), r1.data()});
      if (out) *out = lp;
      return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
    };
    struct Hit { double f, z, sse; };
    std::vector<Hit> coarse;
    const double decades = std::log10(fhi_ / flo_);
    const int nf = std::max(10, static_cast<int>(std::ceil(36 * decades)));
    for (int i = 0; i < nf; ++i) {
      const double f = flo_ * std::pow(fhi_ / flo_, i / (nf - 1.0));
      for (double z : {0.01, 0.05, 0.2}) coarse.push_back({f, z, sse_at(f, z, nullptr)});
    }
    for (double f : c.residual_peaks_hz)
      if (f > flo_ && f < fhi_)
        for (double z : {0.005, 0.02, 0.08}) coarse.push_back({f, z, sse_at(f, z, nullptr)});
    std::sort(coarse.begin(), coarse.end(), [](const Hit& a, const Hit& b) { return a.sse < b.sse; });
    // Refine around the three best distinct frequencies.
    std::vector<double> seeds;
    for (const auto& h : coarse) {
      bool near = false;
      for (double f : seeds) near = near || std::fabs(std::log(h.f / f)) < 0.1;
      if (!near) seeds.push_back(h.f);
      if (seeds.size() >= 3) break;
    }
    Hit best{0, 0, std::numeric_limits<double>::infinity()};
    for (double f0 : seeds)
      for (int i = -8; i <= 8; ++i) {
        const double f = f0 * std::pow(1.012, i);
        if (f < flo_ || f > fhi_) continue;
        for (double z : {0.002, 0.005, 0.01, 0.02, 0.05, 0.12}) {
          const double e = sse_at(f, z, nullptr);
          if (e < best.sse) best = {f, z, e};
        }
      }
    if (!std::isfinite(best.sse)) return Status::Error("mode: no fit");
    LinearPart lp;
    sse_at(best.f, best.z, &lp);
    const int nd = base.drift_order;
    const double A = lp.a();
    if (A == 0) return Status::Error("mode: zero gain");
    // M = 1 + (c0 w^2 + c1 w s)/den (relative to A): numerator s^2 + (2 z w + c1 w) s + w^2 (1 + c0).
    const double w = TwoPi(best.f);
    const double c0 = lp.coef[2 + nd] / A, c1 = lp.coef[3 + nd] / A;
    const double wz2 = w * w * (1.0 + c0);
    fp_ = best.f;
    zp_ = best.z;
    if (wz2 > 0) {
      const double wz = std::sqrt(wz2);
      fz_ = wz / TwoPi(1.0);
      zz_ = (2.0 * best.z * w + c1 * w) / (2.0 * wz);
    } else {
      fz_ = fp_;
      zz_ = zp_;
    }
    fz_ = std::clamp(fz_, 0.5 * fp_, 2.0 * fp_);
    zz_ = std::clamp(zz_, 1e-4, 1.5);
    variant_ = "pole pair with zero pair";
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    spec.mode_poles.push_back({fp_, zp_});
    spec.mode_zeros.push_back({fz_, zz_});
  }
  int params() const override { return 4; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["f_hz"] = fp_;
    j["zeta"] = zp_;
    j["zero_f_hz"] = fz_;
    j["zero_zeta"] = zz_;
    // Peak of |M(j w)| - 1 near the mode: the mode's relative strength.
    signal::ModalTf m;
    m.poles = {{fp_, zp_}};
    m.zeros = {{fz_, zz_}};
    double peak = 0;
    for (int i = -300; i <= 300; ++i) {
      const double f = fp_ * std::pow(1.001, i);
      peak = std::max(peak, std::fabs(std::abs(m.Response(f)) - 1.0));
    }
    j["relative_peak"] = peak;  // max | |M(j w)| - 1 | within +-35 % of the mode
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    return "A resonance the nominal model does not have: a mode at " + Fmt(fp_, 4) + " Hz (damping ratio " +
           Fmt(zp_, 2) + ") with its zero pair at " + Fmt(fz_, 4) +
           " Hz; it rings after fast input changes and shows as a narrow band in the residual spectrum.";
  }
  Vec Theta() const override {
    Vec t(4);
    t << std::log10(fp_), std::log10(zp_), std::log10(fz_ / fp_), std::log10(zz_);
    return t;
  }
  void SetTheta(const Vec& t) override {
    fp_ = std::pow(10.0, t(0));
    zp_ = std::pow(10.0, t(1));
    fz_ = fp_ * std::pow(10.0, t(2));
    zz_ = std::pow(10.0, t(3));
  }
  void Bounds(Vec& lo, Vec& hi) const override {
    lo.resize(4);
    hi.resize(4);
    lo << std::log10(flo_), std::log10(5e-4), std::log10(0.5), std::log10(1e-4);
    hi << std::log10(fhi_), std::log10(0.7), std::log10(2.0), std::log10(1.5);
  }

 private:
  double fp_ = 1, zp_ = 0.01, fz_ = 1, zz_ = 0.01, flo_ = 1, fhi_ = 2;
};

// ------------------------------------------------------------------------------------------
// Contact stiffness (thesis 4.6): the zeros of the bending mode move with the ratio of contact
// to cantilever stiffness (the poles do not): k large -> zeros above the poles, k ~ 4 -> pole-zero
// cancellation, 1 < k < 2 -> zeros below the poles (pole-zero flipping).
class ContactCandidate final : public Candidate {
 public:
  std::string effect() const override { return "contact_stiffness"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<ContactCandidate>(*this); }
  bool Applicable(const FitContext& c, std::string* why) const override {
    if (c.nominal.zeros.empty() && c.nominal.poles.empty()) {
      if (why) *why = "the nominal model has no mode whose zeros could move";
      return false;
    }
    return true;
  }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& s) override {
    const auto& nom = base.nominal;
    // The bending mode's zero pair: the one nearest the lowest pole pair; else a new pair.
    double fpole = 0;
    for (const auto& p : nom.poles)
      if (fpole == 0 || p.f_hz < fpole) fpole = p.f_hz;
    idx_ = -1;
    for (size_t i = 0; i < nom.zeros.size(); ++i)
      if (idx_ < 0 || std::fabs(std::log(nom.zeros[i].f_hz / fpole)) <
                          std::fabs(std::log(nom.zeros[idx_].f_hz / fpole)))
        idx_ = static_cast<int>(i);
    const bool add = idx_ < 0;
    added_ = add;
    if (add) idx_ = static_cast<int>(nom.zeros.size());
    old_ = add ? signal::ModalPair{fpole, 1.0} : nom.zeros[idx_];
    fref_ = fpole > 0 ? fpole : old_.f_hz;
    std::vector<double> w(c.n);
    double best = std::numeric_limits<double>::infinity();
    for (int i = -24; i <= 24; ++i) {
      const double f = fref_ * std::pow(2.0, i / 12.0);
      if (f > 0.45 / c.dt) continue;
      for (double z : {0.01, 0.03, 0.1, 0.3}) {
        double e;
        if (!add) {
          // Surrogate: the base output through N_new / N_old.
          signal::ModalTf r;
          r.poles = {{old_.f_hz, std::max(old_.zeta, 1e-4)}};
          r.zeros = {{f, z}};
          auto sim = LtiSim::Create(r, c.dt);
          if (!sim.ok()) continue;
          sim->Run(s.data(), c.n, w.data());
          LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
          e = lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
        } else {
          ModelSpec sp = base;
          sp.moved_zeros.push_back({idx_, {f, z}});
          if (!SimulateChain(sp, c.U(), c.dt, w).ok()) continue;
          LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
          e = lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
        }
        if (e < best) {
          best = e;
          new_ = {f, z};
        }
      }
    }
    if (!std::isfinite(best)) return Status::Error("contact: no fit");
    variant_ = add ? "zero pair added at the bending mode" : "bending-mode zero pair moved";
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override { spec.moved_zeros.push_back({idx_, new_}); }
  int params() const override { return 2; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    j["zero_f_hz"] = new_.f_hz;
    j["zero_zeta"] = new_.zeta;
    if (added_) {
      j["nominal_zero_f_hz"] = nullptr;
    } else {
      j["nominal_zero_f_hz"] = old_.f_hz;
      j["nominal_zero_zeta"] = old_.zeta;
    }
    j["pole_f_hz"] = fref_;
    j["zero_to_pole_ratio"] = new_.f_hz / fref_;
    j["flipped"] = (new_.f_hz < fref_) != (old_.f_hz < fref_);
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    std::string s = "The bending mode's zero pair sits at " + Fmt(new_.f_hz, 4) + " Hz (damping " +
                    Fmt(new_.zeta, 2) + "), not at the nominal " + Fmt(old_.f_hz, 4) + " Hz, while its pole at " +
                    Fmt(fref_, 4) + " Hz stays: the contact-to-cantilever stiffness ratio differs from the "
                    "nominal's (thesis 4.6)";
    if ((new_.f_hz < fref_) != (old_.f_hz < fref_)) s += "; the zeros have flipped to the other side of the poles";
    return s + ".";
  }
  Vec Theta() const override {
    Vec t(2);
    t << std::log10(new_.f_hz / fref_), std::log10(new_.zeta);
    return t;
  }
  void SetTheta(const Vec& t) override {
    new_.f_hz = fref_ * std::pow(10.0, t(0));
    new_.zeta = std::pow(10.0, t(1));
  }
  void Bounds(Vec& lo, Vec& hi) const override {
    lo.resize(2);
    hi.resize(2);
    lo << std::log10(0.25), std::log10(1e-3);
    hi << std::log10(4.0), std::log10(1.0);
  }

 private:
  int idx_ = -1;
  bool added_ = false;
  signal::ModalPair old_, new_;
  double fref_ = 1;
};

}  // namespace

std::vector<std::unique_ptr<Candidate>> MakeCandidates() {
  std::vector<std::unique_ptr<Candidate>> v;
  v.push_back(std::make_unique<CreepCandidate>());
  v.push_back(std::make_unique<HysteresisCandidate>());
  v.push_back(std::make_unique<SensitivityCandidate>());
  v.push_back(std::make_unique<DriftCandidate>());
  v.push_back(std::make_unique<ModeCandidate>());
  v.push_back(std::make_unique<LagCandidate>());
  v.push_back(std::make_unique<ContactCandidate>());
  return v;
}

std::vector<std::string> CandidateNames() {
  std::vector<std::string> n;
  for (const auto& c : MakeCandidates()) n.push_back(c->effect());
  return n;
}

void Polish(const FitContext& c, const ModelSpec& base, std::vector<Candidate*> cands, int max_iterations) {
  std::vector<int> sizes;
  int p = 0;
  for (auto* k : cands) {
    sizes.push_back(static_cast<int>(k->Theta().size()));
    p += sizes.back();
  }
  if (p == 0) return;
  Vec th(p), lo(p), hi(p);
  int off = 0;
  for (size_t i = 0; i < cands.size(); ++i) {
    if (sizes[i] == 0) continue;
    Vec l, h;
    cands[i]->Bounds(l, h);
    th.segment(off, sizes[i]) = cands[i]->Theta();
    lo.segment(off, sizes[i]) = l;
    hi.segment(off, sizes[i]) = h;
    off += sizes[i];
  }
  th = th.cwiseMax(lo).cwiseMin(hi);
  std::vector<double> s;
  auto set = [&](const Vec& x) {
    int o = 0;
    for (size_t i = 0; i < cands.size(); ++i) {
      if (sizes[i] == 0) continue;
      cands[i]->SetTheta(x.segment(o, sizes[i]));
      o += sizes[i];
    }
  };
  // Residuals on (at most ~20000) evenly spaced fitting samples keep the Jacobian small.
  const size_t stride = std::max<size_t>(1, c.n_fit() / 20000);
  const size_t m = (c.n_fit() + stride - 1) / stride;
  auto resid = [&](const Vec& x, Vec& r) {
    set(x);
    ModelSpec spec = base;
    for (auto* k : cands) k->Apply(spec);
    r.resize(static_cast<int>(m));
    if (!SimulateChain(spec, c.U(), c.dt, s).ok()) {
      r.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    LinearPart lp = SolveLinear(c, s.data(), spec.drift_order);
    const double invT = 1.0 / c.duration_s;
    size_t j = 0;
    for (size_t i = c.fit0; i < c.fit1; i += stride, ++j) {
      double v = lp.a() * s[i] + lp.o();
      const double tn = static_cast<double>(i) * c.dt * invT;
      double pw = 1.0;
      for (int d = 0; d < spec.drift_order; ++d) {
        pw *= tn;
        v += lp.coef[2 + d] * pw;
      }
      r(static_cast<int>(j)) = c.Y()[i] - v;
    }
  };
  Vec start = th;
  signal::LeastSquaresOptions o;
  o.max_iterations = max_iterations;
  o.central_differences = false;
  o.relative_step = 1e-5;
  o.parameter_scale = Vec::Constant(p, 1.0);
  o.function_tolerance = 1e-7;
  auto sum = signal::SolveLeastSquares(resid, th, lo, hi, o);
  if (!sum.usable() || !(sum.final_cost <= sum.initial_cost)) th = start;
  set(th);
}

bool JointRefit(const FitContext& c, const ModelSpec& base, std::vector<Candidate*> cands, double* sse_out) {
  using Role = Candidate::JointRole;
  std::vector<Candidate*> maps, facs;
  ModelSpec jb = base;
  for (auto* k : cands) {
    switch (k->joint_role()) {
      case Role::kInputMap: maps.push_back(k); break;
      case Role::kLtiFactor: facs.push_back(k); break;
      case Role::kOutput: k->Apply(jb); break;
      default: return false;
    }
  }
  if (maps.empty() || cands.size() < 2) return false;
  // Chain outputs of u and of every basis function (simulated once).
  std::vector<std::vector<double>> q(1);
  if (!SimulateChain(jb, c.U(), c.dt, q[0]).ok()) return false;
  auto tf = jb.ChainTf();
  if (!tf.ok()) return false;
  auto sim = LtiSim::Create(*tf, c.dt);
  if (!sim.ok()) return false;
  std::vector<int> nonneg;                // indices into the extra regressors
  std::vector<char> gain_part;            // per extra regressor
  std::vector<std::pair<size_t, size_t>> slice;  // per map: [first, last) extra regressor
  for (auto* m : maps) {
    std::vector<std::vector<double>> phi;
    bool nn = false, pg = false;
    m->InputBasis(c, phi, &nn, &pg);
    const size_t first = q.size() - 1;
    for (auto& f : phi) {
      if (f.size() != c.n) return false;
      std::vector<double> out(c.n);
      sim->Run(f.data(), c.n, out.data());
      if (nn) nonneg.push_back(static_cast<int>(q.size() - 1));
      gain_part.push_back(pg);
      q.push_back(std::move(out));
    }
    slice.push_back({first, q.size() - 1});
  }
  const double sign = SignOf(SolveLinear(c, q[0].data(), jb.drift_order).a());
  // Nonlinear parameters of the factors.
  std::vector<int> sizes;
  int p = 0;
  for (auto* k : facs) {
    sizes.push_back(static_cast<int>(k->Theta().size()));
    p += sizes.back();
  }
  Vec th(p), lo(p), hi(p);
  {
    int off = 0;
    for (size_t i = 0; i < facs.size(); ++i) {
      if (sizes[i] == 0) continue;
      Vec l, h;
      facs[i]->Bounds(l, h);
      th.segment(off, sizes[i]) = facs[i]->Theta();
      lo.segment(off, sizes[i]) = l;
      hi.segment(off, sizes[i]) = h;
      off += sizes[i];
    }
  }
  auto set = [&](const Vec& x) {
    int o = 0;
    for (size_t i = 0; i < facs.size(); ++i) {
      if (sizes[i] == 0) continue;
      facs[i]->SetTheta(x.segment(o, sizes[i]));
      o += sizes[i];
    }
  };
  std::vector<std::vector<double>> r(q.size(), std::vector<double>(c.n));
  std::vector<double> tmp(c.n);
  auto solve = [&](const Vec& x) {
    set(x);
    for (size_t j = 0; j < q.size(); ++j) {
      r[j] = q[j];
      for (auto* f : facs) {
        f->FilterFactor(c, r[j].data(), tmp.data());
        r[j].swap(tmp);
      }
    }
    std::vector<const double*> ex;
    for (size_t j = 1; j < r.size(); ++j) ex.push_back(r[j].data());
    return SolveLinear(c, r[0].data(), jb.drift_order, ex, nonneg, sign);
  };
  const size_t stride = std::max<size_t>(1, c.n_fit() / 20000);
  const size_t m = (c.n_fit() + stride - 1) / stride;
  auto resid = [&](const Vec& x, Vec& res) {
    res.resize(static_cast<int>(m));
    const LinearPart lp = solve(x);
    if (!lp.ok) {
      res.setConstant(std::numeric_limits<double>::quiet_NaN());
      return;
    }
    const int nd = jb.drift_order;
    const double invT = 1.0 / c.duration_s;
    size_t j = 0;
    for (size_t i = c.fit0; i < c.fit1; i += stride, ++j) {
      double v = lp.a() * r[0][i] + lp.o();
      const double tn = static_cast<double>(i) * c.dt * invT;
      double pw = 1.0;
      for (int d = 0; d < nd; ++d) {
        pw *= tn;
        v += lp.coef[2 + d] * pw;
      }
      for (size_t e = 1; e < r.size(); ++e) v += lp.coef[2 + nd + e - 1] * r[e][i];
      res(static_cast<int>(j)) = c.Y()[i] - v;
    }
  };
  std::vector<Vec> starts = {th.cwiseMax(lo).cwiseMin(hi)};
  {
    int off = 0;
    for (size_t i = 0; i < facs.size(); ++i) {
      for (const Vec& s : facs[i]->JointStarts()) {
        if (s.size() != sizes[i]) continue;
        Vec t = starts[0];
        t.segment(off, sizes[i]) = s;
        starts.push_back(t.cwiseMax(lo).cwiseMin(hi));
      }
      off += sizes[i];
    }
  }
  double best = std::numeric_limits<double>::infinity();
  Vec best_th = starts[0];
  for (Vec t : starts) {
    if (p > 0) {
      signal::LeastSquaresOptions o;
      o.max_iterations = 20;
      o.central_differences = false;
      o.relative_step = 1e-5;
      o.parameter_scale = Vec::Constant(p, 1.0);
      o.function_tolerance = 1e-8;
      signal::SolveLeastSquares(resid, t, lo, hi, o);
    }
    const LinearPart lp = solve(t);
    if (lp.ok && lp.sse_fit < best) {
      best = lp.sse_fit;
      best_th = t;
    }
  }
  if (!std::isfinite(best)) {
    set(th);
    return false;
  }
  const LinearPart lp = solve(best_th);
  const int nd = jb.drift_order;
  double gain = lp.a();
  for (size_t e = 0; e < gain_part.size(); ++e)
    if (gain_part[e]) gain += lp.coef[2 + nd + e];
  for (size_t k = 0; k < maps.size(); ++k) {
    std::vector<double> cf(lp.coef.begin() + 2 + nd + slice[k].first, lp.coef.begin() + 2 + nd + slice[k].second);
    maps[k]->SetInputWeights(cf, gain);
  }
  if (sse_out) *sse_out = lp.sse_fit;
  return true;
}

double LoopWidthFraction(const PlayHysteresis& h, const PolySensitivity& s, double u_lo, double u_hi,
                         double* gap_input_units) {
  if (gap_input_units) *gap_input_units = 0.0;
  if (!h.enabled() || !(u_hi > u_lo)) return 0.0;
  const int n = 400;
  std::vector<double> u(3 * n);
  for (int i = 0; i < 3 * n; ++i) {
    const double ph = static_cast<double>(i % n) / n;  // triangle: up on [0, .5), down on [.5, 1)
    const double tri = ph < 0.5 ? 2.0 * ph : 2.0 - 2.0 * ph;
    u[i] = u_lo + (u_hi - u_lo) * tri;
  }
  PlayHysteresis hh = h;
  hh.initial_memory = 0;
  std::vector<double> v(u.begin(), u.end());
  hh.AddTo(u.data(), u.size(), v.data());
  s.AddTo(u.data(), u.size(), v.data());
  // Third cycle: up branch i in [2n, 2.5n), down branch mirrored.
  double vmin = 1e300, vmax = -1e300, gap = 0;
  for (int i = 2 * n; i < 3 * n; ++i) {
    vmin = std::min(vmin, v[i]);
    vmax = std::max(vmax, v[i]);
  }
  for (int k = 1; k < n / 2; ++k) {
    const double up = v[2 * n + k], down = v[3 * n - k];
    gap = std::max(gap, std::fabs(down - up));
  }
  if (gap_input_units) *gap_input_units = gap;
  return vmax > vmin ? gap / (vmax - vmin) : 0.0;
}

}  // namespace afm::doctor
