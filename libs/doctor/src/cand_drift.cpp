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
    return std::isfinite(best) ? Status::Ok() : Status::FailedPrecondition("drift: no fit");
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
    return "The output wanders with time independently of the input: a " + variant_ + " drift of " + Fmt(total) +
           " output units over the " + Fmt(c.duration_s) + " s record (" + Fmt(ev.lin.coef[2 + o0] / c.duration_s) +
           " per s), which the nominal model, having no term in time alone, leaves out.";
  }

 private:
  int order_ = 1;
};

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeDriftCandidate() { return std::make_unique<DriftCandidate>(); }

}  // namespace afm::doctor
