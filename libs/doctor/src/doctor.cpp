#include "afm/doctor/doctor.hpp"
#include "afm/doctor/uncertainty.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <memory>
#include <numeric>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/doctor/candidates.hpp"
#include "afm/doctor/model.hpp"
#include "fit_util.hpp"

namespace afm::doctor {

namespace {

using Clock = std::chrono::steady_clock;

double Since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::string Fmt(double x, int prec = 4) {
  std::ostringstream o;
  o.precision(prec);
  o << x;
  return o.str();
}

// Ranking criterion on the held-out error: BIC' = N_eff ln(MSE_val) + k ln(N_eff).
double Criterion(const FitContext& c, const Evaluation& ev) { return signal::Bic(c.n_eff_val(), ev.mse_val, ev.params); }

// A held-out MSE reduction this large needs only half the z: the projection statistic is
// conservative while the better model's residual still holds structure (a second effect).
constexpr double kLargeReduction = 0.2;
// A single that lowers the fitting block's MSE by this share explains part of the recording even
// when it extrapolates wrongly into the held-out block (a drift fitted under creep).
constexpr double kFitOnlyShare = 0.1;

struct Verdict {
  signal::HeldOutComparison cmp;
  double crit_gain = 0;  // criterion of the base minus that of the model
  bool accepted = false;
  std::string why;
};

// Is m better than base on the held-out part? (criteria (a)-(c) of doctor.hpp). N_eff uses the
// noise correlation time of m's own held-out residual (if m is right, that is noise).
Verdict Judge(const FitContext& c0, const Options& opt, const Evaluation& base, const Evaluation& m) {
  Verdict v;
  const auto e0 = base.ValResidual(c0), e1 = m.ValResidual(c0);
  v.cmp = signal::CompareHeldOut(e0.data(), e1.data(), e0.size(), 20);
  FitContext c = c0;
  c.tau_noise = std::clamp(signal::IntegratedAutocorrelationTime(e1.data(), e1.size(), 400), 1.0, 50.0);
  const double cb = Criterion(c, base), cm = Criterion(c, m);
  v.crit_gain = cb - cm;
  if (v.cmp.reduction < opt.min_mse_reduction)
    v.why = "held-out MSE reduction " + Fmt(100 * v.cmp.reduction, 3) + " % < " + Fmt(100 * opt.min_mse_reduction, 3) + " %";
  else if (v.cmp.z < opt.min_z && !(v.cmp.reduction >= kLargeReduction && v.cmp.z >= 0.5 * opt.min_z))
    v.why = "not significant on held-out data (z = " + Fmt(v.cmp.z, 3) + " < " + Fmt(opt.min_z, 3) +
            (v.cmp.reduction >= kLargeReduction ? ", and < " + Fmt(0.5 * opt.min_z, 3) + " for a large reduction" : "") + ")";
  else if (!(cm < cb))
    v.why = "information criterion not improved (" + Fmt(cm, 6) + " >= " + Fmt(cb, 6) + ")";
  else
    v.accepted = true;
  return v;
}

ResidualChecks Checks(const FitContext& c, const Evaluation& ev) {
  ResidualChecks r;
  const auto e = ev.ValResidual(c);
  r.rms = signal::Rms(e.data(), e.size());
  r.whiteness = signal::LjungBox(e.data(), e.size(), 20);
  r.input_correlation = signal::InputCorrelation(e.data(), c.U().data() + c.val0, e.size(), 20, 10);
  return r;
}

Json ChecksJson(const ResidualChecks& r) {
  Json j;
  j["residual_rms"] = r.rms;
  j["whiteness"] = {{"test", "Ljung-Box"},
                    {"lags", r.whiteness.lags},
                    {"q", r.whiteness.q},
                    {"p_value", r.whiteness.p_value},
                    {"max_abs_autocorrelation", r.whiteness.max_abs_rho},
                    {"white_at_1_percent", r.whiteness.white(0.01)}};
  j["input_correlation"] = {{"test", "Box-Jenkins cross-correlation after AR(10) prewhitening"},
                            {"max_lag_samples", r.input_correlation.max_lag},
                            {"max_abs_r", r.input_correlation.max_abs_r},
                            {"at_lag_samples", r.input_correlation.argmax_lag},
                            {"p_value", r.input_correlation.p_value},
                            {"uncorrelated_at_1_percent", r.input_correlation.uncorrelated(0.01)}};
  return j;
}

std::string DependsOn(const std::string& effect) {
  if (effect == "drift") return "time alone (it does not follow the input)";
  if (effect == "creep") return "the input's history: slow motion after input changes, following the input";
  if (effect == "hysteresis") return "the input's direction: the residual against the input forms loops";
  if (effect == "sensitivity_nonlinearity") return "the input's amplitude: a single-valued curve against the input";
  if (effect == "unmodeled_mode") return "the input's frequency content: a narrow band (a resonance)";
  if (effect == "actuator_lag") return "the input's rate of change: the residual follows the input's derivative";
  if (effect == "contact_stiffness") return "the input's frequency content around the bending mode";
  if (effect == "restoring_hysteresis") return "the mode's amplitude and direction of motion: its stiffness is hysteretic";
  if (effect == "cubic_stiffness") return "the mode's amplitude: its stiffness grows with its deflection";
  if (effect == "lateral_coupling") return "the lateral axes' position (X/Y), not the Z input";
  return effect;
}

// Location of the nominal residual in time and frequency (issue step 2).
Location Locate(const FitContext& c, const std::vector<double>& e, const signal::FrfEstimate& coh, const signal::Spectrum& psd) {
  Location L;
  const size_t n = c.n;
  const double dt = c.dt;
  // Local RMS in 200 windows.
  const size_t nw = std::min<size_t>(200, n / 8);
  const size_t wl = n / nw;
  std::vector<double> loc(nw);
  for (size_t w = 0; w < nw; ++w) {
    double s = 0;
    for (size_t i = w * wl; i < (w + 1) * wl; ++i) s += e[i] * e[i];
    loc[w] = std::sqrt(s / wl);
  }
  std::vector<double> srt = loc;
  std::nth_element(srt.begin(), srt.begin() + nw / 2, srt.end());
  const double med = srt[nw / 2];
  const double thr = 2.0 * med;
  const auto runs = fitutil::LoudRuns(loc, thr, 5);  // the five most energetic, in time order
  if (runs.empty()) {
    L.time_windows_s.push_back({0.0, n * dt});
  } else {
    for (const auto& [a, b] : runs) L.time_windows_s.push_back({a * wl * dt, b * wl * dt});
  }
  // Band: bins coherent with the input; else the central 80 % of the residual power.
  const double th = signal::CoherenceThreshold(coh.segments, 0.001);
  double tot = 0;
  std::vector<double> w(coh.f_hz.size(), 0.0);
  for (size_t b = 1; b < coh.f_hz.size(); ++b)
    if (coh.coherence[b] > th) {
      w[b] = coh.coherence[b] * psd.psd[b];
      tot += w[b];
    }
  L.band_coherent = tot > 0;
  if (!L.band_coherent) {
    for (size_t b = 1; b < psd.psd.size(); ++b) w[b] = psd.psd[b];
    tot = std::accumulate(w.begin(), w.end(), 0.0);
  }
  if (tot > 0) {
    double acc = 0;
    size_t lo = 0, hi = w.size() - 1;
    bool have_lo = false;
    for (size_t b = 0; b < w.size(); ++b) {
      acc += w[b];
      if (!have_lo && acc >= 0.1 * tot) {
        lo = b;
        have_lo = true;
      }
      if (acc >= 0.9 * tot) {
        hi = b;
        break;
      }
    }
    const double res = psd.resolution_hz;
    L.band_lo_hz = std::max(0.0, psd.f_hz[lo] - 0.5 * res);
    L.band_hi_hz = psd.f_hz[hi] + 0.5 * res;
  }
  // After steps and at turning points.
  const auto& u = c.U();
  std::vector<double> du(n > 1 ? n - 1 : 0);
  for (size_t i = 1; i < n; ++i) du[i - 1] = std::fabs(u[i] - u[i - 1]);
  const double range = c.u_max - c.u_min;
  if (range > 0 && n > 16) {
    std::vector<double> d2 = du;
    std::nth_element(d2.begin(), d2.begin() + d2.size() / 2, d2.end());
    const double step_thr = std::max(20.0 * d2[d2.size() / 2], 0.05 * range);
    const size_t W = std::max<size_t>(20, n / 50);
    std::vector<char> after(n, 0), turn(n, 0);
    size_t nsteps = 0;
    for (size_t i = 0; i + 1 < n; ++i)
      if (du[i] > step_thr) {
        ++nsteps;
        for (size_t k = i + 1; k < std::min(n, i + 1 + W); ++k) after[k] = 1;
      }
    // Turning points of the input with a 5 % excursion hysteresis.
    size_t nturn = 0;
    int dir = 0;
    double ext = u[0];
    size_t ext_i = 0;
    for (size_t i = 1; i < n; ++i) {
      if (dir >= 0 && u[i] > ext) {
        ext = u[i];
        ext_i = i;
      }
      if (dir <= 0 && u[i] < ext) {
        ext = u[i];
        ext_i = i;
      }
      if (dir >= 0 && u[i] < ext - 0.05 * range) {
        if (dir > 0) {
          ++nturn;
          for (size_t k = ext_i > W / 2 ? ext_i - W / 2 : 0; k < std::min(n, ext_i + W / 2); ++k) turn[k] = 1;
        }
        dir = -1;
        ext = u[i];
        ext_i = i;
      } else if (dir <= 0 && u[i] > ext + 0.05 * range) {
        if (dir < 0) {
          ++nturn;
          for (size_t k = ext_i > W / 2 ? ext_i - W / 2 : 0; k < std::min(n, ext_i + W / 2); ++k) turn[k] = 1;
        }
        dir = 1;
        ext = u[i];
        ext_i = i;
      }
    }
    double ea = 0, et = 0, ee = 0;
    size_t na = 0, nt = 0;
    for (size_t i = 0; i < n; ++i) {
      const double q = e[i] * e[i];
      ee += q;
      if (after[i]) {
        ea += q;
        ++na;
      }
      if (turn[i]) {
        et += q;
        ++nt;
      }
    }
    if (ee > 0 && nsteps > 0 && nsteps < n / 4) {
      L.after_steps_fraction = ea / ee;
      L.sample_share_after_steps = static_cast<double>(na) / n;
    }
    if (ee > 0 && nturn > 0 && nturn < n / 20) {
      L.at_turning_points_fraction = et / ee;
      L.sample_share_turning = static_cast<double>(nt) / n;
    }
  }
  return L;
}

Json SpecJson(const ModelSpec& spec, const LinearPart& lin, double duration_s) {
  Json j;
  auto tf = spec.ChainTf();
  if (tf.ok()) {
    signal::ModalTf m = *tf;
    m.gain = lin.a();
    m.offset = lin.o();
    j["linear_chain"] = m.ToJson();
  }
  if (spec.hysteresis.enabled())
    j["hysteresis"] = {{"model", "prandtl_ishlinskii"},
                       {"radii_input_units", spec.hysteresis.radii},
                       {"weights", spec.hysteresis.weights},
                       {"linear_weight", spec.hysteresis.linear_weight},
                       {"initial_memory_input_units", spec.hysteresis.initial_memory}};
  if (spec.sensitivity.enabled())
    j["sensitivity"] = {
        {"scale_input", spec.sensitivity.scale}, {"c2", spec.sensitivity.c2}, {"c3", spec.sensitivity.c3}, {"c5", spec.sensitivity.c5}};
  if (spec.drift_order > 0) {
    std::vector<double> d(lin.coef.begin() + 2, lin.coef.begin() + 2 + spec.drift_order);
    j["drift"] = {{"coefficients_of_t_over_T", d}, {"T_s", duration_s}};
  }
  if (spec.restoring_pair >= 0)
    j["restoring_force"] = {{"pole_pair_index", spec.restoring_pair},
                            {"params", physics::FieldsToJson(physics::RestoringForceParams::Fields(), spec.restoring)},
                            {"note", "that pole pair of the chain is this nonlinear mode (physics/restoring_force.hpp)"}};
  if (spec.lateral_basis) j["lateral_coupling_terms"] = spec.lateral_basis->size();
  j["form"] = "y = gain * chain(u + hysteresis(u) + sensitivity(u)) + offset + drift(t)";
  return j;
}

struct Fitted {
  std::vector<std::unique_ptr<Candidate>> cands;
  Evaluation ev;
  double crit = 0;
};

ModelSpec Compose(const ModelSpec& base, const std::vector<std::unique_ptr<Candidate>>& cands, int skip = -1) {
  ModelSpec s = base;
  for (size_t i = 0; i < cands.size(); ++i)
    if (static_cast<int>(i) != skip) cands[i]->Apply(s);
  return s;
}

int EffectParams(const std::vector<std::unique_ptr<Candidate>>& cands) {
  int k = 0;
  for (const auto& c : cands) k += c->params();
  return k;
}

}  // namespace

namespace {

// A greedy combination stage: the effects so far, their evaluation and the verdict against the
// previous stage.
struct Stage {
  std::vector<std::unique_ptr<Candidate>> cands;
  Evaluation ev;
  Verdict v;
};

// What the steps of Diagnose hand on to each other (doctor.hpp, procedure 1-3 and the report).
struct Run {
  Run(const recording::Recording& r, const Options& o) : rec(r), opt(o), t_start(Clock::now()) {}
  const recording::Recording& rec;
  const Options& opt;
  Clock::time_point t_start;
  Report R;
  FitContext c;
  ModelSpec base;            // the nominal alone
  std::vector<double> s0;    // its unit-gain chain output
  Evaluation ev0;            // with re-estimated gain and offset
  std::vector<double> e0;    // its residual
  signal::FrfEstimate coh0;  // residual against the input
  signal::Spectrum psd0;     // residual power
  std::vector<Fitted> singles;
  std::vector<int> accepted;  // indices into singles, best criterion first
  std::vector<Stage> stages;
  std::vector<std::string> chosen;  // selected effects in the order they were added
  NonlinearityTest nonlinearity;    // before any candidate is fitted
  Evaluation refit;                 // the nominal with one pole pair refitted (procedure 1b)
  bool refit_passes = false;        // it passes the criterion against ev0

