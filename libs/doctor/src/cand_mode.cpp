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
    struct Hit {
      double f, z, sse;
    };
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
    if (!std::isfinite(best.sse)) return Status::FailedPrecondition("mode: no fit");
    LinearPart lp;
    sse_at(best.f, best.z, &lp);
    const int nd = base.drift_order;
    const double A = lp.a();
    if (A == 0) return Status::FailedPrecondition("mode: zero gain");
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
    return "A resonance the nominal model does not have: a mode at " + Fmt(fp_, 4) + " Hz (damping ratio " + Fmt(zp_, 2) +
           ") with its zero pair at " + Fmt(fz_, 4) +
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

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeModeCandidate() { return std::make_unique<ModeCandidate>(); }

}  // namespace afm::doctor
