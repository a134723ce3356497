// The randomised suite's generator (random_suite.hpp). Every quantity below is drawn from its own
// deterministic stream: Rng(seed, "random/<class>/<draw>/<attempt>").
#include "afm/doctor/random_suite.hpp"

#include <algorithm>
#include <cmath>
#include <functional>
#include <memory>
#include <numeric>
#include <optional>

#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "afm/physics/creep.hpp"
#include "afm/physics/hysteresis.hpp"
#include "afm/physics/incontact.hpp"
#include "afm/physics/sensitivity.hpp"
#include "plant_sim.hpp"

namespace afm::doctor {

namespace {

constexpr double kFitShare = 0.7;  // the doctor's default split: the last 30 % is held out

const std::vector<std::string>& Singles() {
  static const std::vector<std::string> v = {"creep",          "hysteresis",   "sensitivity_nonlinearity", "drift",
                                             "unmodeled_mode", "actuator_lag", "contact_stiffness"};
  return v;
}

// ---- Draws --------------------------------------------------------------------------------------
struct Draw {
  Rng rng;
  double U(double lo, double hi) { return lo + (hi - lo) * rng.Uniform(); }
  double U(const Range& r) { return U(r.lo, r.hi); }
  double LogU(double lo, double hi) { return lo * std::pow(hi / lo, rng.Uniform()); }
  double LogU(const Range& r) { return LogU(r.lo, r.hi); }
  int Int(int n) { return std::min(n - 1, static_cast<int>(n * rng.Uniform())); }  // [0, n)
  bool Coin(double p) { return rng.Uniform() < p; }
  double Sign() { return Coin(0.5) ? 1.0 : -1.0; }
};

// ---- Excitations (control volts) ----------------------------------------------------------------
enum class Exc { kSteps, kPrbs, kChirp, kSines, kNoise, kScan };
const char* ExcName(Exc e) {
  switch (e) {
    case Exc::kSteps:
      return "steps";
    case Exc::kPrbs:
      return "prbs";
    case Exc::kChirp:
      return "chirp";
    case Exc::kSines:
      return "sines";
    case Exc::kNoise:
      return "noise";
    case Exc::kScan:
      return "scan_lines";
  }
  return "?";
}

// One excitation: its kind, peak amplitude and time scale. Steps: dwell times in [t_lo, t_hi] s;
// PRBS: bit period t_lo s; chirp: logarithmic sweeps between f_lo and f_hi Hz, up and down
// `sweeps` times; sines: `stages` equal stages of one or two frequencies in [f_lo, f_hi] with
// amplitudes in [0.25, 1] x amp; noise: white (bandwidth_hz = 0) or band-limited Gaussian noise of
// RMS amp / 3; scan lines: trace and retrace at f_lo lines/s over a grating of `period` of the
// line with a tilt (contact mode: Vz follows the topography).
struct ExcSpec {
  Exc kind = Exc::kSteps;
  double amp = 0.5;
  double t_lo = 0, t_hi = 0, f_lo = 0, f_hi = 0, bandwidth_hz = 0, period = 0.2;
  int sweeps = 2, stages = 4;
  Json ToJson() const {
    Json j{{"kind", ExcName(kind)}, {"amplitude_V", amp}};
    switch (kind) {
      case Exc::kSteps:
        j["dwell_s"] = {t_lo, t_hi};
        break;
      case Exc::kPrbs:
        j["bit_period_s"] = t_lo;
        break;
      case Exc::kChirp:
        j["band_hz"] = {f_lo, f_hi};
        j["sweeps"] = sweeps;
        break;
      case Exc::kSines:
        j["band_hz"] = {f_lo, f_hi};
        j["stages"] = stages;
        break;
      case Exc::kNoise:
        j["bandwidth_hz"] = bandwidth_hz;
        break;  // 0: white
      case Exc::kScan:
        j["line_rate_hz"] = f_lo;
        j["grating_period_of_line"] = period;
        break;
    }
    return j;
  }
};

void AddExcitation(const ExcSpec& s, double fs, std::vector<double>& u, Draw& d) {
  const size_t n = u.size();
  const double dt = 1.0 / fs;
  switch (s.kind) {
    case Exc::kSteps: {
      double level = s.amp * d.U(-1, 1), next = d.U(s.t_lo, s.t_hi);
      for (size_t k = 0; k < n; ++k) {
        if (k * dt >= next) {
          level = s.amp * d.U(-1, 1);
          next += d.U(s.t_lo, s.t_hi);
        }
        u[k] += level;
      }
      break;
    }
    case Exc::kPrbs: {
      // Maximal-length 15-bit LFSR (x^15 + x^14 + 1), one bit per bit period, levels +-amp.
      uint32_t reg = 1 + static_cast<uint32_t>(d.rng.NextU64() % 32767u);
      double next = s.t_lo;
      double level = (reg & 1u) ? s.amp : -s.amp;
      for (size_t k = 0; k < n; ++k) {
        if (k * dt >= next) {
          const uint32_t bit = ((reg >> 14) ^ (reg >> 13)) & 1u;
          reg = ((reg << 1) | bit) & 0x7fffu;
          level = bit ? s.amp : -s.amp;
          next += s.t_lo;
        }
        u[k] += level;
      }
      break;
    }
    case Exc::kChirp: {
      // Instantaneous frequency f_lo (f_hi/f_lo)^tri(t), tri a triangle 0 -> 1 -> 0 repeated
      // `sweeps` times over the record (so that the held-out part sees the whole band).
      const double T = n * dt, L = std::log(s.f_hi / s.f_lo);
      double ph = d.U(0, 1);
      for (size_t k = 0; k < n; ++k) {
        const double x = std::fmod(k * dt / T * s.sweeps, 1.0);
        const double tri = x < 0.5 ? 2 * x : 2 - 2 * x;
        u[k] += s.amp * std::sin(TwoPi(1.0) * ph);
        ph += dt * s.f_lo * std::exp(L * tri);
      }
      break;
    }
    case Exc::kSines: {
      const bool two = d.Coin(0.5);
      const double f1 = d.LogU(s.f_lo, s.f_hi), f2 = two ? d.LogU(s.f_lo, s.f_hi) : f1;
      double ph = 0;
      for (int st = 0; st < s.stages; ++st) {
        const double a = s.amp * d.U(0.25, 1.0), f = (st % 2 == 0) ? f1 : f2;
        const size_t k0 = n * st / s.stages, k1 = n * (st + 1) / s.stages;
        for (size_t k = k0; k < k1; ++k) {
          u[k] += a * std::sin(TwoPi(1.0) * ph);
          ph += f * dt;
        }
      }
      break;
    }
    case Exc::kNoise: {
      std::vector<double> w(n);
      double x1 = 0, x2 = 0, x3 = 0, x4 = 0;
      const double al = s.bandwidth_hz > 0 ? std::exp(-TwoPi(s.bandwidth_hz) * dt) : 0.0;
      for (size_t k = 0; k < n; ++k) {
        x1 = al * x1 + (1 - al) * d.rng.Normal();
        x2 = al * x2 + (1 - al) * x1;
        x3 = al * x3 + (1 - al) * x2;
        x4 = al * x4 + (1 - al) * x3;
        w[k] = s.bandwidth_hz > 0 ? x4 : x1;
      }
      double ss = 0;
      for (double v : w) ss += v * v;
      const double g = ss > 0 ? s.amp / 3.0 / std::sqrt(ss / n) : 0.0;
      for (size_t k = 0; k < n; ++k) u[k] += g * w[k];
      break;
    }
    case Exc::kScan: {
      // x: triangle 0 -> 1 -> 0 per line pair; z(x) = h sq(x / period + phase) + tilt (x - 1/2)
      // + a line-to-line offset (the slow topography).
      const double h = s.amp * d.U(0.4, 0.8), tilt = s.amp * d.U(-0.4, 0.4), phase = d.U(0, 1);
      double line_off = 0;
      long last_line = -1;
      for (size_t k = 0; k < n; ++k) {
        const double lines = k * dt * s.f_lo;  // trace or retrace = one line
        const long line = static_cast<long>(lines);
        if (line != last_line) {
          line_off = 0.9 * line_off + 0.05 * s.amp * d.U(-1, 1);
          last_line = line;
        }
        const double fr = lines - line, x = (line % 2 == 0) ? fr : 1.0 - fr;
        const double g = std::fmod(x / s.period + phase, 1.0) < 0.5 ? 0.5 : -0.5;
        u[k] += h * g + tilt * (x - 0.5) + line_off;
      }
      break;
    }
  }
}

// Time-scale bounds an excitation must respect: frequencies within [f_min, f_max] Hz (f_max also
// bounds step dwell from below), and at least a few periods in the record.
struct Band {
  double f_min = 0, f_max = 0;
};

ExcSpec DrawExcitation(Exc kind, double amp, const Band& b, double fs, double T, Draw& d) {
  ExcSpec s;
  s.kind = kind;
  s.amp = amp;
  // Periodic excitations repeat at least 10 times in the record; steps and PRBS need not.
  const bool periodic = kind == Exc::kChirp || kind == Exc::kSines || kind == Exc::kScan;
  const double flo = periodic ? std::max(b.f_min, 10.0 / T) : b.f_min, fhi = std::max(flo * 1.5, std::min(b.f_max, 0.45 * fs));
  switch (kind) {
    case Exc::kSteps: {
      const double tlo = d.LogU(1.0 / fhi, std::max(1.0 / fhi, std::min(1.0 / flo, T / 6.0)));
      s.t_lo = tlo;
      s.t_hi = tlo * d.U(1.5, 4.0);
      break;
    }
    case Exc::kPrbs:
      s.t_lo = std::max(1.0 / fs, d.LogU(0.5 / fhi, std::max(0.5 / fhi, std::min(0.5 / flo, T / 40.0))));
      break;
    case Exc::kChirp:
      s.f_lo = d.LogU(flo, std::max(flo, std::min(fhi / 4, 30.0 / T)));
      s.f_hi = d.LogU(std::max(s.f_lo * 2, fhi / 3), fhi);
      s.sweeps = 2 + d.Int(3);
      break;
    case Exc::kSines:
      s.f_lo = d.LogU(flo, std::max(flo, fhi / 3));
      s.f_hi = d.LogU(s.f_lo * 1.5, std::max(s.f_lo * 1.5, fhi));
      s.stages = 3 + d.Int(4);
      break;
    case Exc::kNoise:
      s.bandwidth_hz = b.f_max >= 0.45 * fs && d.Coin(0.5) ? 0.0 : d.LogU(std::max(flo, fhi / 4), fhi);
      break;
    case Exc::kScan:
      s.f_lo = d.LogU(flo, std::max(flo, std::min(fhi / 10, 20.0)));  // lines/s
      s.period = d.U(0.1, 0.3);
      break;
  }
  return s;
}

// ---- The truth ----------------------------------------------------------------------------------
enum class HystLaw { kNone, kBoucWen, kPlay, kPreisach };

struct Truth {
  physics::ModalPlantParams plant;  // the generating modal plant (creep, tf, drift; no noise)
  signal::ModalTf base_tf;          // the plant's tf before the effects (what the nominal misstates)
  HystLaw law = HystLaw::kNone;
  physics::HysteresisParams hyst;  // Bouc-Wen or Preisach
  double hyst_scale_V = 100.0;     // electrode volts per input volt
  physics::PlayHysteresis play;    // the play-operator law
  double play_lambda = 0;          // hysteretic share of the play law
  std::optional<physics::SensitivityParams> sens;
  // The effects as applied to plant (each can be switched off for the visibility check).
  physics::LtiCreepParams creep = physics::LtiCreepParams::None();
  double drift_rate = 0;                                                // output units / s
  std::optional<std::pair<signal::ModalPair, signal::ModalPair>> mode;  // pole, zero
  double delay_s = 0, lag_hz = 0;
  std::optional<signal::ModalTf> contact_tf;  // the tf with the contact zeros (replaces base)
};

// The input-side map of `on` effects: hysteresis then sensitivity; the hysteresis output is
// rescaled to input units (unit mean slope over the input range u_lo..u_hi).
class InputMap {
 public:
  InputMap(const Truth& t, bool hyst, bool sens) : t_(t), hyst_(hyst && t.law != HystLaw::kNone), sens_(sens && t.sens) {}
  Status Init() {
    if (hyst_ && (t_.law == HystLaw::kBoucWen || t_.law == HystLaw::kPreisach)) {
      auto m = physics::HysteresisModel::Create(t_.hyst);
      if (!m.ok()) return m.status();
      model_ = std::move(*m);
    }
    if (sens_) {
      auto m = physics::NonlinearSensitivity::Create(*t_.sens);
      if (!m.ok()) return m.status();
      s_ = *m;
    }
    return Status::Ok();
  }
  // Hysteresis alone, no normalisation; pre-roll: the input rose from 0 to u[0] before.
  std::vector<double> Hyst(const std::vector<double>& u) {
    std::vector<double> v(u);
    if (!hyst_ || u.empty()) return v;
    if (t_.law == HystLaw::kPlay) {
      t_.play.AddTo(u.data(), u.size(), v.data());
      return v;
    }
    model_->Reset();
    for (int i = 1; i <= 200; ++i) model_->Step(u[0] * i / 200.0 * t_.hyst_scale_V);
    for (size_t k = 0; k < u.size(); ++k) v[k] = model_->Step(u[k] * t_.hyst_scale_V) / t_.hyst_scale_V;
    return v;
  }
  std::vector<double> Apply(const std::vector<double>& u, double norm) {
    std::vector<double> v = Hyst(u);
    if (hyst_)
      for (double& x : v) x *= norm;
    if (sens_)
      for (double& x : v) x = s_.EvaluateNormalized(x);
    return v;
  }

