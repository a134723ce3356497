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
    if (!std::isfinite(best)) return Status::FailedPrecondition("hysteresis: no fit");
    // Normalise: a = A + sum c_i carries the gain, w_0 = A / a, w_i = c_i / a.
    double atot = best_lp.a();
    for (int i = 0; i < K; ++i) atot += best_lp.coef[2 + base.drift_order + i];
    if (atot == 0) return Status::FailedPrecondition("hysteresis: zero gain");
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
           "branches differ by up to " +
           Fmt(100.0 * lw, 3) +
           " % of the output range (a rate-independent hysteresis loop, as of a piezo's polarisation); the "
           "nominal linear model has a single-valued input-output relation.";
  }
  Vec Theta() const override { return {}; }
  JointRole joint_role() const override { return JointRole::kInputMap; }
  void InputBasis(const FitContext& c, std::vector<std::vector<double>>& phi, bool* nonneg, bool* part_of_gain) const override {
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

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeHysteresisCandidate() { return std::make_unique<HysteresisCandidate>(); }

}  // namespace afm::doctor
