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

namespace afm::doctor {
namespace {

using namespace fitutil;
using Vec = Eigen::VectorXd;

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
    if (poles_.empty()) return Status::FailedPrecondition("creep: no pole improved the fit");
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
    return "After each change of the input the output keeps moving slowly in the same direction: " + Fmt(100.0 * tot, 3) +
           " % of the static response arrives with time constants " + taus +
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

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeCreepCandidate() { return std::make_unique<CreepCandidate>(); }

}  // namespace afm::doctor
