// Nonlinear restoring forces inside a mode (issue 14 part 2): hysteresis in the restoring force
// (Bouc-Wen, the benchmark of Noel & Schoukens 2016) and cubic stiffness (Duffing, as in the
// Silverbox benchmark), on the effect module physics/restoring_force.hpp. The nominal's lowest
// complex pole pair is taken as the mechanical mode and simulated with the nonlinear force; the
// rest of the chain acts on its output (model.hpp, ModelSpec::restoring_pair).
//
// Fitted: the mode's small-signal frequency and damping (as factors of the nominal's, bounded
// 0.8..1.25 and 0.3..3) and the force law (Bouc-Wen: rho in [0, 0.95] and beta gamma, beta delta
// times U = max |u| in [-20, 20]; Duffing: k3 U^2 in [-0.1, 20]); gain and offset are linear (least
// squares) at every trial. A coarse grid of force laws, then bounded Levenberg-Marquardt with the
// exact chain (Polish), both on the first 24 000 fitting samples; the doctor then polishes on all. Applicable only when DetectNonlinearity
// fired (FitContext::nonlinear) and the input excites the mode: at least 5 % of the input's variance within 0.5..2 times the mode's
// frequency. Otherwise the nonlinearity acts quasi-statically and is an input-side map
// (hysteresis, sensitivity_nonlinearity), which those simpler candidates already cover.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "afm/core/units.hpp"
#include "afm/doctor/candidates.hpp"
#include "afm/signal/spectra.hpp"
#include "fit_util.hpp"

