#include "afm/doctor/suite.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <optional>

#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/hysteresis.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sensitivity.hpp"
#include "plant_sim.hpp"

namespace afm::doctor {

namespace {

// ---- Inputs (control volts) ----------------------------------------------------------------
struct InputSpec {
  double steps_amp = 0;  // random step levels in [-amp, amp]
  double dwell_lo_s = 0.2, dwell_hi_s = 0.5;
  double ms_amp = 0;  // multisine RMS
  double ms_lo_hz = 5, ms_hi_hz = 200;
  double noise_amp = 0;  // band-limited noise RMS
  double noise_hz = 1000;
  double tri_amp = 0, tri_hz = 5;
  double tri_fm = 0;  // relative frequency modulation of the triangle (rates vary)
  double sine_amp = 0, sine_hz = 10;
  double step_at_s = -1, step_to = 0;  // a single step
};

std::vector<double> MakeInput(const InputSpec& s, double fs, size_t n, uint64_t seed) {
  Rng rng(seed, "suite.input");
  std::vector<double> u(n, 0.0);
  const double dt = 1.0 / fs;
  if (s.steps_amp > 0) {
    double level = 0;
    double next = 0.05 * n * dt;
    for (size_t k = 0; k < n; ++k) {
      const double t = k * dt;
      if (t >= next) {
        level = s.steps_amp * (2.0 * rng.Uniform() - 1.0);
        next = t + s.dwell_lo_s + (s.dwell_hi_s - s.dwell_lo_s) * rng.Uniform();
      }
      u[k] += level;
    }
  }
  if (s.ms_amp > 0) {
    const int K = 12;
    std::vector<double> f(K), ph(K);
    for (int i = 0; i < K; ++i) {
      f[i] = s.ms_lo_hz * std::pow(s.ms_hi_hz / s.ms_lo_hz, i / (K - 1.0));
      ph[i] = TwoPi(1.0) * rng.Uniform();
    }
    const double a = s.ms_amp * std::sqrt(2.0 / K);
    for (size_t k = 0; k < n; ++k)
      for (int i = 0; i < K; ++i) u[k] += a * std::sin(TwoPi(f[i]) * k * dt + ph[i]);
  }
  if (s.noise_amp > 0) {
    // White noise through four first-order low-passes at noise_hz, scaled to the RMS.
    std::vector<double> w(n);
    double x1 = 0, x2 = 0, x3 = 0, x4 = 0;
    const double al = std::exp(-TwoPi(s.noise_hz) * dt);
    for (size_t k = 0; k < n; ++k) {
      x1 = al * x1 + (1 - al) * rng.Normal();
      x2 = al * x2 + (1 - al) * x1;
      x3 = al * x3 + (1 - al) * x2;
      x4 = al * x4 + (1 - al) * x3;
      w[k] = x4;
    }
    double ss = 0;
    for (double v : w) ss += v * v;
    const double g = ss > 0 ? s.noise_amp / std::sqrt(ss / n) : 0.0;
    for (size_t k = 0; k < n; ++k) u[k] += g * w[k];
  }
  if (s.tri_amp > 0) {
    // Instantaneous frequency tri_hz (1 + tri_fm sin(2 pi t / (n dt / 3))): three slow sweeps of
    // the rate over the record, so that rate-independent effects can be told from LTI ones.
    double cyc = 0.25;
    for (size_t k = 0; k < n; ++k) {
      const double ph = std::fmod(cyc, 1.0);
      u[k] += s.tri_amp * (ph < 0.5 ? 4.0 * ph - 1.0 : 3.0 - 4.0 * ph);
      cyc += dt * s.tri_hz * (1.0 + s.tri_fm * std::sin(TwoPi(3.0 / (n * dt)) * k * dt));
    }
  }
  if (s.sine_amp > 0)
    for (size_t k = 0; k < n; ++k) u[k] += s.sine_amp * std::sin(TwoPi(s.sine_hz) * k * dt);
  if (s.step_at_s >= 0)
    for (size_t k = 0; k < n; ++k)
      if (k * dt >= s.step_at_s) u[k] += s.step_to;
  return u;
}

// ---- The generating instrument --------------------------------------------------------------
struct Truth {
  physics::ModalPlantParams plant;  // includes creep, drift, noise and the true tf
  std::optional<physics::HysteresisParams> hyst;
  double hyst_scale_V = 100.0;                     // electrode volts per input volt
  std::optional<physics::SensitivityParams> sens;  // v_ref in input volts
};

// input -> hysteresis -> sensitivity -> ModalPlant (creep -> G) + drift + noise.
Result<std::vector<double>> Generate(const Truth& tr, const std::vector<double>& u, uint64_t seed) {
  std::optional<physics::HysteresisModel> h;
  double hnorm = 1.0;
  if (tr.hyst) {
    auto m = physics::HysteresisModel::Create(*tr.hyst);
    if (!m.ok()) return m.status();
    h = std::move(*m);
    h->Reset();
    hnorm = 1.0 / (tr.hyst_scale_V * h->SmallSignalGain());
  }
  std::optional<physics::NonlinearSensitivity> sens;
  if (tr.sens) {
    auto m = physics::NonlinearSensitivity::Create(*tr.sens);
    if (!m.ok()) return m.status();
    sens = *m;
  }
  auto chain = [&](double x) {
    double v = x;
    if (h) v = h->Step(x * tr.hyst_scale_V) * hnorm;
    if (sens) v = sens->EvaluateNormalized(v);
    return v;
  };
  // History: the input rose from 0 to u[0] before the record (hysteresis memory).
  double v0 = 0;
  for (int i = 1; i <= 200; ++i) v0 = chain(u[0] * i / 200.0);
  std::vector<double> v(u.size());
  if (!v.empty()) v[0] = v0;
  for (size_t k = 1; k < u.size(); ++k) v[k] = chain(u[k]);
  return suitegen::RunModalPlant(tr.plant, v, seed);
}

double CreepFraction(const physics::LtiCreepParams& c) {
  double fast = 1.0;
  for (size_t i = 0; i < c.pole_hz.size(); ++i) fast *= c.pole_hz[i] / c.zero_hz[i];
  return 1.0 - fast;
}

struct CaseDef {
  std::string name;
  std::vector<std::string> truth;
  std::string concealment;
  double fs;
  size_t n_quick, n_full;
};

const std::vector<CaseDef>& Defs() {
  static const std::vector<CaseDef> d = {
      {"creep_under_multisine", {"creep"}, "15 % creep (0.13 s) under steps with a superposed multisine", 10e3, 30000, 120000},
      {"creep_two_time_constants", {"creep"}, "two creep time constants (0.4 s, 40 ms) after random steps", 5e3, 20000, 100000},
      {"drift_like_creep", {"drift"}, "a slow output drift after a single step, looking like creep", 20e3, 30000, 120000},
      {"hysteresis_noise_level", {"hysteresis"}, "Bouc-Wen loop opening of about two noise RMS on a triangle", 20e3, 30000, 120000},
      {"hysteresis_preisach_sine", {"hysteresis"}, "Preisach hysteresis in the electrical path, 10 Hz sine", 5e3, 20000, 100000},
      {"sensitivity_sine", {"sensitivity_nonlinearity"}, "a few % sensitivity growth with amplitude on a sine", 10e3, 30000, 120000},
      {"weak_extra_mode", {"unmodeled_mode"}, "a weak 540 Hz mode (peak +25 %) under band-limited noise", 60e3, 36000, 120000},
      {"small_delay", {"actuator_lag"}, "an extra delay of 1.5 samples (25 us) under a multisine", 60e3, 36000, 120000},
      {"amplifier_lag", {"actuator_lag"}, "an extra 3 kHz first-order lag under band-limited noise", 60e3, 36000, 120000},
      {"pole_zero_flip", {"contact_stiffness"}, "bending-mode zeros moved from 430 Hz to 345 Hz (below the pole)", 60e3, 36000, 120000},
      {"creep_and_hysteresis", {"creep", "hysteresis"}, "creep and a Bouc-Wen loop at once", 10e3, 30000, 120000},
      {"drift_and_mode", {"drift", "unmodeled_mode"}, "output drift and a weak 540 Hz mode at once", 60e3, 36000, 120000},
      {"null_noise", {}, "no effect: band-limited noise input", 60e3, 36000, 120000},
      {"null_steps_2kHz", {}, "no effect: random steps at 2 kHz", 2e3, 20000, 60000},
      {"null_miscalibrated", {}, "no effect, but the nominal gain is 25 % high and its offset 50 mV off", 20e3, 30000, 120000},
      {"null_100Hz", {}, "no effect: slow steps sampled at 100 Hz", 100, 3000, 12000},
  };
  return d;
}

}  // namespace

std::vector<std::string> SuiteCaseNames() {
  std::vector<std::string> v;
  for (const auto& d : Defs()) v.push_back(d.name);
  return v;
}

Result<SuiteCase> MakeSuiteCase(const std::string& name, const SuiteOptions& o) {
  const CaseDef* def = nullptr;
  for (const auto& d : Defs())
    if (d.name == name) def = &d;
  if (!def) return Status::NotFound("suite: unknown case \"" + name + "\"");
  const double fs = def->fs;
  const size_t n = o.quick ? def->n_quick : def->n_full;
  const double T = n / fs;
  const uint64_t seed = o.seed * 1000003ull + Rng::Hash(name);
  Rng prng(seed, "suite.params");  // small random variation of the hidden parameters
  auto vary = [&](double x, double rel) { return x * (1.0 + rel * (2.0 * prng.Uniform() - 1.0)); };
  SuiteCase c;
  c.name = name;
  c.truth = def->truth;
  c.concealment = def->concealment;
  Truth tr;
  const double noise = 1e-3;  // 1 mV RMS (6 mV p-p, thesis 6.5: 5 mV p-p)
  tr.plant = suitegen::ThesisRig(fs, noise);
  signal::ModalTf nominal = tr.plant.tf;
  InputSpec in;
  Json tp;
  if (name == "creep_under_multisine") {
    const double p = vary(1.2, 0.2), a = vary(0.15, 0.2);
    tr.plant.creep = {{p}, {p / (1.0 - a)}};
    in.steps_amp = 0.6;
    in.dwell_lo_s = 0.3;
    in.dwell_hi_s = 0.7;
    in.ms_amp = 0.05;
    in.ms_lo_hz = 5;
    in.ms_hi_hz = 300;
    tp["creep"] = {{"creep_fraction", CreepFraction(tr.plant.creep)}, {"slowest_time_constant_s", 1.0 / TwoPi(p)}};
  } else if (name == "creep_two_time_constants") {
    const double p1 = vary(0.4, 0.2), p2 = vary(4.0, 0.2);
    tr.plant.creep = {{p1, p2}, {p1 * 1.12, p2 * 1.10}};
    in.steps_amp = 0.6;
    in.dwell_lo_s = 0.5;
    in.dwell_hi_s = 1.5;
    tp["creep"] = {{"creep_fraction", CreepFraction(tr.plant.creep)}, {"slowest_time_constant_s", 1.0 / TwoPi(p1)}};
  } else if (name == "drift_like_creep") {
    const double rate = vary(0.012, 0.3);  // V/s: 2-3 % of the step over the record
    tr.plant.drift.rate_V_per_s = rate * (o.quick ? 1.0 : 0.25);
    in.step_at_s = 0.1 * T;
    in.step_to = 0.6;
    in.ms_amp = 0.03;
    in.ms_lo_hz = 10;
    in.ms_hi_hz = 500;
    tp["drift"] = {{"rate_per_s", tr.plant.drift.rate_V_per_s}};
  } else if (name == "hysteresis_noise_level" || name == "creep_and_hysteresis") {
    physics::HysteresisParams h;
    h.law = physics::HysteresisLaw::kBoucWen;
    h.drive = physics::HysteresisDrive::kInputDerivative;
    h.k_h = vary(name == "creep_and_hysteresis" ? 0.08 : 0.012, 0.2);
    h.bouc_wen.a = 1.0;
    h.bouc_wen.beta = 0.02;
    h.bouc_wen.gamma = 0.01;
    h.bouc_wen.n = 1.0;
    h.max_substep_V = 0.5;
    tr.hyst = h;
    tr.hyst_scale_V = 100.0;
    in.tri_amp = 0.8;
    in.tri_hz = name == "creep_and_hysteresis" ? 2.0 : vary(5.0, 0.2);
    in.tri_fm = 0.7;
    if (name == "creep_and_hysteresis") {
      const double p = vary(1.5, 0.2);
      tr.plant.creep = {{p}, {p / (1.0 - 0.12)}};
      in.tri_amp = 0.5;
      in.steps_amp = 0.4;
      in.dwell_lo_s = 0.4;
      in.dwell_hi_s = 0.8;
      tp["creep"] = {{"creep_fraction", CreepFraction(tr.plant.creep)}, {"slowest_time_constant_s", 1.0 / TwoPi(p)}};
    }
  } else if (name == "hysteresis_preisach_sine") {
    physics::HysteresisParams h;  // the project's reference Preisach hysteresis (electrical path)
    tr.hyst = h;
    tr.hyst_scale_V = 100.0;
    in.sine_amp = vary(0.9, 0.1);
    in.sine_hz = 10.0;
  } else if (name == "sensitivity_sine") {
    physics::SensitivityParams s;
    s.v_ref_V = 1.0;
    s.k2 = 0.0;
    s.k3 = vary(0.06, 0.3);
    s.k5 = vary(0.03, 0.3);
    tr.sens = s;
    in.sine_amp = 0.9;
    in.sine_hz = vary(7.0, 0.3);
    in.ms_amp = 0.02;
  } else if (name == "weak_extra_mode" || name == "drift_and_mode") {
    const double f = vary(540.0, 0.05);
    tr.plant.tf.poles.push_back({f, 0.02});
    tr.plant.tf.zeros.push_back({f * 1.05, 0.02});
    in.noise_amp = 0.25;
    in.noise_hz = 2000;
    tp["unmodeled_mode"] = {{"f_hz", f}};
    if (name == "drift_and_mode") {
      tr.plant.drift.rate_V_per_s = vary(0.05, 0.3) * (o.quick ? 1.0 : 0.3);
      tp["drift"] = {{"rate_per_s", tr.plant.drift.rate_V_per_s}};
    }
  } else if (name == "small_delay") {
    const double d = vary(1.5, 0.2) / fs;
    tr.plant.tf.delay_s += d;
    in.ms_amp = 0.3;
    in.ms_lo_hz = 50;
    in.ms_hi_hz = 5000;
    tp["actuator_lag"] = {{"delay_s", d}};
  } else if (name == "amplifier_lag") {
    const double f = vary(3000.0, 0.2);
    tr.plant.tf.real_poles_hz.push_back(f);
    in.noise_amp = 0.3;
    in.noise_hz = 3000;
    tp["actuator_lag"] = {{"corner_hz", f}, {"time_constant_s", 1.0 / TwoPi(f)}};
  } else if (name == "pole_zero_flip") {
    for (auto& z : tr.plant.tf.zeros)
      if (std::fabs(z.f_hz - 430.0) < 1.0) z.f_hz = vary(345.0, 0.03);
    in.steps_amp = 0.5;
    in.dwell_lo_s = 0.05;
    in.dwell_hi_s = 0.1;
    in.noise_amp = 0.05;
    in.noise_hz = 2000;
    double zf = 0;
    for (const auto& z : tr.plant.tf.zeros)
      if (z.f_hz < 400) zf = z.f_hz;
    tp["contact_stiffness"] = {{"zero_f_hz", zf}};
  } else if (name == "null_noise") {
    in.noise_amp = 0.3;
    in.noise_hz = 3000;
  } else if (name == "null_steps_2kHz") {
    in.steps_amp = 0.6;
    in.dwell_lo_s = 0.2;
    in.dwell_hi_s = 0.6;
  } else if (name == "null_miscalibrated") {
    in.ms_amp = 0.3;
    in.ms_lo_hz = 2;
    in.ms_hi_hz = 2000;
    nominal.gain *= 1.25;
    nominal.offset += 0.05;
  } else if (name == "null_100Hz") {
    in.steps_amp = 0.6;
    in.dwell_lo_s = 1.0;
    in.dwell_hi_s = 3.0;
    tr.plant.noise_bandwidth_hz = 20.0;
  }
  const std::vector<double> u = MakeInput(in, fs, n, seed);
  auto y = Generate(tr, u, seed);
  if (!y.ok()) return y.status().WithPrefix("suite case " + name);
  // Hysteresis truth: loop width over the recording's input range (the module's loop metrics on
  // a slow sine between the input's extremes).
  if (tr.hyst) {
    auto m = physics::HysteresisModel::Create(*tr.hyst);
    if (m.ok()) {
      const double lo = *std::min_element(u.begin(), u.end()), hi = *std::max_element(u.begin(), u.end());
      physics::Loop L = physics::RunSineLoop(*m, 0.5 * (hi - lo) * tr.hyst_scale_V, 1.0, 2000.0, 3, 0.5 * (hi + lo) * tr.hyst_scale_V);
      auto lm = physics::ComputeLoopMetrics(L.v, L.out);
      if (lm.ok()) tp["hysteresis"] = {{"loop_width_fraction", lm->relative_width}};
    }
  }
  if (tr.sens) {
    auto m = physics::NonlinearSensitivity::Create(*tr.sens);
    const double lo = *std::min_element(u.begin(), u.end()), hi = *std::max_element(u.begin(), u.end());
    if (m.ok()) tp["sensitivity_nonlinearity"] = {{"slope_ratio_max_over_min", m->Slope(hi) / m->Slope(lo)}};
  }
  c.truth_parameters = tp;
  recording::Recording& r = c.rec;
  r.sample_rate_hz = fs;
  r.input_name = "vz_V";
  r.output_name = "psd_V";
  r.experiment = "concealed-effect suite case " + name + " (seed " + std::to_string(o.seed) + "): " + c.concealment;
  r.u = u;
  r.y = *y;
  r.nominal = nominal;
  if (name == "null_miscalibrated")
    r.nominal_json = nominal.ToJson();
  else
    r.nominal_json = Json{{"profile", "thesis-rig"}};
  r.nominal_form = name == "null_miscalibrated" ? "modal" : "profile thesis-rig";
  return c;
}

namespace {

bool Within(double got, double want, double rel) { return std::isfinite(got) && std::fabs(got - want) <= rel * std::fabs(want); }

std::string Num(double x) {
  char b[32];
  std::snprintf(b, sizeof b, "%.4g", x);
  return b;
}

// Compare one effect's fitted parameters with the truth; appends what was compared.
// `wide`: two effects at once trade part of their signatures, so the tolerances widen (x1.5 on
// relative errors, factor ranges 0.4..2.5).
bool CheckParams(const std::string& eff, const Json& got, const Json& truth, std::string& what, bool wide) {
  const double W = wide ? 1.5 : 1.0;
  if (!truth.contains(eff)) {
    what += eff + ": (no parameter truth); ";
    return true;
  }
  const Json& t = truth.at(eff);
  auto g = [&](const char* k) { return got.contains(k) && got.at(k).is_number() ? got.at(k).get<double>() : NAN; };
  auto w = [&](const char* k) { return t.at(k).get<double>(); };
  bool ok = true;
  if (eff == "creep") {
    const double gf = g("creep_fraction"), tf = w("creep_fraction");
    // Slowest time constant carrying a tenth of the largest creep fraction or more.
    double slow = 0, fmax = 0;
    if (got.contains("time_constants_s") && got.contains("fractions")) {
      for (const auto& v : got["fractions"]) fmax = std::max(fmax, v.get<double>());
      for (size_t i = 0; i < got["fractions"].size(); ++i)
        if (got["fractions"][i].get<double>() >= 0.1 * fmax) slow = std::max(slow, got["time_constants_s"][i].get<double>());
    }
    ok = Within(gf, tf, 0.35 * W) && slow > 0.4 * w("slowest_time_constant_s") && slow < 2.5 * w("slowest_time_constant_s");
    what += "creep fraction " + Num(gf) + " (true " + Num(tf) + ", +-" + Num(35 * W) + " %), slowest time constant " + Num(slow) +
            " s (true " + Num(w("slowest_time_constant_s")) + " s, x0.4..2.5); ";
  } else if (eff == "drift") {
    ok = Within(g("rate_per_s"), w("rate_per_s"), 0.3 * W);
    what += "drift rate " + Num(g("rate_per_s")) + " V/s (true " + Num(w("rate_per_s")) + ", +-30 %); ";
  } else if (eff == "hysteresis") {
    const double gl = g("loop_width_fraction"), tl = w("loop_width_fraction");
    ok = gl > (wide ? 0.4 : 0.5) * tl && gl < (wide ? 2.5 : 2.0) * tl;
    what += "loop width " + Num(100 * gl) + " % of the range (true " + Num(100 * tl) + (wide ? " %, x0.4..2.5); " : " %, x0.5..2); ");
  } else if (eff == "sensitivity_nonlinearity") {
    const double hi = 1.0 + g("slope_change_at_max_input"), lo = 1.0 + g("slope_change_at_min_input");
    const double gr = hi / lo - 1.0, tr = w("slope_ratio_max_over_min") - 1.0;
    ok = Within(gr, tr, 0.3);
    what += "slope ratio max/min input - 1 = " + Num(gr) + " (true " + Num(tr) + ", +-30 %); ";
  } else if (eff == "unmodeled_mode") {
    ok = Within(g("f_hz"), w("f_hz"), 0.03);
    what += "mode " + Num(g("f_hz")) + " Hz (true " + Num(w("f_hz")) + " Hz, +-3 %); ";
  } else if (eff == "actuator_lag") {
    const bool is_delay = got.value("kind", "") == "delay";
    if (t.contains("delay_s")) {
      const double gd = is_delay ? g("delay_s") : g("time_constant_s");
      ok = Within(gd, w("delay_s"), 0.3);
      what += "delay " + Num(gd * 1e6) + " us (true " + Num(w("delay_s") * 1e6) + " us, +-30 %); ";
    } else {
      const double gt = is_delay ? g("delay_s") : g("time_constant_s");
      ok = Within(gt, w("time_constant_s"), 0.3);
      what += "lag time constant " + Num(gt * 1e6) + " us (true " + Num(w("time_constant_s") * 1e6) + " us, +-30 %); ";
    }
  } else if (eff == "contact_stiffness") {
    ok = Within(g("zero_f_hz"), w("zero_f_hz"), 0.05);
    what += "zero pair " + Num(g("zero_f_hz")) + " Hz (true " + Num(w("zero_f_hz")) + " Hz, +-5 %); ";
  }
  return ok;
}

}  // namespace

Result<SuiteResult> RunSuiteCase(const SuiteCase& c, const Options& opt, Report* out) {
  auto rep = Diagnose(c.rec, opt);
  if (!rep.ok()) return rep.status();
  SuiteResult s;
  s.name = c.name;
  s.truth = c.truth;
  s.samples = c.rec.size();
  s.sample_rate_hz = c.rec.sample_rate_hz;
  s.fit_nominal = rep->fit_nominal_percent;
  s.fit_best = rep->fit_best_percent;
  s.seconds = rep->seconds;
  for (const auto& f : rep->missing_physics)
    if (f.selected) s.named.push_back(f.effect);
  if (c.truth.empty()) {
    s.effects_ok = !rep->mismatch && rep->missing_physics.empty();
    s.params_ok = true;
    s.improved_ok = std::fabs(rep->fit_best_percent - rep->fit_nominal_percent) < 1e-9;
    s.param_check = "null: mismatch must be false and the list empty";
  } else {
    // The true effects must occupy the first |truth| places of the list, in any order.
    bool ok = rep->missing_physics.size() >= c.truth.size();
    for (size_t i = 0; ok && i < c.truth.size(); ++i)
      ok = std::find(c.truth.begin(), c.truth.end(), rep->missing_physics[i].effect) != c.truth.end();
    s.effects_ok = ok && rep->mismatch;
    s.params_ok = s.effects_ok;
    if (s.effects_ok)
      for (size_t i = 0; i < c.truth.size(); ++i)
        s.params_ok = CheckParams(rep->missing_physics[i].effect, rep->missing_physics[i].parameters, c.truth_parameters, s.param_check,
                                  c.truth.size() > 1) &&
                      s.params_ok;
    s.improved_ok = rep->fit_best_percent > rep->fit_nominal_percent;
  }
  if (out) *out = std::move(*rep);
  return s;
}

}  // namespace afm::doctor
