// A registered sensor-site effect (physics/effect.hpp) as a doctor candidate: the module's own
// batch form (Effect::Simulate) on the recorded input and contact column, its output strength
// solved by linear least squares with the gain, offset and drift, its nonlinear parameters
// (EffectKind::fitted) from the kind's start points (given the residual's coherent peaks) and
// polished by bounded Levenberg-Marquardt within the field table's ranges.
#include <algorithm>
#include <cmath>
#include <limits>

#include "afm/doctor/candidates.hpp"
#include "afm/signal/optimize.hpp"
#include "fit_util.hpp"

namespace afm::doctor {
namespace {

using namespace fitutil;
using Vec = Eigen::VectorXd;

class SensorEffectCandidate final : public Candidate {
 public:
  explicit SensorEffectCandidate(const physics::EffectKind& k) : k_(&k) { variant_ = k.name; }
  std::string effect() const override { return k_->name; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<SensorEffectCandidate>(*this); }

  bool Applicable(const FitContext& c, std::string* why) const override {
    if (c.in_contact.size() != c.n) {
      *why = "the recording has no in_contact column (the effect acts out of contact)";
      return false;
    }
    size_t out = 0;
    for (double f : c.in_contact) out += f <= 0.5;
    if (out < 64) {
      *why = "fewer than 64 samples out of contact";
      return false;
    }
    return true;
  }

  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& base_s) override {
    std::vector<std::vector<double>> base_r;
    AFM_RETURN_IF_ERROR(ExtraRegressors(c, base, base_r));
    const double nyq = 0.5 / c.dt;
    std::vector<double> r(c.n);
    // A trial (full value vector, strength set to 1): its fitting-part SSE, the strength
    // coefficient in *coef, and (resid) the residual on evenly spaced fitting samples.
    const size_t stride = std::max<size_t>(1, c.n_fit() / 20000);
    const size_t m = (c.n_fit() + stride - 1) / stride;
    auto trial = [&](std::vector<double> v, double* coef, Vec* res) {
      const double inf = std::numeric_limits<double>::infinity();
      v[k_->linear_index] = 1.0;
      auto cfg = k_->with_values(v);
      if (!cfg.ok()) return inf;
      auto e = k_->create(*cfg, c.dt);
      if (!e.ok()) return inf;
      SimulateSensorEffect(**e, c, r);
      std::vector<const double*> ex;
      for (const auto& q : base_r) ex.push_back(q.data());
      ex.push_back(r.data());
      LinearPart lp = SolveLinear(c, base_s.data(), base.drift_order, ex);
      if (!lp.ok) return inf;
      if (coef) *coef = lp.coef.back();
      if (res) {
        res->resize(static_cast<int>(m));
        size_t j = 0;
        for (size_t i = c.fit0; i < c.fit1; i += stride, ++j)
          (*res)(static_cast<int>(j)) = c.Y()[i] - lp.At(c, base_s.data(), i, base.drift_order, ex);
      }
      return lp.sse_fit;
    };
    auto sse = [&](const std::vector<double>& v, double* coef) { return trial(v, coef, nullptr); };
    double best = std::numeric_limits<double>::infinity();
    // Peaks: the residual's coherent peaks, then the nominal's own modes (a sensor path through a
    // mechanical mode of the instrument, e.g. bending_psd, rings at a mode the nominal holds, so
    // the nominal with re-estimated gain absorbs most of it and the residual peaks elsewhere).
    std::vector<double> peaks = c.residual_peaks_hz;
    for (const auto& pole : c.nominal.poles) peaks.push_back(pole.f_hz);
    for (const auto& s : k_->starts(peaks, nyq)) {
      const double f = sse(s, nullptr);
      if (f < best) {
        best = f;
        v_ = s;
      }
    }
    if (!std::isfinite(best)) return Status::FailedPrecondition(k_->name + ": no usable start");
    // Polish the fitted parameters (LM on the fitting residual's SSE as one residual vector).
    const int p = static_cast<int>(k_->fitted.size());
    Vec th(p);
    for (int i = 0; i < p; ++i) th(i) = v_[k_->fitted[i]];
    auto at = [&](const Vec& x) {
      std::vector<double> v = v_;
      for (int i = 0; i < p; ++i) v[k_->fitted[i]] = x(i);
      return v;
    };
    auto resid = [&](const Vec& x, Vec& out) {
      if (!std::isfinite(trial(at(x), nullptr, &out))) {
        out.resize(static_cast<int>(m));
        out.setConstant(std::numeric_limits<double>::quiet_NaN());
      }
    };
    Vec lo(p), hi(p);  // the field table's ranges (EffectKind::fields, table order)
    for (int i = 0; i < p; ++i) {
      const auto& fj = k_->fields[k_->fitted[i]];
      lo(i) = fj.at("min").get<double>();
      hi(i) = fj.at("max").get<double>();
    }
    signal::LeastSquaresOptions o;
    o.max_iterations = 40;
    o.relative_step = 1e-5;
    Vec start = th;
    auto sum = signal::SolveLeastSquares(resid, th, lo, hi, o);
    if (!sum.usable() || !(sum.final_cost <= sum.initial_cost)) th = start;
    v_ = at(th);
    double coef = 0;
    if (!std::isfinite(sse(v_, &coef))) return Status::FailedPrecondition(k_->name + ": fit not usable");
    v_[k_->linear_index] = coef;
    auto cfg = k_->with_values(v_);
    if (!cfg.ok()) return cfg.status();
    cfg_ = *cfg;
    return Status::Ok();
  }

  void Apply(ModelSpec& spec) const override { spec.sensor_effects.push_back(cfg_); }
  int params() const override { return static_cast<int>(k_->fitted.size()) + 1; }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override { return cfg_.json; }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    std::string s = k_->explains + " (";
    bool first = true;
    for (auto it = cfg_.json.begin(); it != cfg_.json.end(); ++it) {
      s += (first ? "" : ", ") + it.key() + " " + Fmt(it.value().get<double>(), 4);
      first = false;
    }
    return s + ")";
  }

 private:
  const physics::EffectKind* k_;
  std::vector<double> v_;
  physics::EffectConfig cfg_;
};

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeSensorEffectCandidate(const physics::EffectKind& kind) {
  return std::make_unique<SensorEffectCandidate>(kind);
}

}  // namespace afm::doctor
