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
      if (idx_ < 0 || std::fabs(std::log(nom.zeros[i].f_hz / fpole)) < std::fabs(std::log(nom.zeros[idx_].f_hz / fpole)))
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
          auto sim = signal::LtiBatch::Create(r, c.dt);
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
    if (!std::isfinite(best)) return Status::FailedPrecondition("contact: no fit");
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
    std::string s = "The bending mode's zero pair sits at " + Fmt(new_.f_hz, 4) + " Hz (damping " + Fmt(new_.zeta, 2) +
                    "), not at the nominal " + Fmt(old_.f_hz, 4) + " Hz, while its pole at " + Fmt(fref_, 4) +
                    " Hz stays: the contact-to-cantilever stiffness ratio differs from the "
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

std::unique_ptr<Candidate> fitutil::MakeContactCandidate() { return std::make_unique<ContactCandidate>(); }

}  // namespace afm::doctor