  // The steps (kSteps below gives their order).
  Status CheckRecording();
  Status SplitRecording();
  Status FitNominal();
  Status RefitNominalPole();
  Status RefitOrEffects();
  Status ResidualSpectrum();
  Status TestNonlinearity();
  Status FitSingles();
  Status JudgeSingles();
  Status CombineEffects();
  Status ReportFindings();
  Status DescribeLocation();
  Status Summarise();
  Status KeepSignals();
  bool TryPartner(const Stage& cur, int pi, Stage& out);
  std::vector<Stage> Grow(int first, bool rescue);
};

// The recording is long enough, consistent and finite.
Status Run::CheckRecording() {
  const size_t n = rec.size();
  if (n < recording::kMinRows) return Status::InvalidArgument("doctor: recording too short (" + std::to_string(n) + " samples)");
  if (rec.y.size() != n) return Status::InvalidArgument("doctor: input and output lengths differ");
  if (!(rec.sample_rate_hz > 0)) return Status::InvalidArgument("doctor: sample_rate_hz must be positive");
  for (size_t i = 0; i < n; ++i)
    if (!std::isfinite(rec.u[i]) || !std::isfinite(rec.y[i]))
      return Status::InvalidArgument("doctor: non-finite sample at row " + std::to_string(i));
  return Status::Ok();
}

// The fitting context: the fitting and held-out blocks, input range, nominal, contact column.
Status Run::SplitRecording() {
  const size_t n = rec.size();
  R.sample_rate_hz = rec.sample_rate_hz;
  R.warnings = rec.warnings;
  c.u = &rec.u;
  c.y = &rec.y;
  c.dt = rec.dt();
  c.n = n;
  c.duration_s = n * c.dt;
  const size_t nv = static_cast<size_t>(std::ceil(opt.held_out_fraction * n));
  if (opt.held_out == "end") {
    c.fit0 = 0;
    c.fit1 = n - nv;
    c.val0 = n - nv;
    c.val1 = n;
  } else {
    c.val0 = 0;
    c.val1 = nv;
    c.fit0 = nv;
    c.fit1 = n;
  }
  c.u_min = *std::min_element(rec.u.begin(), rec.u.end());
  c.u_max = *std::max_element(rec.u.begin(), rec.u.end());
  c.u_absmax = std::max({std::fabs(c.u_min), std::fabs(c.u_max), 1e-300});
  c.nominal = rec.nominal;
  for (const auto& p : rec.nominal.poles)
    if (c.lowest_pole_hz == 0 || p.f_hz < c.lowest_pole_hz) c.lowest_pole_hz = p.f_hz;
  c.play_operators = opt.play_operators;
  for (size_t i = 0; i < rec.extra_names.size(); ++i)
    if (rec.extra_names[i] == "in_contact" && rec.extra[i].size() == n) c.in_contact = rec.extra[i];
  // Lateral channels: positions when present, else the lateral electrode voltages.
  for (const auto& names : {std::vector<std::string>{"x_m", "y_m"}, std::vector<std::string>{"vx_V", "vy_V"}}) {
    for (size_t i = 0; i < rec.extra_names.size(); ++i)
      if (std::find(names.begin(), names.end(), rec.extra_names[i]) != names.end() && rec.extra[i].size() == n)
        c.lateral.push_back({rec.extra_names[i], rec.extra[i]});
    if (!c.lateral.empty()) break;
  }
  R.fit_begin = c.fit0;
  R.fit_end = c.fit1;
  R.val_begin = c.val0;
  R.val_end = c.val1;
  std::ostringstream v;
  v << "samples " << c.val0 << " to " << c.val1 - 1 << " (t = " << Fmt(c.val0 * c.dt) << " to " << Fmt(c.val1 * c.dt) << " s): the "
    << (opt.held_out == "end" ? "last " : "first ") << Fmt(100.0 * nv / n, 3)
    << " % of the recording, one contiguous block; every model is fitted on samples " << c.fit0 << " to " << c.fit1 - 1
    << " and simulated in free run from the recorded input alone";
  R.validation = v.str();
  return Status::Ok();
}

// Procedure 1: the nominal as given and with re-estimated gain and offset; its residual.
Status Run::FitNominal() {
  const size_t n = rec.size();
  base.nominal = rec.nominal;
  AFM_RETURN_IF_ERROR(SimulateChain(base, rec.u, c.dt, s0));
  {
    std::vector<double> yg(n);
    for (size_t i = 0; i < n; ++i) yg[i] = rec.nominal.gain * s0[i] + rec.nominal.offset;
    R.fit_nominal_as_given_percent = signal::FitPercent(rec.y.data() + c.val0, yg.data() + c.val0, c.n_val());
  }
  ev0 = Evaluate(c, base, 0);
  if (!ev0.ok) return Status::FailedPrecondition("doctor: nominal simulation failed: " + ev0.error);
  R.gain_nominal = rec.nominal.gain;
  R.offset_nominal = rec.nominal.offset;
  R.gain_estimated = ev0.lin.a();
  R.offset_estimated = ev0.lin.o();
  R.fit_nominal_percent = ev0.fit_val_percent;
  e0.resize(n);
  for (size_t i = 0; i < n; ++i) e0[i] = rec.y[i] - ev0.yhat[i];
  c.tau_noise = std::clamp(signal::IntegratedAutocorrelationTime(e0.data() + c.fit0, c.n_fit(), 400), 1.0, 50.0);
  return Status::Ok();
}

// Procedure 1b: a nominal that is itself slightly wrong. One pole pair of the nominal (any: a
// resonance, an amplifier section, a pair above the Nyquist frequency whose quasi-static share
// still shows) may move by up to kNominalPoleShift in frequency and by a factor 0.5..2 in damping: a refit of the nominal, not missing
// physics (a pole a few % off is a calibration of the nominal, as its gain and offset are). The refit competes with the effects
// (RefitOrEffects): it replaces the nominal, with no effect named, when it passes the criterion
// (a)-(c) against the nominal with re-estimated gain and offset and no accepted single effect
// passes it against the refit. Otherwise the effects are judged against the gain/offset nominal
// as if the refit had not been tried (a real effect near a pole, e.g. moved contact zeros, is not
// absorbed by it). A nominal that is off and an effect at once are not told apart.
constexpr double kNominalPoleShift = 0.05;  // relative pole frequency change allowed, +-

Status Run::RefitNominalPole() {
  const auto& poles = rec.nominal.poles;
  auto eval = [&](int i, double f, double z) {
    ModelSpec m = base;
    m.moved_poles = {{i, signal::ModalPair{f, z}}};
    return Evaluate(c, m, 2);
  };
  int bi = -1;
  double bf = 0, bz = 0, bsse = ev0.mse_fit;
  for (size_t i = 0; i < poles.size(); ++i) {
    const auto& p = poles[i];
    for (int k = -5; k <= 5; ++k) {
      if (k == 0) continue;
      const double f = p.f_hz * (1.0 + kNominalPoleShift * k / 5.0);
      const Evaluation e = eval(static_cast<int>(i), f, p.zeta);
      if (e.ok && e.mse_fit < bsse) {
        bsse = e.mse_fit;
        bi = static_cast<int>(i);
        bf = f;
        bz = p.zeta;
      }
    }
  }
  if (bi < 0) return Status::Ok();
  // Refine the frequency and the damping of the best pair (fitting part only).
  const auto& p0 = poles[bi];
  double fbest = 0;
  bf = fitutil::GridThenGolden(
      [&](double f) {
        const Evaluation e = eval(bi, f, bz);
        return e.ok ? e.mse_fit : std::numeric_limits<double>::infinity();
      },
      std::max(p0.f_hz * (1 - kNominalPoleShift), bf - 0.01 * p0.f_hz), std::min(p0.f_hz * (1 + kNominalPoleShift), bf + 0.01 * p0.f_hz), 5,
      10, &fbest);
  const double lz = fitutil::GridThenGolden(
      [&](double l) {
        const Evaluation e = eval(bi, bf, p0.zeta * std::pow(2.0, l));
        return e.ok ? e.mse_fit : std::numeric_limits<double>::infinity();
      },
      -1.0, 1.0, 9, 10, &fbest);
  bz = p0.zeta * std::pow(2.0, lz);
  refit = eval(bi, bf, bz);
  if (!refit.ok) return Status::Ok();
  const Verdict v = Judge(c, opt, ev0, refit);
  refit_passes = v.accepted;
  R.nominal_refit = {{"pole_index", bi},
                     {"f_hz_nominal", p0.f_hz},
                     {"zeta_nominal", p0.zeta},
                     {"f_hz", bf},
                     {"zeta", bz},
                     {"fit_percent", refit.fit_val_percent},
                     {"mse_reduction", v.cmp.reduction},
                     {"z", v.cmp.z},
                     {"status", v.accepted ? "passes against the gain/offset nominal" : "rejected: " + v.why}};
  return Status::Ok();
}

// Procedure 1b, decided: the refitted nominal replaces the nominal when no accepted single
// effect passes the criterion against it; then nothing is missing.
Status Run::RefitOrEffects() {
  if (!refit_passes || accepted.empty()) {
    if (refit_passes) {  // nothing accepted against the gain/offset nominal, but the refit passes
      R.nominal_refitted = true;
    } else {
      return Status::Ok();
    }
  } else {
    for (int i : accepted) {
      const Verdict v = Judge(c, opt, refit, singles[i].ev);
      if (v.accepted) {
        R.nominal_refit["status"] = "not used: " + singles[i].cands[0]->effect() + " passes against the refitted nominal";
        return Status::Ok();
      }
    }
    R.nominal_refitted = true;
  }
  R.nominal_refit["status"] = "used: no single effect passes against the refitted nominal";
  accepted.clear();
  ev0 = refit;
  R.gain_estimated = ev0.lin.a();
  R.offset_estimated = ev0.lin.o();
  R.fit_nominal_refit_percent = ev0.fit_val_percent;
  for (size_t i = 0; i < rec.size(); ++i) e0[i] = rec.y[i] - ev0.yhat[i];
  return Status::Ok();
}

// Procedure 2: residual spectrum and coherence with the input; the four strongest coherent
// peaks (relative to the nominal's response) seed the searches of mode-like effects.
Status Run::ResidualSpectrum() {
  const size_t n = rec.size();
  coh0 = signal::EstimateFrf(rec.u.data(), e0.data(), n, rec.sample_rate_hz);
  psd0 = signal::WelchPsd(e0.data(), n, rec.sample_rate_hz);
  const double th = signal::CoherenceThreshold(coh0.segments, 0.001);
  std::vector<std::pair<double, double>> pk;
  for (size_t b = 2; b + 1 < coh0.f_hz.size(); ++b) {
    const double g = coh0.coherence[b];
    if (g > th && g >= coh0.coherence[b - 1] && g >= coh0.coherence[b + 1])
      pk.push_back({g * std::abs(coh0.h[b]) / std::max(1e-300, std::abs(rec.nominal.Response(coh0.f_hz[b]))), coh0.f_hz[b]});
  }
  std::sort(pk.rbegin(), pk.rend());
  for (size_t i = 0; i < pk.size() && i < 4; ++i) c.residual_peaks_hz.push_back(pk[i].second);
  return Status::Ok();
}

// Procedure 2, before any candidate: could any linear model explain the recording?
Status Run::TestNonlinearity() {
  nonlinearity = DetectNonlinearity(c);
  c.nonlinear = nonlinearity.detected;
  return Status::Ok();
}

// Procedure 3, first half: every candidate alone on top of the nominal.
Status Run::FitSingles() {
  for (auto& proto : MakeCandidates()) {
    if (!opt.candidates.empty() && std::find(opt.candidates.begin(), opt.candidates.end(), proto->effect()) == opt.candidates.end())
      continue;
    const auto t0 = Clock::now();
    CandidateScore sc;
    sc.effect = proto->effect();
    std::string why;
    if (!proto->Applicable(c, &why)) {
      sc.status = "not applicable: " + why;
      R.candidates.push_back(sc);
      continue;
    }
    Status st = proto->Fit(c, base, s0);
    if (!st.ok()) {
      sc.status = "rejected: " + st.message();
      sc.seconds = Since(t0);
      R.candidates.push_back(sc);
      continue;
    }
    if (proto->Theta().size() > 0) Polish(c, base, {proto.get()}, 10);
    Fitted f;
    std::vector<std::unique_ptr<Candidate>> one;
    one.push_back(std::move(proto));
    f.ev = Evaluate(c, Compose(base, one), EffectParams(one));
    f.cands = std::move(one);
    sc.variant = f.cands[0]->variant();
    sc.seconds = Since(t0);
    if (!f.ev.ok) {
      sc.status = "rejected: " + f.ev.error;
      R.candidates.push_back(sc);
      continue;
    }
    sc.fit_percent = f.ev.fit_val_percent;
    sc.fit_part_percent = f.ev.fit_fit_percent;
    sc.params = f.ev.params;
    R.candidates.push_back(sc);
    singles.push_back(std::move(f));
  }
  return Status::Ok();
}

// The noise correlation time from the best single's held-out residual; each single judged
// against the nominal (criteria (a)-(c)); the accepted ones ranked by the criterion.
Status Run::JudgeSingles() {
  {
    const Evaluation* bestv = &ev0;
    for (const auto& f : singles)
      if (f.ev.mse_val < bestv->mse_val) bestv = &f.ev;
    const auto eb = bestv->ValResidual(c);
    c.tau_noise = std::clamp(signal::IntegratedAutocorrelationTime(eb.data(), eb.size(), 400), 1.0, 50.0);
    R.tau_noise_samples = c.tau_noise;
  }
  const double crit0 = Criterion(c, ev0);
  for (size_t i = 0; i < singles.size(); ++i) {
    singles[i].crit = Criterion(c, singles[i].ev);
    const Verdict v = Judge(c, opt, ev0, singles[i].ev);
    for (auto& sc : R.candidates)
      if (sc.effect == singles[i].cands[0]->effect()) {
        sc.mse_reduction = v.cmp.reduction;
        sc.z = v.cmp.z;
        sc.criterion = singles[i].crit - crit0;
        sc.status = v.accepted ? "accepted" : "rejected: " + v.why;
      }
    if (v.accepted) accepted.push_back(static_cast<int>(i));
  }
  std::sort(accepted.begin(), accepted.end(), [&](int a, int b) { return singles[a].crit < singles[b].crit; });
  return Status::Ok();
}

// The current set with single pi added: the new effect fitted on top of the current model, each
// member refitted on top of the others (one alternation), the nonlinear parameters polished
// jointly, then the joint refits (below). Records the combination's score in the report; false
// if it cannot be simulated or evaluated.
bool Run::TryPartner(const Stage& cur, int pi, Stage& out) {
  std::vector<std::unique_ptr<Candidate>> set;
  for (const auto& k : cur.cands) set.push_back(k->Clone());
  std::unique_ptr<Candidate> nb = singles[pi].cands[0]->Clone();
  {
    std::vector<double> sb;
    const ModelSpec b = Compose(base, set);
    if (!SimulateChain(b, rec.u, c.dt, sb).ok() || !nb->Fit(c, b, sb).ok()) return false;
  }
  set.push_back(std::move(nb));
  for (size_t m = 0; m < set.size(); ++m) {
    std::vector<double> sb;
    const ModelSpec b = Compose(base, set, static_cast<int>(m));
    std::unique_ptr<Candidate> re = set[m]->Clone();
    if (!SimulateChain(b, rec.u, c.dt, sb).ok()) return false;
    if (re->Fit(c, b, sb).ok()) set[m] = std::move(re);
  }
  std::vector<Candidate*> ptrs;
  for (auto& k : set) ptrs.push_back(k.get());
  Polish(c, base, ptrs, 8);
  Evaluation ev = Evaluate(c, Compose(base, set), EffectParams(set));
  if (!ev.ok) return false;
  // The alternation starts from the single-effect fits, each of which has taken up part of
  // its partner's signature. Where the members allow it, all their parameters are refitted
  // jointly on the fitting part, from several starts and also with each member's simpler
  // structures (e.g. one creep time constant fewer); the fits (and the alternation's) are
  // ranked like models, by the held-out criterion.
  {
    std::vector<std::vector<std::unique_ptr<Candidate>>> trials;
    auto add_trial = [&](int replace, std::unique_ptr<Candidate> with) {
      std::vector<std::unique_ptr<Candidate>> t;
      for (size_t m = 0; m < set.size(); ++m) t.push_back(static_cast<int>(m) == replace ? std::move(with) : set[m]->Clone());
      trials.push_back(std::move(t));
    };
    add_trial(-1, nullptr);
    for (size_t m = 0; m < set.size(); ++m)
      for (auto& v : set[m]->Simpler()) add_trial(static_cast<int>(m), std::move(v));
    for (auto& joint : trials) {
      std::vector<Candidate*> jp;
      for (auto& k : joint) jp.push_back(k.get());
      if (!JointRefit(c, base, jp)) break;  // the combination does not qualify
      Polish(c, base, jp, 8);
      Evaluation evj = Evaluate(c, Compose(base, joint), EffectParams(joint));
      if (evj.ok && Criterion(c, evj) < Criterion(c, ev)) {
        set = std::move(joint);
        ev = std::move(evj);
      }
    }
  }
  CandidateScore cs;
  for (const auto& k : set) cs.effect += (cs.effect.empty() ? "" : "+") + k->effect();
  cs.fit_percent = ev.fit_val_percent;
  cs.fit_part_percent = ev.fit_fit_percent;
  cs.params = ev.params;
  const Verdict vv = Judge(c, opt, cur.ev, ev);
  cs.mse_reduction = vv.cmp.reduction;
  cs.z = vv.cmp.z;
  cs.criterion = -vv.crit_gain;
  cs.status = vv.accepted ? "passes against " + std::to_string(cur.cands.size()) + " effect(s)" : "rejected: " + vv.why;
  R.combinations.push_back(cs);
  out.cands = std::move(set);
  out.ev = std::move(ev);
  return true;
}

// Procedure 3, second half: greedy combination on top of the best single effect, partners
// being the other singles that reduced the held-out error at all (the best three); a stage is
// kept while it passes against the previous one, up to max_effects.
Status Run::CombineEffects() {
  int first = -1;
  bool rescue = false;
  std::vector<int> starts;  // rescue: the singles that explain part of the residual
  if (!accepted.empty()) {
    first = accepted[0];
  } else if (!R.nominal_refitted) {
    // No effect passes alone. Two that each explain part of the residual may pass together (creep
    // and drift: a fit of either alone takes up part of the other's signature and extrapolates
    // wrongly into the held-out block). The starts are the singles with a positive held-out
    // reduction that is weakly significant (z > 2) or large (>= 20 %: z is conservative while the
    // residual holds the partner), and those that explain >= kFitOnlyShare of the fitting block's
    // MSE (their wrong extrapolation can cancel or reverse the gain on the held-out block); the
    // pair must then pass the criterion against the nominal, and nothing is selected when none does.
    for (size_t i = 0; i < singles.size(); ++i) {
      const Verdict v = Judge(c, opt, ev0, singles[i].ev);
      const bool part = (v.cmp.reduction > 0 && (v.cmp.z > 2.0 || v.cmp.reduction >= kLargeReduction)) ||
                        singles[i].ev.mse_fit <= (1.0 - kFitOnlyShare) * ev0.mse_fit;
      if (!part) continue;
      starts.push_back(static_cast<int>(i));
      if (first < 0 || singles[i].crit < singles[first].crit) first = static_cast<int>(i);
    }
    rescue = first >= 0 && opt.max_effects >= 2;
  }
  if (first < 0 || (accepted.empty() && !rescue)) return Status::Ok();
  if (!rescue) {
    stages = Grow(first, false);
    return Status::Ok();
  }
  // The rescue tries the kRescueStarts best starts by the held-out criterion and the
  // kRescueStarts that explain the most of the fitting block (the pair need not contain the best
  // single: a mode can take up part of creep's step response while creep alone extrapolates
  // wrongly), and keeps the pair (or triple) with the lowest criterion that passes against the
  // nominal.
  constexpr size_t kRescueStarts = 2;
  std::vector<int> by_crit = starts, by_fit = starts, tried;
  std::sort(by_crit.begin(), by_crit.end(), [&](int a, int b) { return singles[a].crit < singles[b].crit; });
  std::sort(by_fit.begin(), by_fit.end(), [&](int a, int b) { return singles[a].ev.mse_fit < singles[b].ev.mse_fit; });
  for (size_t i = 0; i < kRescueStarts; ++i)
    for (const auto* list : {&by_crit, &by_fit})
      if (i < list->size() && std::find(tried.begin(), tried.end(), (*list)[i]) == tried.end()) tried.push_back((*list)[i]);
  double best = std::numeric_limits<double>::infinity();
  for (int st : tried) {
    std::vector<Stage> trial = Grow(st, true);
    if (trial.size() < 2) continue;
    const double cr = Criterion(c, trial.back().ev);
    if (cr < best) {
      best = cr;
      stages = std::move(trial);
    }
  }
  return Status::Ok();
}

// The greedy stages from single `first` (CombineEffects): partners are the other singles that
// reduced the held-out error with z > 2 (the best three) and up to two that explain part of the
// fitting block; a stage is kept while it passes against the previous one (rescue: the first
// pair against the nominal), up to max_effects. A rescue that adds nothing returns no stage.
std::vector<Stage> Run::Grow(int first, bool rescue) {
  std::vector<Stage> stages;
  Stage s1;
  s1.cands.push_back(singles[first].cands[0]->Clone());
  s1.ev = singles[first].ev;
  s1.v = Judge(c, opt, ev0, s1.ev);
  stages.push_back(std::move(s1));
  std::vector<int> partners;
  for (size_t i = 0; i < singles.size(); ++i) {
    if (static_cast<int>(i) == first) continue;
    const Verdict v = Judge(c, opt, ev0, singles[i].ev);
    if (v.cmp.reduction > 0 && v.cmp.z > 2.0) partners.push_back(static_cast<int>(i));
  }
  std::sort(partners.begin(), partners.end(), [&](int a, int b) { return singles[a].crit < singles[b].crit; });
  if (partners.size() > 3) partners.resize(3);
  // Also up to two singles that explain part of the fitting block (its MSE lower by 10 % or more)
  // but not the held-out one: alone they may extrapolate wrongly (a drift fitted under creep),
  // on top of their partner they need not.
  std::vector<int> fit_only;
  for (size_t i = 0; i < singles.size(); ++i) {
    const int ii = static_cast<int>(i);
    if (ii == first || std::find(partners.begin(), partners.end(), ii) != partners.end()) continue;
    if (singles[i].ev.mse_fit <= (1.0 - kFitOnlyShare) * ev0.mse_fit) fit_only.push_back(ii);
  }
  std::sort(fit_only.begin(), fit_only.end(), [&](int a, int b) { return singles[a].ev.mse_fit < singles[b].ev.mse_fit; });
  for (size_t i = 0; i < fit_only.size() && i < 2; ++i) partners.push_back(fit_only[i]);
  while (static_cast<int>(stages.size()) < opt.max_effects) {
    const Stage& cur = stages.back();
    Stage best;
    double best_crit = std::numeric_limits<double>::infinity();
    for (int pi : partners) {
      const std::string eff = singles[pi].cands[0]->effect();
      bool used = false;
      for (const auto& k : cur.cands) used = used || k->effect() == eff;
      if (used) continue;
      Stage trial;
      if (!TryPartner(cur, pi, trial)) continue;
      const double cr = Criterion(c, trial.ev);
      if (cr < best_crit) {
        best_crit = cr;
        best.cands = std::move(trial.cands);
        best.ev = std::move(trial.ev);
      }
    }
    if (best.cands.empty()) break;
    best.v = Judge(c, opt, rescue && stages.size() == 1 ? ev0 : cur.ev, best.ev);
    if (!best.v.accepted) break;
    stages.push_back(std::move(best));
  }
  if (rescue && stages.size() < 2) stages.clear();
  return stages;
}

// The findings: the selected effects in the order they were added (parameters and explanation
// from the final model), then the accepted singles not selected, as alternatives.
Status Run::ReportFindings() {
  const Evaluation& evb = stages.empty() ? ev0 : stages.back().ev;
  R.mismatch = !stages.empty();
  R.fit_best_percent = evb.fit_val_percent;
  R.nominal_checks = Checks(c, ev0);
  R.best_checks = Checks(c, evb);
  R.best_model = SpecJson(evb.spec, evb.lin, c.duration_s);
  R.located = Locate(c, e0, coh0, psd0);
  R.located.nonlinearity = nonlinearity;
  if (stages.empty()) return Status::Ok();
  const Stage& fin = stages.back();
  R.best_model["uncertainty"] = ParameterUncertainty(c, evb.spec, EffectParams(fin.cands));
  for (size_t st = 0; st < stages.size(); ++st) {
    const std::string eff = stages[st].cands.back()->effect();
    const Candidate* k = nullptr;
    for (const auto& m : fin.cands)
      if (m->effect() == eff) k = m.get();
    if (!k) continue;
    EffectFinding f;
    f.effect = eff;
    f.variant = k->variant();
    f.parameters = k->Parameters(c, fin.ev);
    f.explanation = k->Explain(c, fin.ev);
    f.fit_percent = stages[st].ev.fit_val_percent;
    f.improvement_points = stages[st].ev.fit_val_percent - (st == 0 ? ev0.fit_val_percent : stages[st - 1].ev.fit_val_percent);
    f.mse_reduction = stages[st].v.cmp.reduction;
    f.z = stages[st].v.cmp.z;
    f.selected = true;
    R.missing_physics.push_back(f);
    chosen.push_back(eff);
  }
  for (int i : accepted) {
    const auto& f0 = singles[i];
    const std::string eff = f0.cands[0]->effect();
    if (std::find(chosen.begin(), chosen.end(), eff) != chosen.end()) continue;
    EffectFinding f;
    f.effect = eff;
    f.variant = f0.cands[0]->variant();
    f.parameters = f0.cands[0]->Parameters(c, f0.ev);
    f.explanation = "Alternative (explains less than the selected model): " + f0.cands[0]->Explain(c, f0.ev);
    f.fit_percent = f0.ev.fit_val_percent;
    f.improvement_points = f0.ev.fit_val_percent - ev0.fit_val_percent;
    const Verdict v = Judge(c, opt, ev0, f0.ev);
    f.mse_reduction = v.cmp.reduction;
    f.z = v.cmp.z;
    f.selected = false;
    R.missing_physics.push_back(f);
  }
  return Status::Ok();
}

// Where the residual shows, in words (Location::summary, depends_on).
Status Run::DescribeLocation() {
  Location& L = R.located;
  std::ostringstream s;
  if (!R.mismatch) {
    L.depends_on = "nothing beyond the noise";
    s << "The nominal model (gain " << Fmt(R.gain_estimated) << ", offset " << Fmt(R.offset_estimated)
      << " re-estimated) explains the recording to within its noise: no candidate effect lowers the held-out error "
         "significantly (residual RMS "
      << Fmt(R.nominal_checks.rms) << ").";
  } else {
    std::string dep;
    for (size_t i = 0; i < chosen.size(); ++i) dep += (i ? "; and " : "") + DependsOn(chosen[i]);
    L.depends_on = dep;
    s << "The residual of the nominal model (RMS " << Fmt(signal::Rms(e0.data(), rec.size())) << ") depends on " << dep << ".";
    if (L.band_hi_hz > 0)
      s << " Its " << (L.band_coherent ? "input-coherent " : "") << "power lies mostly between " << Fmt(L.band_lo_hz) << " and "
        << Fmt(L.band_hi_hz) << " Hz.";
    if (L.after_steps_fraction >= 0)
      s << " " << Fmt(100 * L.after_steps_fraction, 3) << " % of it falls within the settling windows after input steps ("
        << Fmt(100 * L.sample_share_after_steps, 3) << " % of the samples).";
    if (L.at_turning_points_fraction >= 0)
      s << " " << Fmt(100 * L.at_turning_points_fraction, 3) << " % of it falls near the input's turning points ("
        << Fmt(100 * L.sample_share_turning, 3) << " % of the samples).";
    if (L.time_windows_s.size() == 1 && L.time_windows_s[0].first == 0.0 && std::fabs(L.time_windows_s[0].second - c.duration_s) < 1e-9)
      s << " It is spread over the whole record.";
  }
  if (!L.nonlinearity.summary.empty()) s << " " << L.nonlinearity.summary;
  L.summary = s.str();
  return Status::Ok();
}

// The verdict in one sentence and the criterion in words.
Status Run::Summarise() {
  {
    std::ostringstream s;
    if (!R.mismatch) {
      if (R.nominal_refitted)
        s << "No mismatch: the nominal model with re-estimated gain and offset and its pole pair at "
          << Fmt(R.nominal_refit["f_hz_nominal"].get<double>()) << " Hz refitted to " << Fmt(R.nominal_refit["f_hz"].get<double>())
          << " Hz (zeta " << Fmt(R.nominal_refit["zeta"].get<double>()) << ") fits " << Fmt(R.fit_nominal_refit_percent)
          << " % of the held-out data (" << Fmt(R.fit_nominal_percent)
          << " % with gain and offset alone); no candidate improves it significantly.";
      else
        s << "No mismatch: the nominal model with re-estimated gain and offset fits " << Fmt(R.fit_nominal_percent)
          << " % of the held-out data and no candidate improves it significantly.";
    } else {
      s << "Missing physics: ";
      for (size_t i = 0; i < chosen.size(); ++i) s << (i ? " + " : "") << chosen[i];
      s << ". Held-out fit " << Fmt(R.fit_nominal_percent) << " % (nominal, gain and offset re-estimated) -> " << Fmt(R.fit_best_percent)
        << " % with the effect" << (chosen.size() > 1 ? "s" : "") << " added.";
    }
    R.summary = s.str();
  }
  std::ostringstream s;
  s << "A model is preferred to a simpler one only if, on the held-out samples, (a) its mean-square error is lower "
       "by at least "
    << Fmt(100 * opt.min_mse_reduction, 3) << " %, (b) the reduction is significant (projection z >= " << Fmt(opt.min_z, 3)
    << ": the change of the prediction explains part of the simpler model's error, not noise; z >= " << Fmt(0.5 * opt.min_z, 3)
    << " suffices for a reduction of 20 % or more) and (c) N_eff ln(MSE) + k ln(N_eff) is lower (k fitted parameters, N_eff = "
       "held-out samples / noise correlation time). mismatch = false when no effect passes against the nominal "
       "model with re-estimated gain and offset (and, when that refit passes the same test, one pole pair "
       "moved by at most "
    << Fmt(100 * kNominalPoleShift, 3) << " %).";
  R.criterion = s.str();
  return Status::Ok();
}

// Options::keep_signals: the recorded and simulated signals, residual spectra and coherences.
Status Run::KeepSignals() {
  if (!opt.keep_signals) return Status::Ok();
  const size_t n = rec.size();
  const Evaluation& evb = stages.empty() ? ev0 : stages.back().ev;
  R.u = rec.u;
  R.y = rec.y;
  R.y_nominal = ev0.yhat;
  R.y_best = evb.yhat;
  std::vector<double> eb(n);
  for (size_t i = 0; i < n; ++i) eb[i] = rec.y[i] - evb.yhat[i];
  const auto psdb = signal::WelchPsd(eb.data(), n, rec.sample_rate_hz);
  const auto cohb = signal::EstimateFrf(rec.u.data(), eb.data(), n, rec.sample_rate_hz);
  R.psd_f_hz = psd0.f_hz;
  R.psd_nominal = psd0.psd;
  R.psd_best = psdb.psd;
  R.coherence_nominal = coh0.coherence;
  R.coherence_best = cohb.coherence;
  return Status::Ok();
}

struct Step {
  const char* name;
  Status (Run::*run)();
};

// The procedure of doctor.hpp, in order.
constexpr Step kSteps[] = {
    {"check the recording", &Run::CheckRecording},
    {"split into fitting and held-out blocks", &Run::SplitRecording},
    {"1. fit the nominal (gain and offset)", &Run::FitNominal},
    {"1b. refit one pole pair of the nominal (a few %)", &Run::RefitNominalPole},
    {"2. residual spectrum and coherence", &Run::ResidualSpectrum},
    {"2b. test whether any linear model explains the recording", &Run::TestNonlinearity},
    {"3a. fit every candidate alone", &Run::FitSingles},
    {"3b. judge the singles against the nominal", &Run::JudgeSingles},
    {"1b. the refitted nominal or the effects", &Run::RefitOrEffects},
    {"3c. combine effects greedily", &Run::CombineEffects},
    {"report the findings", &Run::ReportFindings},
    {"describe where the residual shows", &Run::DescribeLocation},
    {"summarise", &Run::Summarise},
    {"keep the signals", &Run::KeepSignals},
};

}  // namespace

Result<Report> Diagnose(const recording::Recording& rec, const Options& opt) {
  Run r(rec, opt);
  AFM_RETURN_IF_ERROR(opt.Validate());
  for (const Step& s : kSteps) AFM_RETURN_IF_ERROR((r.*s.run)());
  r.R.seconds = Since(r.t_start);
  return std::move(r.R);
}

Json Report::ToJson() const {
  Json j;
  j["format"] = "afm-doctor-report/1";
  j["mismatch"] = mismatch;
  j["fit_nominal_percent"] = fit_nominal_percent;
  j["nominal_refitted"] = nominal_refitted;
  if (!nominal_refit.is_null()) j["nominal_refit"] = nominal_refit;
  if (nominal_refitted) j["fit_nominal_refit_percent"] = fit_nominal_refit_percent;
  j["fit_best_percent"] = fit_best_percent;
  j["fit_nominal_as_given_percent"] = fit_nominal_as_given_percent;
  j["validation"] = validation;
  j["validation_samples"] = {val_begin, val_end};
  j["fitting_samples"] = {fit_begin, fit_end};
  j["calibration"] = {{"gain_nominal", gain_nominal},
                      {"gain_estimated", gain_estimated},
                      {"offset_nominal", offset_nominal},
                      {"offset_estimated", offset_estimated},
                      {"note", "re-estimated before any effect is tried: a miscalibrated gain or offset is not missing physics"}};
  Json loc;
  loc["time_windows_s"] = Json::array();
  for (const auto& [a, b] : located.time_windows_s) loc["time_windows_s"].push_back({a, b});
  loc["band_hz"] = {located.band_lo_hz, located.band_hi_hz};
  loc["band_from"] = located.band_coherent ? "coherence of the residual with the input" : "residual power (not coherent with the input)";
  loc["depends_on"] = located.depends_on;
  loc["summary"] = located.summary;
  if (located.after_steps_fraction >= 0) loc["after_steps_energy_fraction"] = located.after_steps_fraction;
  if (located.at_turning_points_fraction >= 0) loc["at_turning_points_energy_fraction"] = located.at_turning_points_fraction;
  loc["nonlinearity"] = located.nonlinearity.ToJson();
  j["located"] = loc;
  j["missing_physics"] = Json::array();
  for (const auto& f : missing_physics)
    j["missing_physics"].push_back({{"effect", f.effect},
                                    {"variant", f.variant},
                                    {"explanation", f.explanation},
                                    {"parameters", f.parameters},
                                    {"fit_percent", f.fit_percent},
                                    {"improvement_points", f.improvement_points},
                                    {"mse_reduction", f.mse_reduction},
                                    {"z", f.z},
                                    {"role", f.selected ? "selected" : "alternative"}});
  j["candidates"] = Json::array();
  for (const auto& s : candidates)
    j["candidates"].push_back({{"effect", s.effect},
                               {"variant", s.variant},
                               {"status", s.status},
                               {"fit_percent", s.fit_percent},
                               {"fit_part_percent", s.fit_part_percent},
                               {"mse_reduction", s.mse_reduction},
                               {"z", s.z},
                               {"criterion_vs_nominal", s.criterion},
                               {"parameters", s.params},
                               {"seconds", s.seconds}});
  j["combinations"] = Json::array();
  for (const auto& s : combinations)
    j["combinations"].push_back({{"effects", s.effect},
                                 {"status", s.status},
                                 {"fit_percent", s.fit_percent},
                                 {"fit_part_percent", s.fit_part_percent},
                                 {"mse_reduction", s.mse_reduction},
                                 {"z", s.z},
                                 {"criterion_vs_previous", s.criterion},
                                 {"parameters", s.params}});
  j["checks"] = {{"nominal", ChecksJson(nominal_checks)}, {"best", ChecksJson(best_checks)}};
  j["criterion"] = criterion;
  j["summary"] = summary;
  j["best_model"] = best_model;
  j["noise_correlation_time_samples"] = tau_noise_samples;
  j["sample_rate_hz"] = sample_rate_hz;
  j["seconds"] = seconds;
  j["warnings"] = warnings;
  return j;
}

}  // namespace afm::doctor
