// Coupling of the lateral axes into Z (issue 14 part 2; thesis 2.3: the piezo tube bends to move
// the tip in X and Y, and its bending moves it in Z too). Two parts, in the recording's lateral
// channels x, y (metres, or volts of the lateral electrodes):
//   - linear crosstalk: an eccentric bore or a tilted sample makes Z follow x and y;
//   - the scanner's bow: the bent tube's end moves on an arc, z ~ -(x^2 + y^2) / (2 R) (quadratic).
// Model: the coupled signal enters as an input-equivalent addition,
//   v = u + U sum_k w_k phi_k,  phi in {x/X, y/Y, (x/X)^2, (y/Y)^2}  (X, Y: max |x|, max |y|),
// and passes the chain's linear form, so y_hat += sum_k c_k LTI(phi_k) with c_k solved with the
// gain and offset by least squares (w_k = c_k / (a U), input units over U). The terms are chosen
// by the information criterion on the fitting part among {linear, quadratic, both}. Applicable
// when the recording has lateral channels that move (FitContext::lateral).
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "afm/doctor/candidates.hpp"
#include "fit_util.hpp"

namespace afm::doctor {
namespace {

using namespace fitutil;

class LateralCandidate final : public Candidate {
 public:
  std::string effect() const override { return "lateral_coupling"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<LateralCandidate>(*this); }
  bool Applicable(const FitContext& c, std::string* why) const override {
    for (const auto& [name, col] : c.lateral)
      if (col.size() == c.n && *std::max_element(col.begin(), col.end()) > *std::min_element(col.begin(), col.end())) return true;
    if (why) *why = "the recording has no lateral channel that moves (x_m, y_m or vx_V, vy_V)";
    return false;
  }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& base_s) override {
    if (base.lateral_basis) return Status::FailedPrecondition("the base model already holds a lateral coupling");
    // Basis signals: linear then quadratic terms of every moving channel, normalised.
    std::vector<std::vector<double>> lin, quad;
    std::vector<std::string> lin_names, quad_names;
    for (const auto& [name, col] : c.lateral) {
      if (col.size() != c.n) continue;
      double X = 0;
      for (double v : col) X = std::max(X, std::fabs(v));
      if (!(X > 0) || *std::max_element(col.begin(), col.end()) == *std::min_element(col.begin(), col.end())) continue;
      std::vector<double> l(c.n), q(c.n);
      for (size_t i = 0; i < c.n; ++i) {
        l[i] = col[i] / X;
        q[i] = l[i] * l[i];
      }
      lin.push_back(std::move(l));
      quad.push_back(std::move(q));
      lin_names.push_back(name);
      quad_names.push_back(name + "^2");
      scales_.push_back(X);
    }
    if (lin.empty()) return Status::FailedPrecondition("no moving lateral channel");
    std::vector<std::vector<double>> base_r;
    AFM_RETURN_IF_ERROR(ExtraRegressors(c, base, base_r));
    double best = std::numeric_limits<double>::infinity();
    for (int form = 0; form < 3; ++form) {  // 0 linear, 1 quadratic, 2 both
      auto basis = std::make_shared<std::vector<std::vector<double>>>();
      std::vector<std::string> names;
      if (form != 1) {
        basis->insert(basis->end(), lin.begin(), lin.end());
        names.insert(names.end(), lin_names.begin(), lin_names.end());
      }
      if (form != 0) {
        basis->insert(basis->end(), quad.begin(), quad.end());
        names.insert(names.end(), quad_names.begin(), quad_names.end());
      }
      ModelSpec spec = base;
      spec.lateral_basis = basis;
      std::vector<std::vector<double>> r;
      if (!ExtraRegressors(c, spec, r).ok()) continue;
      std::vector<const double*> ex;
      for (const auto& q : r) ex.push_back(q.data());
      const LinearPart lp = SolveLinear(c, base_s.data(), base.drift_order, ex);
      if (!lp.ok) continue;
      const double ic = BicFit(c, lp.sse_fit, 2 + base.drift_order + static_cast<int>(r.size()));
      if (ic < best) {
        best = ic;
        basis_ = basis;
        names_ = names;
        form_ = form;
      }
    }
    if (!basis_) return Status::FailedPrecondition("lateral coupling: no fit");
    variant_ = form_ == 0   ? "linear crosstalk from the lateral axes"
               : form_ == 1 ? "scanner bow (quadratic in the lateral position)"
                            : "linear crosstalk and scanner bow";
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override { spec.lateral_basis = basis_; }
  int params() const override { return basis_ ? static_cast<int>(basis_->size()) : 0; }
  // The weights w_k (input units over U, per normalised basis term) from the final evaluation.
  std::vector<double> Weights(const FitContext& c, const Evaluation& ev) const {
    std::vector<double> w;
    const size_t n_basis = basis_ ? basis_->size() : 0, k = ev.lin.coef.size();
    const double a = ev.lin.a();
    for (size_t j = 0; j < n_basis && k >= n_basis; ++j) w.push_back(a != 0 ? ev.lin.coef[k - n_basis + j] / a : 0.0);
    return w;
  }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    Json j;
    const auto w = Weights(c, ev);
    Json terms = Json::array();
    for (size_t i = 0; i < w.size(); ++i) {
      const size_t ch = i % scales_.size();
      terms.push_back({{"term", names_[i]},
                       {"input_units_at_full_scale", w[i]},
                       {"channel_full_scale", scales_[ch]},
                       {"note", "input-equivalent Z at |channel| = full scale"}});
    }
    j["terms"] = terms;
    j["form"] = variant_;
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    const auto w = Weights(c, ev);
    std::string t;
    for (size_t i = 0; i < w.size(); ++i) t += (i ? ", " : "") + names_[i] + " " + Fmt(w[i]);
    return "The output follows the lateral axes, which the nominal (a Z model alone) leaves out: the tube bends to move X and Y "
           "and moves the tip in Z as well (thesis 2.3; " +
           variant_ + "). Input-equivalent Z at full lateral scale: " + t + " input units.";
  }

 private:
  std::shared_ptr<const std::vector<std::vector<double>>> basis_;
  std::vector<std::string> names_;
  std::vector<double> scales_;
  int form_ = 0;
};

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeLateralCandidate() { return std::make_unique<LateralCandidate>(); }

}  // namespace afm::doctor