namespace afm::doctor {
namespace {

using namespace fitutil;
using Vec = Eigen::VectorXd;

// Lowest complex pole pair of the nominal whose removal leaves a strictly proper chain (or a
// unit gain without delay); -1 if none. why: the reason when none.
int MechanicalPair(const signal::ModalTf& nominal, std::string* why) {
  int best = -1;
  for (size_t i = 0; i < nominal.poles.size(); ++i)
    if (nominal.poles[i].zeta < 1.0 && (best < 0 || nominal.poles[i].f_hz < nominal.poles[best].f_hz)) best = static_cast<int>(i);
  if (best < 0) {
    if (why) *why = "the nominal has no complex pole pair (no mode for a restoring force)";
    return -1;
  }
  signal::ModalTf r = nominal;
  r.poles.erase(r.poles.begin() + best);
  const bool trivial = r.order() == 0 && r.relative_degree() == 0 && r.delay_s == 0;
  if (!trivial && r.relative_degree() < 1) {
    if (why) *why = "the chain beside the nominal's lowest mode is not strictly proper";
    return -1;
  }
  return best;
}

// Share of the (mean-removed) input variance within [0.5 f, 2 f].
double ShareNear(const FitContext& c, double f_hz) {
  const auto ps = signal::WelchPsd(c.U().data(), c.n, 1.0 / c.dt);
  double tot = 0, in = 0;
  for (size_t b = 1; b < ps.psd.size(); ++b) {
    tot += ps.psd[b];
    if (ps.f_hz[b] >= 0.5 * f_hz && ps.f_hz[b] <= 2.0 * f_hz) in += ps.psd[b];
  }
  return tot > 0 ? in / tot : 0.0;
}

// Fitting samples of the grid search and its first polish.
constexpr size_t kSearchSamples = 24000;

class RestoringCandidate final : public Candidate {
 public:
  enum class Law { kBoucWen, kDuffing };
  explicit RestoringCandidate(Law law) : law_(law) {
    variant_ = law == Law::kBoucWen ? "Bouc-Wen hysteretic restoring force (nu = 1) in the lowest mode"
                                    : "cubic stiffness (Duffing) in the lowest mode";
  }
  std::string effect() const override { return law_ == Law::kBoucWen ? "restoring_hysteresis" : "cubic_stiffness"; }
  std::unique_ptr<Candidate> Clone() const override { return std::make_unique<RestoringCandidate>(*this); }
  bool Applicable(const FitContext& c, std::string* why) const override {
    if (!c.nonlinear) {
      if (why) *why = "the nonlinearity test found no evidence against a linear model";
      return false;
    }
    const int p = MechanicalPair(c.nominal, why);
    if (p < 0) return false;
    const double sh = ShareNear(c, c.nominal.poles[p].f_hz);
    if (sh < 0.05) {
      if (why)
        *why = "the input hardly excites the nominal's lowest mode (" + Fmt(100 * sh, 3) +
               " % of its variance within 0.5..2 times its frequency; < 5 %: a nonlinearity acts quasi-statically there)";
      return false;
    }
    return true;
  }
  Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& base_s) override {
    std::string why;
    pair_ = MechanicalPair(c.nominal, &why);
    if (pair_ < 0) return Status::FailedPrecondition(why);
    if (base.restoring_pair >= 0) return Status::FailedPrecondition("the base model already holds a restoring-force mode");
    f0_ = c.nominal.poles[pair_].f_hz;
    z0_ = std::max(1e-5, c.nominal.poles[pair_].zeta);
    U_ = c.u_absmax;
    // Coarse grid of force laws at the nominal mode; best by fitting-part SSE.
    std::vector<Vec> grid;
    if (law_ == Law::kBoucWen) {
      for (double rho : {0.2, 0.5, 0.8})
        for (double bg : {0.0, 1.0, 3.0})
          for (double bd : {-3.0, -1.0, 0.0, 1.0, 3.0}) grid.push_back((Vec(5) << 1.0, 1.0, rho, bg, bd).finished());
    } else {
      for (double k3 : {-0.05, 0.03, 0.1, 0.3, 1.0, 3.0, 10.0}) grid.push_back((Vec(3) << 1.0, 1.0, k3).finished());
    }
    // The search runs on a prefix of the record holding at most kSearchSamples fitting samples
    // (free run from the start, so the prefix is simulated exactly as in the full record); the
    // caller polishes on the whole fitting part.
    const size_t np = std::min(c.n, c.fit0 + kSearchSamples);
    std::vector<double> u(c.U().begin(), c.U().begin() + np), y(c.Y().begin(), c.Y().begin() + np);
    FitContext cs = c;
    cs.u = &u;
    cs.y = &y;
    cs.n = np;
    cs.duration_s = np * c.dt;
    cs.fit1 = std::min(c.fit1, np);
    cs.val0 = std::min(c.val0, np);
    cs.val1 = std::min(c.val1, np);
    // A refit (on top of other effects, a combination) starts from the current force law alone.
    if (th_.size() == static_cast<int>(grid[0].size())) grid = {th_};
    double best = std::numeric_limits<double>::infinity();
    Vec bt;
    std::vector<double> s;
    for (const Vec& g : grid) {
      SetTheta(g);
      ModelSpec spec = base;
      Apply(spec);
      if (!SimulateChain(spec, cs.U(), cs.dt, s).ok()) continue;
      const LinearPart lp = SolveLinear(cs, s.data(), spec.drift_order);
      if (lp.ok && lp.sse_fit < best) {
        best = lp.sse_fit;
        bt = g;
      }
    }
    if (!std::isfinite(best)) return Status::FailedPrecondition(effect() + ": no force law of the grid could be simulated");
    SetTheta(bt);
    Polish(cs, base, {this}, 30);
    return Status::Ok();
  }
  void Apply(ModelSpec& spec) const override {
    spec.restoring_pair = pair_;
    spec.restoring = Params();
  }
  int params() const override { return static_cast<int>(th_.size()); }
  Vec Theta() const override { return th_; }
  void SetTheta(const Vec& th) override { th_ = th; }
  void Bounds(Vec& lo, Vec& hi) const override {
    if (law_ == Law::kBoucWen) {
      lo = (Vec(5) << 0.8, 0.3, 0.0, -20.0, -20.0).finished();
      hi = (Vec(5) << 1.25, 3.0, 0.95, 20.0, 20.0).finished();
    } else {
      lo = (Vec(3) << 0.8, 0.3, -0.1).finished();
      hi = (Vec(3) << 1.25, 3.0, 20.0).finished();
    }
  }
  physics::RestoringForceParams Params() const {
    physics::RestoringForceParams p;
    p.f_hz = f0_ * th_(0);
    p.zeta = std::clamp(z0_ * th_(1), 1e-5, 2.0);
    if (law_ == Law::kBoucWen) {
      p.rho = th_(2);
      p.bg_per_u = th_(3) / U_;
      p.bd_per_u = th_(4) / U_;
    } else {
      p.k3_per_u2 = th_(2) / (U_ * U_);
    }
    return p;
  }
  Json Parameters(const FitContext& c, const Evaluation& ev) const override {
    const auto p = Params();
    Json j;
    j["mode_pole_pair_index"] = pair_;
    j["f_hz"] = p.f_hz;
    j["zeta"] = p.zeta;
    j["nominal_f_hz"] = f0_;
    j["nominal_zeta"] = z0_;
    const double gain = ev.lin.a();  // output units per input unit (small-signal static)
    j["gain_output_per_input"] = gain;
    j["offset_output_units"] = ev.lin.o();
    // Physical form when the input is a force (N) and the output a displacement (m):
    // K0 = 1 / gain (N/m), m = K0 / w^2, c = 2 zeta sqrt(m K0) (restoring_force.hpp).
    const double K0 = gain != 0 ? 1.0 / gain : 0.0, w = TwoPi(p.f_hz);
    Json phys;
    phys["K0_small_signal_stiffness_N_per_m"] = K0;
    phys["m_kg"] = K0 / (w * w);
    phys["c_N_s_per_m"] = 2.0 * p.zeta * std::sqrt(std::fabs(K0 / (w * w) * K0));
    if (law_ == Law::kBoucWen) {
      j["rho"] = p.rho;
      j["bg_per_input_unit"] = p.bg_per_u;
      j["bd_per_input_unit"] = p.bd_per_u;
      phys["k_N_per_m"] = (1.0 - p.rho) * K0;
      phys["alpha_N_per_m"] = p.rho * K0;
      phys["beta_gamma_per_m"] = p.bg_per_u * K0;
      phys["beta_delta_per_m"] = p.bd_per_u * K0;
      phys["note"] = "with nu = 1 only beta gamma and beta delta are identifiable (beta scales both)";
    } else {
      j["k3_per_input_unit2"] = p.k3_per_u2;
      phys["k_N_per_m"] = K0;
      phys["k3_N_per_m3"] = p.k3_per_u2 * K0 * K0 * K0;
    }
    j["if_input_is_force_N_and_output_displacement_m"] = phys;
    return j;
  }
  std::string Explain(const FitContext& c, const Evaluation& ev) const override {
    const auto p = Params();
    if (law_ == Law::kBoucWen)
      return "The mode at " + Fmt(p.f_hz) + " Hz does not restore linearly: a share rho = " + Fmt(p.rho) +
             " of its small-signal stiffness is hysteretic (Bouc-Wen, beta gamma = " + Fmt(p.bg_per_u) +
             ", beta delta = " + Fmt(p.bd_per_u) +
             " per input unit), so its stiffness and damping change with the amplitude and the direction of motion; the nominal "
             "linear mode has one stiffness.";
    return "The mode at " + Fmt(p.f_hz) + " Hz stiffens with its deflection (cubic stiffness k3 / k^3 = " + Fmt(p.k3_per_u2) +
           " per input unit squared, Duffing): its resonance moves with the amplitude, which the nominal linear mode cannot do.";
  }

 private:
  Law law_;
  int pair_ = -1;
  double f0_ = 1, z0_ = 0.01, U_ = 1;
  Vec th_;
};

}  // namespace

std::unique_ptr<Candidate> fitutil::MakeBoucWenCandidate() {
  return std::make_unique<RestoringCandidate>(RestoringCandidate::Law::kBoucWen);
}
std::unique_ptr<Candidate> fitutil::MakeDuffingCandidate() {
  return std::make_unique<RestoringCandidate>(RestoringCandidate::Law::kDuffing);
}

}  // namespace afm::doctor