 private:
  const Truth& t_;
  bool hyst_, sens_;
  std::optional<physics::HysteresisModel> model_;
  physics::NonlinearSensitivity s_;
};

// A triangle between u_lo and u_hi, three cycles of m samples.
std::vector<double> Triangle(double u_lo, double u_hi, int m) {
  std::vector<double> u(3 * m);
  for (int i = 0; i < 3 * m; ++i) {
    const double ph = static_cast<double>(i % m) / m;
    u[i] = u_lo + (u_hi - u_lo) * (ph < 0.5 ? 2.0 * ph : 2.0 - 2.0 * ph);
  }
  return u;
}

// The hysteresis normalisation (input range / hysteresis output range on the steady cycle).
double HystNorm(InputMap& map, double u_lo, double u_hi) {
  const int m = 2000;
  const std::vector<double> v = map.Hyst(Triangle(u_lo, u_hi, m));
  const auto [mn, mx] = std::minmax_element(v.begin() + 2 * m, v.end());
  return *mx > *mn ? (u_hi - u_lo) / (*mx - *mn) : 1.0;
}

// Loop width of the map as the doctor measures its own (candidates.hpp LoopWidthFraction): the
// largest vertical opening between the descending and ascending branches of the third cycle of a
// triangle between u_lo and u_hi, relative to the output range on that cycle.
double LoopWidth(InputMap& map, double norm, double u_lo, double u_hi) {
  const int m = 2000;
  const std::vector<double> v = map.Apply(Triangle(u_lo, u_hi, m), norm);
  double mn = 1e300, mx = -1e300, gap = 0;
  for (int i = 2 * m; i < 3 * m; ++i) {
    mn = std::min(mn, v[i]);
    mx = std::max(mx, v[i]);
  }
  for (int k = 1; k < m / 2; ++k) gap = std::max(gap, std::fabs(v[3 * m - k] - v[2 * m + k]));
  return mx > mn ? gap / (mx - mn) : 0.0;
}

struct On {
  bool creep = true, hyst = true, sens = true, drift = true, mode = true, lag = true, contact = true;
};

// The clean output (no noise) with the chosen effects on.
Result<std::vector<double>> Clean(const Truth& t, const std::vector<double>& u, const On& on) {
  physics::ModalPlantParams p = t.plant;
  p.tf = on.contact && t.contact_tf ? *t.contact_tf : t.base_tf;
  if (on.creep) p.creep = t.creep;
  if (on.drift) p.drift.rate_V_per_s = t.drift_rate;
  if (on.mode && t.mode) {
    p.tf.poles.push_back(t.mode->first);
    p.tf.zeros.push_back(t.mode->second);
  }
  if (on.lag) {
    p.tf.delay_s += t.delay_s;
    if (t.lag_hz > 0) p.tf.real_poles_hz.push_back(t.lag_hz);
  }
  InputMap map(t, on.hyst, on.sens);
  AFM_RETURN_IF_ERROR(map.Init());
  const auto [lo, hi] = std::minmax_element(u.begin(), u.end());
  const double norm = on.hyst && t.law != HystLaw::kNone ? HystNorm(map, *lo, *hi) : 1.0;
  return suitegen::RunModalPlant(p, map.Apply(u, norm), 1);
}

double Std(const std::vector<double>& y, size_t a, size_t b) {
  const double m = std::accumulate(y.begin() + a, y.begin() + b, 0.0) / (b - a);
  double s = 0;
  for (size_t i = a; i < b; ++i) s += (y[i] - m) * (y[i] - m);
  return std::sqrt(s / (b - a));
}

// RMS on the held-out part of y - (a y0 + o), a and o by least squares on the fitting part.
double Signature(const std::vector<double>& y, const std::vector<double>& y0) {
  const size_t n = y.size(), nf = static_cast<size_t>(kFitShare * n);
  double s0 = 0, s00 = 0, sy = 0, s0y = 0;
  for (size_t i = 0; i < nf; ++i) {
    s0 += y0[i];
    s00 += y0[i] * y0[i];
    sy += y[i];
    s0y += y0[i] * y[i];
  }
  const double det = nf * s00 - s0 * s0;
  const double a = det != 0 ? (nf * s0y - s0 * sy) / det : 0.0, o = (sy - a * s0) / nf;
  double ss = 0;
  for (size_t i = nf; i < n; ++i) ss += (y[i] - a * y0[i] - o) * (y[i] - a * y0[i] - o);
  return std::sqrt(ss / (n - nf));
}

// Parallel form of the creep function C(s) = prod (1 + s/z_i) / (1 + s/p_i) =
// c_inf + sum r_i / (1 + s/p_i): the residues r_i (the doctor's fractions a_i).
std::vector<double> CreepResidues(const physics::LtiCreepParams& c) {
  std::vector<double> r(c.pole_hz.size());
  for (size_t i = 0; i < r.size(); ++i) {
    double num = 1, den = 1;
    for (size_t j = 0; j < r.size(); ++j) {
      num *= 1.0 - c.pole_hz[i] / c.zero_hz[j];
      if (j != i) den *= 1.0 - c.pole_hz[i] / c.pole_hz[j];
    }
    r[i] = num / den;
  }
  return r;
}

bool Has(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

std::vector<std::string> ClassEffects(const std::string& cls) {
  std::vector<std::string> e;
  if (cls == "null" || cls == "null_pole") return e;
  size_t a = 0;
  while (a <= cls.size()) {
    const size_t b = std::min(cls.find('+', a), cls.size());
    e.push_back(cls.substr(a, b - a));
    a = b + 1;
  }
  std::sort(e.begin(), e.end());
  return e;
}

// Excitations that make an effect observable, and their frequency band (Hz) given fs.
//  creep, hysteresis: slow steps, reversals at varying rates (below a tenth of the first mode and
//  a fiftieth of fs: quasi-static); sensitivity: several amplitudes; mode, lag, contact:
//  broadband up to and beyond the frequency where they act; drift, nulls: anything.
std::vector<Exc> Compatible(const std::string& eff) {
  if (eff == "creep") return {Exc::kSteps, Exc::kPrbs};
  if (eff == "hysteresis") return {Exc::kSines, Exc::kChirp, Exc::kScan, Exc::kSteps};
  if (eff == "sensitivity_nonlinearity") return {Exc::kSines, Exc::kChirp, Exc::kScan, Exc::kSteps, Exc::kNoise};
  if (eff == "unmodeled_mode" || eff == "actuator_lag" || eff == "contact_stiffness")
    return {Exc::kNoise, Exc::kChirp, Exc::kPrbs, Exc::kSteps};
  return {Exc::kSteps, Exc::kPrbs, Exc::kChirp, Exc::kSines, Exc::kNoise, Exc::kScan};
}

constexpr double kFirstModeHz = 380.0;  // thesis-rig's first bending mode

Band EffectBand(const std::string& eff, double fs, double T, const Truth& t, double creep_tau) {
  Band b{10.0 / T, 0.45 * fs};
  if (eff == "creep") {
    b.f_min = 0.3 / creep_tau;
    b.f_max = 2.0 / creep_tau;
  } else if (eff == "hysteresis") {
    b.f_max = std::min(0.02 * fs, 0.1 * kFirstModeHz);
  } else if (eff == "unmodeled_mode" && t.mode) {
    b.f_max = std::min(0.45 * fs, 2.0 * t.mode->first.f_hz);
    b.f_min = std::max(b.f_min, 0.05 * t.mode->first.f_hz);
  } else if (eff == "contact_stiffness") {
    b.f_max = std::min(0.45 * fs, 5.0 * kFirstModeHz);
    b.f_min = std::max(b.f_min, 5.0);
  }
  b.f_min = std::min(b.f_min, b.f_max / 1.5);
  return b;
}

struct Attempt {
  RandomCase c;
  bool visible = false;
};

// One attempt of a draw (the caller repeats invisible ones).
Result<Attempt> TryDraw(const std::string& cls, uint64_t seed, int draw, int attempt, const RandomSuiteOptions& o) {
  Draw d{Rng(seed, "random/" + cls + "/" + std::to_string(draw) + "/" + std::to_string(attempt))};
  const std::vector<std::string> eff = ClassEffects(cls);
  auto has = [&](const char* e) { return Has(eff, e); };
  Attempt at;
  RandomCase& c = at.c;
  c.cls = cls;
  c.seed = seed;
  c.draw = draw;
  c.truth = eff;
  Json& dr = c.drawn;

  // Length, sample rate and the record's duration T = n / fs, with each effect's time scale.
  const size_t n = static_cast<size_t>(std::llround(d.U(o.min_samples, o.max_samples)));
  double fs_lo = o.sample_rate_hz.lo, fs_hi = o.sample_rate_hz.hi;
  if (has("contact_stiffness")) fs_lo = std::max(fs_lo, 2000.0);           // Nyquist >= 2.6 x the bending mode
  if (has("hysteresis")) fs_hi = std::min(fs_hi, static_cast<double>(n));  // T >= 1 s: slow reversals
  if (fs_lo > fs_hi) return at;
  double T_lo = n / fs_hi, T_hi = n / fs_lo;
  double tau_slow = 0, tau_fast = 0, drift_frac = 0;
  if (has("creep")) {
    // Slowest time constant: the record lasts 3 to 30 of them (the doctor's creep search reaches
    // 3 T); the fast one (when two) 5-50 x shorter and >= 20 samples.
    const double lo = std::max(o.creep_time_constant_s.lo, T_lo / 30.0), hi = std::min(o.creep_time_constant_s.hi, T_hi / 3.0);
    if (!(lo <= hi)) return at;
    tau_slow = d.LogU(lo, hi);
    T_lo = std::max(T_lo, 3.0 * tau_slow);
    T_hi = std::min(T_hi, 30.0 * tau_slow);
  }
  if (has("drift")) {
    // The drift moves the output by 1-30 % of its range over the record.
    drift_frac = d.LogU(o.drift_rate);
    T_lo = std::max(T_lo, 0.01 / drift_frac);
    T_hi = std::min(T_hi, 0.3 / drift_frac);
  }
  if (!(T_lo <= T_hi)) return at;
  const double T = d.LogU(T_lo, T_hi), fs = n / T;
  dr["samples"] = n;
  dr["sample_rate_hz"] = fs;
  dr["duration_s"] = T;

  // The true plant: the thesis-rig modal plant with a drawn DC gain and output offset; contact is
  // never lost (pull-off far beyond the output range).
  Truth t;
  t.plant = suitegen::ThesisRig(fs, 0.0);
  t.plant.pulloff_V = 99.0;
  t.plant.creep = physics::LtiCreepParams::None();
  t.plant.drift = {};
  t.plant.tf.gain *= d.LogU(0.5, 2.0);
  t.plant.tf.offset = d.U(-0.2, 0.2);
  t.base_tf = t.plant.tf;
  signal::ModalTf nominal = t.base_tf;
  dr["true_gain"] = t.base_tf.gain;
  dr["true_offset"] = t.base_tf.offset;

  Json tp = Json::object();
  if (has("creep")) {
    const double a = d.U(o.creep_fraction);
    const bool two = d.Coin(0.4);
    tau_fast = tau_slow / d.LogU(5.0, 50.0);
    if (two && tau_fast >= std::max(o.creep_time_constant_s.lo, 20.0 / fs)) {
      const double w = d.U(0.3, 0.7), a1 = 1.0 - std::pow(1.0 - a, w), a2 = 1.0 - std::pow(1.0 - a, 1.0 - w);
      const double p1 = 1.0 / TwoPi(tau_slow), p2 = 1.0 / TwoPi(tau_fast);
      t.creep = {{p1, p2}, {p1 / (1.0 - a1), p2 / (1.0 - a2)}};
    } else {
      const double p = 1.0 / TwoPi(tau_slow);
      t.creep = {{p}, {p / (1.0 - a)}};
    }
    const std::vector<double> r = CreepResidues(t.creep);
    double sr = 0, srt = 0;
    for (size_t i = 0; i < r.size(); ++i) {
      sr += r[i];
      srt += r[i] / TwoPi(t.creep.pole_hz[i]);
    }
    tp["creep"] = {{"creep_fraction", sr}, {"equivalent_time_constant_s", srt / sr}};
    dr["creep"] = {{"pole_hz", t.creep.pole_hz}, {"zero_hz", t.creep.zero_hz}};
  }
  if (has("unmodeled_mode")) {
    const double f = d.U(o.mode_frequency_nyquist) * 0.5 * fs, z = d.LogU(o.mode_zeta), sm = d.LogU(o.mode_strength);
    t.mode = std::make_pair(signal::ModalPair{f, z}, signal::ModalPair{f / std::sqrt(1.0 - sm), z * std::sqrt(1.0 - sm)});
    tp["unmodeled_mode"] = {{"f_hz", f}, {"zeta", z}};
    dr["unmodeled_mode"] = {{"f_hz", f}, {"zeta", z}, {"strength_of_dc_gain", sm}};
  }
  if (has("actuator_lag")) {
    const double ds = d.U(o.delay_samples);
    if (d.Coin(0.3)) {
      t.lag_hz = fs / TwoPi(ds);  // first-order lag with time constant ds samples
      dr["actuator_lag"] = {{"kind", "first_order_lag"}, {"corner_hz", t.lag_hz}, {"time_constant_samples", ds}};
    } else {
      t.delay_s = ds / fs;
      dr["actuator_lag"] = {{"kind", "delay"}, {"delay_s", t.delay_s}, {"delay_samples", ds}};
    }
    tp["actuator_lag"] = {{"equivalent_delay_s", ds / fs}};
  }
  if (has("contact_stiffness")) {
    const double k = d.LogU(o.stiffness_ratio);
    const auto ip = physics::InContactParams::ThesisDefault();
    auto m = physics::ReduceInContact(ip, k), rigid = physics::ReduceInContact(ip, 1e6);
    if (!m.ok()) return m.status();
    if (!rigid.ok()) return rigid.status();
    signal::ModalTf tf = t.base_tf;
    // The bending mode's zero pair (the one nearest the lowest pole pair) takes the contact zeros.
    size_t iz = 0;
    for (size_t i = 1; i < tf.zeros.size(); ++i)
      if (std::fabs(std::log(tf.zeros[i].f_hz / kFirstModeHz)) < std::fabs(std::log(tf.zeros[iz].f_hz / kFirstModeHz))) iz = i;
    tf.zeros.erase(tf.zeros.begin() + iz);
    tf.gain *= m->dc_gain_V_per_V / rigid->dc_gain_V_per_V;
    if (m->zeros_complex) {
      tf.zeros.push_back(m->zero);
      tp["contact_stiffness"] = {{"zero_f_hz", m->zero.f_hz}};
    } else {
      for (const auto& zr : m->zero_roots) tf.real_zeros_hz.push_back(-zr.real() / TwoPi(1.0));
      tp["contact_stiffness"] = Json::object();  // real zeros: nothing comparable
    }
    t.contact_tf = tf;
    dr["contact_stiffness"] = {{"stiffness_ratio", k}, {"zeros_complex", m->zeros_complex}, {"tf", tf.ToJson()}};
  }
  if (cls == "null_pole") {
    // One pole pair of the truth a few % off the nominal's (a resolved pair below 0.45 fs when
    // there is one).
    std::vector<size_t> idx;
    for (size_t i = 0; i < t.base_tf.poles.size(); ++i)
      if (t.base_tf.poles[i].f_hz < 0.45 * fs) idx.push_back(i);
    if (idx.empty())
      for (size_t i = 0; i < t.base_tf.poles.size(); ++i) idx.push_back(i);
    const size_t ip = idx[d.Int(static_cast<int>(idx.size()))];
    const double e = d.Sign() * d.U(o.pole_error);
    t.base_tf.poles[ip].f_hz *= 1.0 + e;
    t.plant.tf = t.base_tf;
    dr["pole_error"] = {{"pole_hz_nominal", nominal.poles[ip].f_hz}, {"relative_error", e}};
  }

  // The excitation: for a pair, one excitation per effect, summed with split amplitudes.
  const double amp = d.U(0.2, 1.0), mean = d.U(-0.2, 0.2);
  std::vector<double> u(n, mean);
  Json ex = Json::array();
  const std::vector<std::string> drivers = eff.empty() ? std::vector<std::string>{"null"} : eff;
  const double split = drivers.size() > 1 ? d.U(0.4, 0.6) : 1.0;
  for (size_t i = 0; i < drivers.size(); ++i) {
    const auto comp = Compatible(drivers[i]);
    const Exc kind = comp[d.Int(static_cast<int>(comp.size()))];
    const ExcSpec s = DrawExcitation(kind, amp * (i == 0 ? split : 1.0 - split), EffectBand(drivers[i], fs, T, t, tau_slow), fs, T, d);
    AddExcitation(s, fs, u, d);
    ex.push_back(s.ToJson());
  }
  dr["excitation"] = ex;
  dr["input_mean_V"] = mean;
  const auto [ulo_it, uhi_it] = std::minmax_element(u.begin(), u.end());
  const double u_lo = *ulo_it, u_hi = *uhi_it;

  if (has("sensitivity_nonlinearity")) {
    // v (1 + k2 x + k3 x^2 + k5 x^4), x = v / max|u|: slope change 2 k2 +- (3 k3 + 5 k5) at the
    // extremes; the larger |change| is drawn, split between the odd and even parts.
    const double ch = d.U(o.sensitivity_change), odd = d.Sign() * ch * d.U(0.5, 1.0), even = d.Sign() * (ch - std::fabs(odd));
    const double q = d.U(0, 1);
    physics::SensitivityParams s;
    s.v_ref_V = std::max(std::fabs(u_lo), std::fabs(u_hi));
    s.k2 = even / 2.0;
    s.k3 = q * odd / 3.0;
    s.k5 = (1.0 - q) * odd / 5.0;
    t.sens = s;
    auto m = physics::NonlinearSensitivity::Create(s);
    if (!m.ok()) return m.status();
    tp["sensitivity_nonlinearity"] = {{"slope_change_at_max_input", m->Slope(u_hi) / m->Slope(0.0) - 1.0},
                                      {"slope_change_at_min_input", m->Slope(u_lo) / m->Slope(0.0) - 1.0}};
    dr["sensitivity_nonlinearity"] = {{"v_ref_V", s.v_ref_V}, {"k2", s.k2}, {"k3", s.k3}, {"k5", s.k5}};
  }
  if (has("hysteresis")) {
    // A law and its shape; then its hysteretic share lambda is set (secant steps) so that the
    // loop width over the input range meets the drawn target.
    const double target = d.U(o.loop_width);
    const int law = d.Int(3);
    double lambda_max = 1.0;
    if (law == 0) {
      t.law = HystLaw::kBoucWen;
      t.hyst.law = physics::HysteresisLaw::kBoucWen;
      t.hyst.drive = physics::HysteresisDrive::kInputDerivative;
      t.hyst_scale_V = 100.0;
      t.hyst.max_substep_V = 0.5;
      const double ampl_V = 0.5 * (u_hi - u_lo) * t.hyst_scale_V;
      t.hyst.bouc_wen.a = 1.0;
      t.hyst.bouc_wen.n = d.U(1.0, 2.0);
      const double sat = ampl_V * d.LogU(0.3, 2.0), g_over_b = d.U(-0.5, 1.0);
      const double bg = 1.0 / std::pow(sat, t.hyst.bouc_wen.n);  // beta + gamma, from |y| -> sat
      t.hyst.bouc_wen.beta = bg / (1.0 + g_over_b);
      t.hyst.bouc_wen.gamma = bg - t.hyst.bouc_wen.beta;
      lambda_max = 0.8;
      dr["hysteresis"] = {{"law", "bouc_wen"},
                          {"n", t.hyst.bouc_wen.n},
                          {"beta_per_V_n", t.hyst.bouc_wen.beta},
                          {"gamma_per_V_n", t.hyst.bouc_wen.gamma},
                          {"electrode_V_per_V", t.hyst_scale_V}};
    } else if (law == 1) {
      t.law = HystLaw::kPlay;
      const int m = 3 + d.Int(6);
      for (int i = 0; i < m; ++i) t.play.radii.push_back(0.5 * (u_hi - u_lo) * d.U(0.02, 0.6));
      std::sort(t.play.radii.begin(), t.play.radii.end());
      double sw = 0;
      for (int i = 0; i < m; ++i) {
        t.play.weights.push_back(d.U(0.1, 1.0));
        sw += t.play.weights.back();
      }
      for (double& w : t.play.weights) w /= sw;  // shares of lambda, set below
      t.play.initial_memory = d.U(-1, 1) * t.play.radii.back();
      lambda_max = 0.95;
      dr["hysteresis"] = {{"law", "prandtl_ishlinskii"}, {"radii_V", t.play.radii}, {"initial_memory_V", t.play.initial_memory}};
    } else {
      t.law = HystLaw::kPreisach;
      t.hyst = physics::HysteresisParams{};  // Preisach in the electrical path
      const double half = std::max(std::fabs(u_lo), std::fabs(u_hi));
      t.hyst_scale_V = d.U(100.0, 300.0) / std::max(half, 1e-3);
      t.hyst.preisach.range_V = std::max(300.0, 1.3 * half * t.hyst_scale_V);
      t.hyst.preisach.coercive_mean_V = d.U(20.0, 120.0);
      t.hyst.preisach.coercive_std_V = d.U(20.0, 80.0);
      t.hyst.preisach.bias_std_V = d.U(20.0, 80.0);
      dr["hysteresis"] = {{"law", "preisach"},
                          {"electrode_V_per_V", t.hyst_scale_V},
                          {"coercive_mean_V", t.hyst.preisach.coercive_mean_V},
                          {"coercive_std_V", t.hyst.preisach.coercive_std_V},
                          {"bias_std_V", t.hyst.preisach.bias_std_V}};
    }
    auto width = [&](double lambda) -> Result<double> {
      if (t.law == HystLaw::kPlay) {
        t.play.linear_weight = 1.0 - lambda;
        double sw = 0;
        for (double w : t.play.weights) sw += w;
        for (double& w : t.play.weights) w *= lambda / sw;
      } else {
        t.hyst.k_h = lambda;
      }
      InputMap map(t, true, true);
      AFM_RETURN_IF_ERROR(map.Init());
      return LoopWidth(map, HystNorm(map, u_lo, u_hi), u_lo, u_hi);
    };
    double l0 = 0.3;
    auto w0 = width(l0);
    if (!w0.ok()) return w0.status();
    double l1 = std::clamp(l0 * target / std::max(*w0, 1e-6), 0.005, lambda_max);
    auto w1 = width(l1);
    if (!w1.ok()) return w1.status();
    double l2 = l1;
    if (std::fabs(*w1 - *w0) > 1e-9) l2 = std::clamp(l1 + (target - *w1) * (l1 - l0) / (*w1 - *w0), 0.005, lambda_max);
    auto w2 = width(l2);
    if (!w2.ok()) return w2.status();
    dr["hysteresis"]["hysteretic_share"] = l2;
    dr["hysteresis"]["target_loop_width_fraction"] = target;
    tp["hysteresis"] = {{"loop_width_fraction", *w2}};
  }

  // Output, noise and the nominal's errors.
  auto y = Clean(t, u, On{});
  if (!y.ok()) return y.status().WithPrefix("random suite " + cls);
  if (has("drift")) {
    // Rate drawn as a fraction of the output range per second (of the drift-free output).
    On off;
    off.drift = false;
    auto y0 = Clean(t, u, off);
    if (!y0.ok()) return y0.status();
    const auto [a, b] = std::minmax_element(y0->begin(), y0->end());
    t.drift_rate = d.Sign() * drift_frac * (*b - *a);
    tp["drift"] = {{"rate_per_s", t.drift_rate}};
    dr["drift"] = {{"rate_per_s", t.drift_rate}, {"fraction_of_range_per_s", drift_frac}};
    y = Clean(t, u, On{});
    if (!y.ok()) return y.status();
  }
  const double sd = Std(*y, 0, n);
  const auto [ylo, yhi] = std::minmax_element(y->begin(), y->end());
  const double range = *yhi - *ylo;
  const double nf = d.LogU(o.noise_fraction);
  const bool white = d.Coin(0.5);
  const double nb = white ? 0.0 : d.LogU(0.05, 0.4) * fs;
  std::vector<double> w(n);
  {
    double x1 = 0, x2 = 0;
    const double al = white ? 0.0 : std::exp(-TwoPi(nb) / fs);
    for (size_t k = 0; k < n; ++k) {
      x1 = al * x1 + (1 - al) * d.rng.Normal();
      x2 = al * x2 + (1 - al) * x1;
      w[k] = white ? x1 : x2;
    }
    const double g = nf * sd / std::max(1e-300, Std(w, 0, n));
    const double m = std::accumulate(w.begin(), w.end(), 0.0) / n;
    for (double& v : w) v = g * (v - m);
  }
  c.noise_rms = nf * sd;
  dr["noise"] = {{"fraction_of_output_std", nf}, {"rms", c.noise_rms}, {"bandwidth_hz", nb}};
  nominal.gain = t.base_tf.gain * (1.0 + d.U(-o.max_gain_error, o.max_gain_error));
  nominal.offset = t.base_tf.offset + d.U(-o.max_offset_error, o.max_offset_error) * range;
  dr["nominal"] = nominal.ToJson();

  // Visibility of each true effect on the held-out part (switch it off, refit gain and offset).
  at.visible = true;
  for (const auto& e : eff) {
    On off;
    if (e == "creep") off.creep = false;
    if (e == "hysteresis") off.hyst = false;
    if (e == "sensitivity_nonlinearity") off.sens = false;
    if (e == "drift") off.drift = false;
    if (e == "unmodeled_mode") off.mode = false;
    if (e == "actuator_lag") off.lag = false;
    if (e == "contact_stiffness") off.contact = false;
    auto y0 = Clean(t, u, off);
    if (!y0.ok()) return y0.status();
    const double vis = Signature(*y, *y0) / c.noise_rms;
    c.visibility.push_back(vis);
    at.visible = at.visible && vis >= o.min_visibility;
  }
  dr["visibility"] = c.visibility;

  // The recording: random column names, a time column or none.
  static const char* kIn[] = {"vz_V", "u_V", "drive_V", "z_cmd_V", "ch0"};
  static const char* kOut[] = {"psd_V", "y_V", "deflection_V", "sensor_V", "ch1"};
  recording::Recording& r = c.rec;
  r.sample_rate_hz = fs;
  r.input_name = kIn[d.Int(5)];
  r.output_name = kOut[d.Int(5)];
  if (d.Coin(0.5)) {
    r.time_name = d.Coin(0.5) ? "t_s" : "time_s";
    r.t.resize(n);
    for (size_t k = 0; k < n; ++k) r.t[k] = k / fs;
  }
  r.experiment = "randomised suite, class " + cls + ", seed " + std::to_string(seed) + ", draw " + std::to_string(draw);
  r.u = std::move(u);
  r.y.resize(n);
  for (size_t k = 0; k < n; ++k) r.y[k] = (*y)[k] + w[k];
  c.y_clean = std::move(*y);
  r.nominal = nominal;
  r.nominal_json = nominal.ToJson();
  r.nominal_form = "modal";
  c.truth_parameters = tp;
  return at;
}

bool InRange(const Range& r, double lo, double hi, bool open_lo) {
  return std::isfinite(r.lo) && std::isfinite(r.hi) && r.lo <= r.hi && (open_lo ? r.lo > lo : r.lo >= lo) && r.hi <= hi;
}

}  // namespace

bool RandomSuiteOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* field, const char* range) {
    if (error) *error = std::string("random suite option ") + field + ": out of range " + range;
    return false;
  };
  if (!(min_samples >= 64 && max_samples <= 2e6 && min_samples <= max_samples))
    return fail("min_samples/max_samples", "[64, 2e6] with min <= max");
  if (!InRange(sample_rate_hz, 100.0, 1e7, false)) return fail("sample_rate_hz", "[100, 1e7] Hz, lo <= hi");
  if (!InRange(noise_fraction, 0.0, 0.5, false)) return fail("noise_fraction", "[0, 0.5], lo <= hi");
  if (!(max_gain_error >= 0 && max_gain_error <= 0.9)) return fail("max_gain_error", "[0, 0.9]");
  if (!(max_offset_error >= 0 && max_offset_error <= 1)) return fail("max_offset_error", "[0, 1]");
  if (!InRange(pole_error, 0.0, 0.5, false)) return fail("pole_error", "[0, 0.5], lo <= hi");
  if (!(min_visibility >= 0 && min_visibility <= 1000)) return fail("min_visibility", "[0, 1000]");
  if (!(max_redraws >= 1 && max_redraws <= 100000)) return fail("max_redraws", "[1, 100000]");
  if (!InRange(creep_fraction, 0.0, 0.6, true)) return fail("creep_fraction", "(0, 0.6], lo <= hi");
  if (!InRange(creep_time_constant_s, 0.0, 1e5, true)) return fail("creep_time_constant_s", "(0, 1e5] s, lo <= hi");
  if (!InRange(loop_width, 0.0, 0.5, true)) return fail("loop_width", "(0, 0.5], lo <= hi");
  if (!InRange(mode_frequency_nyquist, 0.0, 0.999, true)) return fail("mode_frequency_nyquist", "(0, 1), lo <= hi");
  if (!InRange(mode_zeta, 0.0, 1.0, true)) return fail("mode_zeta", "(0, 1], lo <= hi");
  if (!InRange(mode_strength, 0.0, 0.9, true)) return fail("mode_strength", "(0, 0.9], lo <= hi");
  if (!InRange(delay_samples, 0.0, 100.0, true)) return fail("delay_samples", "(0, 100], lo <= hi");
  if (!InRange(drift_rate, 0.0, 1.0, true)) return fail("drift_rate", "(0, 1] per s, lo <= hi");
  if (!InRange(stiffness_ratio, 0.1, 1000.0, false)) return fail("stiffness_ratio", "[0.1, 1000], lo <= hi");
  if (!InRange(sensitivity_change, 0.0, 0.9, true)) return fail("sensitivity_change", "(0, 0.9], lo <= hi");
  return true;
}

