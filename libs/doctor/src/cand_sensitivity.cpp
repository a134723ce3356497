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
    if (!std::isfinite(best)) return Status::FailedPrecondition("sensitivity: no fit");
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
  void InputBasis(const FitContext& c, std::vector<std::vector<double>>& phi, bool* nonneg, bool* part_of_gain) const override {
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
    return "The sensitivity (output per unit input) is not constant: it changes by " + Fmt(hi, 2) + " % at the largest input and by " +
           Fmt(lo, 2) +
           " % at the smallest, relative to small signals, along one single-valued curve (no loop, thesis 4.8); "
           "the nominal model is linear in the input.";
  }

 private:
  PolySensitivity s_;
  int k_ = 2;
  std::vector<int> terms_;  // powers of x in the map (2, 3, 5)
};

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeSensitivityCandidate() { return std::make_unique<SensitivityCandidate>(); }

}  // namespace afm::doctor
