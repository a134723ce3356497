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
    // The surrogates (interpolated shift, discrete low-pass of the chain output) are close to
    // the exact chain when the chain's output is smooth on the scale of a sample. When it is not
    // (a nominal whose dynamics are faster than the sampling: its output follows the held input
    // step by step), a fractional delay of the exact chain is not an interpolation, so each
    // form is refined and compared with the exact chain near its surrogate optimum.
    auto exact = [&](bool delay, double p) {
      ModelSpec m = base;
      if (delay)
        m.extra_delay_s += p;
      else
        m.lag_hz = p;
      if (!SimulateChain(m, c.U(), c.dt, w).ok()) return std::numeric_limits<double>::infinity();
      LinearPart lp = SolveLinear(c, w.data(), base.drift_order);
      return lp.ok ? lp.sse_fit : std::numeric_limits<double>::infinity();
    };
    const double tau_x = GridThenGolden([&](double t) { return exact(true, t); }, std::max(tlo_, tau - 1.5 * c.dt),
                                        std::min(thi_, tau + 1.5 * c.dt), 13, 8, &sse_d);
    const double lf_x = GridThenGolden([&](double l10) { return exact(false, std::pow(10.0, l10)); }, std::max(std::log10(flo_), lf - 0.3),
                                       std::min(std::log10(fhi_), lf + 0.3), 7, 8, &sse_l);
    const double tau_final = tau_x, lf_final = lf_x;
    if (sse_d <= sse_l) {
      delay_ = true;
      tau_ = tau_final;
      variant_ = "delay";
    } else {
      delay_ = false;
      lag_hz_ = std::pow(10.0, lf_final);
      variant_ = "first-order lag";
    }
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    if (delay_)
      spec.extra_delay_s += tau_;
    else
      spec.lag_hz = lag_hz_;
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
    return "The response lags the nominal model's like a first-order low-pass with corner " + Fmt(lag_hz_, 4) + " Hz (time constant " +
           Fmt(1e6 / TwoPi(lag_hz_), 3) + " us) between the input and the response (amplifier or actuator bandwidth).";
  }
  Vec Theta() const override {
    Vec t(1);
    t(0) = delay_ ? tau_ / c_dt_ : std::log10(lag_hz_);
    return t;
  }
  void SetTheta(const Vec& t) override {
    if (delay_)
      tau_ = t(0) * c_dt_;
    else
      lag_hz_ = std::pow(10.0, t(0));
  }
  JointRole joint_role() const override { return JointRole::kLtiFactor; }
  void FilterFactor(const FitContext& c, const double* x, double* out) const override {
    if (delay_)
      Shift(x, c.n, tau_ / c.dt, out);
    else
      Lowpass1(x, c.n, lag_hz_, c.dt, out);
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

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeLagCandidate() { return std::make_unique<LagCandidate>(); }

}  // namespace afm::doctor