std::vector<std::string> RandomClassNames() {
  std::vector<std::string> v = Singles();
  for (const char* p : {"creep+hysteresis", "creep+drift", "actuator_lag+unmodeled_mode", "hysteresis+sensitivity_nonlinearity"})
    v.push_back(p);
  v.push_back("null");
  v.push_back("null_pole");
  return v;
}

Result<RandomCase> DrawRandomCase(const std::string& cls, uint64_t seed, int draw, const RandomSuiteOptions& o) {
  std::string err;
  if (!o.IsValid(&err)) return Status::InvalidArgument(err);
  const auto names = RandomClassNames();
  if (!Has(names, cls)) {
    std::string all;
    for (const auto& s : names) all += (all.empty() ? "" : ", ") + s;
    return Status::InvalidArgument("random suite: unknown class \"" + cls + "\" (classes: " + all + ")");
  }
  if (draw < 0) return Status::InvalidArgument("random suite: draw " + std::to_string(draw) + " out of range [0, 2^31)");
  for (int attempt = 0; attempt < o.max_redraws; ++attempt) {
    auto at = TryDraw(cls, seed, draw, attempt, o);
    if (!at.ok()) return at.status();
    if (!at->visible || at->c.rec.u.empty()) continue;
    at->c.redraws = attempt;
    return std::move(at->c);
  }
  return Status::NotFound("random suite: class " + cls + " draw " + std::to_string(draw) + ": no visible draw in " +
                          std::to_string(o.max_redraws) + " attempts (max_redraws)");
}

}  // namespace afm::doctor
