// Issue 14 part 2, "physics that sits inside the dynamics": the nonlinearity test ("no linear
// model explains this", nonlinearity.hpp) and the restoring-force candidates (cand_restoring.cpp)
// on generated benchmark data (benchmarks.hpp): the Bouc-Wen hysteretic benchmark (Noel &
// Schoukens 2016) with its own metric, the RMS error (m) of the simulated output on its test
// signals, and a Silverbox-like Duffing oscillator; the linear oscillator stays clean.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>

#include "afm/core/rng.hpp"
#include "afm/doctor/benchmarks.hpp"
#include "afm/doctor/doctor.hpp"
#include "afm/doctor/model.hpp"
#include "afm/doctor/suite.hpp"
#include "afm/signal/lti.hpp"
#include "afm/signal/spectra.hpp"

namespace {

using afm::doctor::MultisineOptions;
using afm::doctor::OscillatorParams;
using afm::doctor::OscillatorRecordingOptions;
using afm::recording::Recording;

// Output noise of the generated estimation data, m (about 1 % of the Bouc-Wen output RMS).
constexpr double kNoiseM = 5e-6;

Recording Estimation(const OscillatorParams& p, uint64_t seed, bool linear, double rms_N = 50.0, double noise_m = kNoiseM) {
  MultisineOptions mo;
  mo.seed = seed;
  mo.rms = rms_N;
  auto u = afm::doctor::Multisine(mo);
  EXPECT_TRUE(u.ok()) << u.message();
  OscillatorRecordingOptions ro;
  ro.noise_rms_m = noise_m;
  ro.seed = seed;
  ro.linear = linear;
  auto rec = afm::doctor::OscillatorRecording(p, *u, ro);
  EXPECT_TRUE(rec.ok()) << rec.message();
  return *rec;
}

const afm::Json* Finding(const afm::Json& rep, const std::string& effect) {
  for (const auto& f : rep["missing_physics"])
    if (f["effect"] == effect) return &f;
  return nullptr;
}

// The doctor's context of rec for the nonlinearity test alone (the last 30 % held out).
afm::doctor::FitContext ContextOf(const Recording& rec) {
  afm::doctor::FitContext c;
  c.u = &rec.u;
  c.y = &rec.y;
  c.dt = rec.dt();
  c.n = rec.size();
  c.duration_s = c.n * c.dt;
  c.fit1 = c.val0 = c.n * 7 / 10;
  c.val1 = c.n;
  c.nominal = rec.nominal;
  return c;
}

double RmsError(const std::vector<double>& y, const std::vector<double>& yhat, size_t from) {
  double s = 0;
  for (size_t i = from; i < y.size(); ++i) s += (y[i] - yhat[i]) * (y[i] - yhat[i]);
  return std::sqrt(s / (y.size() - from));
}

// Linear mode g w^2 / (s^2 + 2 zeta w s + w^2) + o, exact ZOH (the doctor's convention).
std::vector<double> LinearMode(const std::vector<double>& u, double fs, double f_hz, double zeta, double gain, double offset) {
  afm::signal::ModalTf tf;
  tf.gain = gain;
  tf.poles = {{f_hz, zeta}};
  auto b = afm::signal::LtiBatch::Create(tf, 1.0 / fs);
  std::vector<double> y(u.size());
  b->Run(u.data(), u.size(), y.data());
  for (double& v : y) v += offset;
  return y;
}

// The best linear fit of one mode to (u, y): grid then refinement over f and zeta, gain and
// offset by least squares (the linear baseline of the benchmark metric).
void BestLinearMode(const Recording& r, double* f_hz, double* zeta, double* gain, double* offset) {
  double best = 1e300;
  double f0 = r.nominal.poles[0].f_hz, z0 = r.nominal.poles[0].zeta;
  double lf = 0.4, lz = 3.0;
  for (int round = 0; round < 4; ++round) {
    const double fc = f0, zc = z0;
    for (int i = 0; i <= 20; ++i)
      for (int j = 0; j <= 12; ++j) {
        const double f = fc * std::exp(lf * (i / 10.0 - 1.0)), z = zc * std::exp(lz * (j / 6.0 - 1.0));
        const auto s = LinearMode(r.u, r.sample_rate_hz, f, z, 1.0, 0.0);
        double ss = 0, sy = 0, sm = 0, ym = 0;
        for (size_t k = 0; k < s.size(); ++k) {
          sm += s[k];
          ym += r.y[k];
        }
        sm /= s.size();
        ym /= s.size();
        for (size_t k = 0; k < s.size(); ++k) {
          ss += (s[k] - sm) * (s[k] - sm);
          sy += (s[k] - sm) * (r.y[k] - ym);
        }
        const double g = sy / ss, o = ym - g * sm;
        double e = 0;
        for (size_t k = 0; k < s.size(); ++k) e += std::pow(r.y[k] - g * s[k] - o, 2);
        if (e < best) {
          best = e;
          *f_hz = f;
          *zeta = z;
          *gain = g;
          *offset = o;
        }
      }
    f0 = *f_hz;
    z0 = *zeta;
    lf /= 5.0;
    lz /= 5.0;
  }
}

TEST(DoctorNonlinear, DetectorStaysSilentOnTheLinearOscillatorWithNoise) {
  for (uint64_t seed : {1u, 2u, 3u, 4u}) {
    const Recording rec = Estimation(afm::doctor::BoucWenBenchmark(), seed, /*linear=*/true);
    afm::doctor::Options o;
    o.keep_signals = false;
    auto r = afm::doctor::Diagnose(rec, o);
    ASSERT_TRUE(r.ok()) << r.message();
    const auto& T = r->located.nonlinearity;
    EXPECT_FALSE(T.detected) << "seed " << seed << ": " << T.summary;
    EXPECT_TRUE(T.narx_ran);
    EXPECT_TRUE(T.periodic);
    EXPECT_FALSE(r->mismatch) << "seed " << seed << ": " << r->summary;
  }
}

TEST(DoctorNonlinear, DetectorStaysSilentOnTheSuiteNullCases) {
  afm::doctor::SuiteOptions so;
  so.quick = true;
  for (const char* name : {"null_noise", "null_steps_2kHz", "null_miscalibrated", "null_100Hz", "weak_extra_mode"}) {
    auto c = afm::doctor::MakeSuiteCase(name, so);
    ASSERT_TRUE(c.ok()) << c.message();
    afm::doctor::Options o;
    o.keep_signals = false;
    auto r = afm::doctor::Diagnose(c->rec, o);
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_FALSE(r->located.nonlinearity.detected) << name << ": " << r->located.nonlinearity.summary;
  }
}

TEST(DoctorNonlinear, BoucWenBenchmarkIsDetectedNamedAndBeatsTheLinearModelOnTheTestSignals) {
  const OscillatorParams bw = afm::doctor::BoucWenBenchmark();
  const Recording est = Estimation(bw, 1, /*linear=*/false);
  afm::doctor::Options o;
  o.keep_signals = false;
  auto r = afm::doctor::Diagnose(est, o);
  ASSERT_TRUE(r.ok()) << r.message();
  const auto& T = r->located.nonlinearity;
  EXPECT_TRUE(T.detected) << T.summary;
  EXPECT_TRUE(T.narx_fires) << T.summary;
  EXPECT_TRUE(T.lines_fire) << T.summary;
  EXPECT_NE(r->located.summary.find("No linear model explains"), std::string::npos) << r->located.summary;
  const afm::Json rep = r->ToJson();
  // The test is in the report's "located" part: what fired, where and how strongly.
  const afm::Json& nl = rep["located"]["nonlinearity"];
  EXPECT_TRUE(nl["detected"].get<bool>());
  EXPECT_TRUE(nl["narx"]["fires"].get<bool>());
  EXPECT_GT(double(nl["narx"]["mse_reduction"]), 0.05);
  EXPECT_TRUE(nl["lines"]["fires"].get<bool>());
  EXPECT_GE(int(nl["lines"]["distortion_odd"]) + int(nl["lines"]["distortion_even"]), 10);
  EXPECT_EQ(nl["narx"]["band_hz"].size(), 2u);
  ASSERT_FALSE(rep["missing_physics"].empty()) << r->summary;
  EXPECT_EQ(rep["missing_physics"][0]["effect"], "restoring_hysteresis") << rep["missing_physics"].dump(1);
  const afm::Json* f = Finding(rep, "restoring_hysteresis");
  ASSERT_NE(f, nullptr);
  const afm::Json& P = (*f)["parameters"];
  const afm::Json& phys = P["if_input_is_force_N_and_output_displacement_m"];
  std::printf("fitted: %s\n", P.dump().c_str());
  std::printf("held-out fit: nominal %.3f %% -> best %.3f %%; %.2f s\n", r->fit_nominal_percent, r->fit_best_percent, r->seconds);
  // The benchmark's test signals (generated here, noise-free): a random-phase multisine of a new
  // seed, 5-150 Hz, RMS 50 N (two periods from rest, the second scored), and a linear swept sine
  // 5 -> 150 Hz, amplitude 50 sqrt(2) N, 2^15 samples (from rest, all scored).
  MultisineOptions mt;
  mt.seed = 1001;
  mt.periods = 2;
  auto ums = afm::doctor::Multisine(mt);
  ASSERT_TRUE(ums.ok());
  const auto usw = afm::doctor::SweptSine(750.0, 32768, 5.0, 150.0, 50.0 * std::sqrt(2.0));
  OscillatorRecordingOptions clean;
  auto tms = afm::doctor::OscillatorRecording(bw, *ums, clean);
  auto tsw = afm::doctor::OscillatorRecording(bw, usw, clean);
  ASSERT_TRUE(tms.ok() && tsw.ok());
  afm::physics::RestoringForceParams fp;
  fp.f_hz = P["f_hz"];
  fp.zeta = P["zeta"];
  fp.rho = P["rho"];
  fp.bg_per_u = P["bg_per_input_unit"];
  fp.bd_per_u = P["bd_per_input_unit"];
  const double g = P["gain_output_per_input"], off = P["offset_output_units"];
  auto sim = [&](const std::vector<double>& u) {
    std::vector<double> q(u.size());
    EXPECT_TRUE(afm::physics::SimulateRestoringForce(fp, u.data(), u.size(), 1.0 / 750.0, q.data()).ok());
    for (double& v : q) v = g * v + off;
    return q;
  };
  double lf = 0, lz = 0, lg = 0, lo = 0;
  BestLinearMode(est, &lf, &lz, &lg, &lo);
  const size_t from_ms = 8192;
  const double e_ms = RmsError(tms->y, sim(tms->u), from_ms), e_sw = RmsError(tsw->y, sim(tsw->u), 0);
  const double l_ms = RmsError(tms->y, LinearMode(tms->u, 750.0, lf, lz, lg, lo), from_ms);
  const double l_sw = RmsError(tsw->y, LinearMode(tsw->u, 750.0, lf, lz, lg, lo), 0);
  const double n_ms = RmsError(
      tms->y, LinearMode(tms->u, 750.0, est.nominal.poles[0].f_hz, est.nominal.poles[0].zeta, r->gain_estimated, r->offset_estimated),
      from_ms);
  const double n_sw = RmsError(
      tsw->y, LinearMode(tsw->u, 750.0, est.nominal.poles[0].f_hz, est.nominal.poles[0].zeta, r->gain_estimated, r->offset_estimated), 0);
  const std::vector<double> zero_ms(tms->y.size(), 0.0), zero_sw(tsw->y.size(), 0.0);
  std::printf("benchmark RMS error (m): multisine %.3e (best linear %.3e, nominal re-estimated %.3e; output RMS %.3e)\n", e_ms, l_ms, n_ms,
              RmsError(tms->y, zero_ms, from_ms));
  std::printf("benchmark RMS error (m): swept sine %.3e (best linear %.3e, nominal re-estimated %.3e; output RMS %.3e)\n", e_sw, l_sw, n_sw,
              RmsError(tsw->y, zero_sw, 0));
  std::printf("best linear mode: %.4f Hz, zeta %.5f, gain %.4e m/N\n", lf, lz, lg);
  // The hysteretic model must beat the best linear model by a wide margin on both test signals,
  // and its physical parameters must be the benchmark's (alpha and k within 15 %, m within 5 %).
  EXPECT_LT(e_ms, 0.25 * l_ms);
  EXPECT_LT(e_sw, 0.35 * l_sw);
  EXPECT_NEAR(double(phys["m_kg"]), 2.0, 0.1);
  EXPECT_NEAR(double(phys["alpha_N_per_m"]), 5e4, 7.5e3);
  EXPECT_NEAR(double(phys["k_N_per_m"]), 5e4, 7.5e3);
}

// Without a periodic input only the NARX test can speak: a swept sine drives the Bouc-Wen
// oscillator, and the nonlinear part is found where the sweep crosses the resonance.
TEST(DoctorNonlinear, NarxTestFindsTheBoucWenOscillatorUnderASweptSine) {
  const auto u = afm::doctor::SweptSine(750.0, 30000, 5.0, 150.0, 50.0 * std::sqrt(2.0));
  OscillatorRecordingOptions ro;
  ro.noise_rms_m = kNoiseM;
  auto rec = afm::doctor::OscillatorRecording(afm::doctor::BoucWenBenchmark(), u, ro);
  ASSERT_TRUE(rec.ok()) << rec.message();
  afm::doctor::FitContext c = ContextOf(*rec);
  const auto T = afm::doctor::DetectNonlinearity(c);
  EXPECT_FALSE(T.periodic);
  EXPECT_TRUE(T.narx_fires) << T.summary;
  EXPECT_TRUE(T.detected);
  // The same sweep through the linear oscillator: silent.
  ro.linear = true;
  auto lin = afm::doctor::OscillatorRecording(afm::doctor::BoucWenBenchmark(), u, ro);
  ASSERT_TRUE(lin.ok());
  c.u = &lin->u;
  c.y = &lin->y;
  const auto L = afm::doctor::DetectNonlinearity(c);
  EXPECT_FALSE(L.detected) << L.summary;
  std::printf("sweep: Bouc-Wen reduction %.3f z %.1f; linear reduction %.4f z %.2f\n", T.narx_reduction, T.narx_z, L.narx_reduction,
              L.narx_z);
}

// The Silverbox-like oscillator under a 2-200 Hz multisine of 15 N RMS at 1 kHz (4 periods of
// 8192 samples), 2 um RMS of output noise.
afm::Result<Recording> SilverboxRecording(bool odd_only, uint64_t seed) {
  MultisineOptions mo;
  mo.fs_hz = 1000.0;
  mo.f_lo_hz = 2.0;
  mo.f_hi_hz = 200.0;
  mo.rms = 15.0;
  mo.odd_only = odd_only;
  mo.seed = seed;
  auto u = afm::doctor::Multisine(mo);
  if (!u.ok()) return u.status();
  OscillatorRecordingOptions ro;
  ro.fs_hz = 1000.0;
  ro.noise_rms_m = 2e-6;
  return afm::doctor::OscillatorRecording(afm::doctor::SilverboxLike(), *u, ro);
}

// An odd multisine with detection lines through the Duffing oscillator: cubic stiffness is odd,
// so its distortion lies at the left-out odd lines, not at the even ones.
TEST(DoctorNonlinear, OddMultisineShowsTheDuffingDistortionAtOddLinesOnly) {
  auto rec = SilverboxRecording(/*odd_only=*/true, 9);
  ASSERT_TRUE(rec.ok()) << rec.message();
  afm::doctor::FitContext c = ContextOf(*rec);
  const auto T = afm::doctor::DetectNonlinearity(c);
  ASSERT_TRUE(T.periodic);
  EXPECT_TRUE(T.odd_excitation);
  EXPECT_TRUE(T.lines_fire) << T.summary;
  EXPECT_GE(T.distortion_odd, 10) << T.summary;
  EXPECT_LE(T.distortion_even, 2) << T.summary;
  EXPECT_NE(T.summary.find("odd (symmetric)"), std::string::npos) << T.summary;
  std::printf("odd multisine: %d odd, %d even distortion lines (%.2f expected from noise)\n", T.distortion_odd, T.distortion_even,
              T.expected_false_lines);
}

TEST(DoctorNonlinear, NonlinearityOptionsNameTheFieldAndRange) {
  afm::doctor::NonlinearityOptions o;
  EXPECT_TRUE(o.Validate().ok());
  o.min_z = 0.5;
  EXPECT_NE(o.Validate().message().find("min_z"), std::string::npos);
  o = {};
  o.line_alpha = 0.5;
  EXPECT_NE(o.Validate().message().find("line_alpha"), std::string::npos);
  afm::physics::RestoringForceParams p;
  p.rho = 1.5;
  const auto st = p.Validate();
  EXPECT_NE(st.message().find("rho"), std::string::npos) << st.message();
  EXPECT_NE(st.message().find("[0, 0.99]"), std::string::npos) << st.message();
}

// The restoring-force mode without its nonlinearity is the linear mode: the same samples as the
// exact ZOH of w^2 / (s^2 + 2 zeta w s + w^2) to RK4 accuracy.
TEST(DoctorNonlinear, LinearRestoringForceModeMatchesTheExactLinearMode) {
  afm::physics::RestoringForceParams p;
  p.f_hz = 35.0;
  p.zeta = 0.02;
  MultisineOptions mo;
  mo.periods = 1;
  auto u = afm::doctor::Multisine(mo);
  ASSERT_TRUE(u.ok());
  std::vector<double> q(u->size());
  ASSERT_TRUE(afm::physics::SimulateRestoringForce(p, u->data(), u->size(), 1.0 / 750.0, q.data()).ok());
  const auto y = LinearMode(*u, 750.0, 35.0, 0.02, 1.0, 0.0);
  const std::vector<double> zero(y.size(), 0.0);
  EXPECT_LT(RmsError(q, y, 0), 1e-3 * RmsError(y, zero, 0));
}

TEST(DoctorNonlinear, SilverboxLikeDuffingIsDetectedAndNamed) {
  const OscillatorParams d = afm::doctor::SilverboxLike();
  auto rec = SilverboxRecording(/*odd_only=*/false, 7);
  ASSERT_TRUE(rec.ok()) << rec.message();
  afm::doctor::Options o;
  o.keep_signals = false;
  auto r = afm::doctor::Diagnose(*rec, o);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_TRUE(r->located.nonlinearity.detected) << r->located.nonlinearity.summary;
  const afm::Json rep = r->ToJson();
  ASSERT_FALSE(rep["missing_physics"].empty()) << r->summary;
  EXPECT_EQ(rep["missing_physics"][0]["effect"], "cubic_stiffness") << rep["missing_physics"].dump(1);
  const afm::Json* f = Finding(rep, "cubic_stiffness");
  ASSERT_NE(f, nullptr);
  const double k3 = (*f)["parameters"]["if_input_is_force_N_and_output_displacement_m"]["k3_N_per_m3"];
  std::printf("Duffing: k3 %.4e N/m^3 (true %.4e); held-out fit %.3f %% -> %.3f %%; %.2f s\n", k3, d.k3_N_per_m3, r->fit_nominal_percent,
              r->fit_best_percent, r->seconds);
  EXPECT_NEAR(k3 / d.k3_N_per_m3, 1.0, 0.1);
}

}  // namespace

namespace {

// A restoring-force mode inside a longer chain (the mode, then a real pole and a second mode):
// without its nonlinearity, SimulateChain gives the exact ZOH chain to within the midpoint rule
// that hands the mode's output to the rest of the chain (model.hpp).
TEST(DoctorNonlinear, RestoringForceModeInsideALongerChainHasTheLinearLimit) {
  afm::doctor::ModelSpec spec;
  spec.nominal.gain = 1.0;
  spec.nominal.poles = {{40.0, 0.05}, {300.0, 0.1}};
  spec.nominal.real_poles_hz = {150.0};
  MultisineOptions mo;
  mo.fs_hz = 5000.0;
  mo.f_hi_hz = 200.0;
  mo.periods = 2;
  auto u = afm::doctor::Multisine(mo);
  ASSERT_TRUE(u.ok());
  std::vector<double> exact, with_mode;
  ASSERT_TRUE(afm::doctor::SimulateChain(spec, *u, 1.0 / mo.fs_hz, exact).ok());
  spec.restoring_pair = 0;
  spec.restoring.f_hz = 40.0;
  spec.restoring.zeta = 0.05;
  ASSERT_TRUE(afm::doctor::SimulateChain(spec, *u, 1.0 / mo.fs_hz, with_mode).ok());
  const std::vector<double> zero(exact.size(), 0.0);
  EXPECT_LT(RmsError(exact, with_mode, 0), 2e-3 * RmsError(exact, zero, 0));
  // An improper remainder is refused, not simulated.
  spec.nominal.poles = {{40.0, 0.05}};
  spec.nominal.real_poles_hz = {};
  spec.nominal.zeros = {{60.0, 0.05}};
  EXPECT_FALSE(afm::doctor::SimulateChain(spec, *u, 1.0 / mo.fs_hz, with_mode).ok());
}

}  // namespace

namespace {

// A Z recording (Vz in, PSD volts out, 380 Hz mode) whose raster moves X (5 Hz triangle, 5 um) and
// Y (a ramp over the record), with the tube's coupling into Z as input-equivalent volts:
// lin_x x/X + bow (x/X)^2 + bow (y/Y)^2; 1 mV of output noise.
Recording LateralRecording(double lin_x, double bow, uint64_t seed) {
  const double fs = 10e3;
  MultisineOptions mo;
  mo.fs_hz = fs;
  mo.period_samples = 20000;
  mo.periods = 3;
  mo.f_lo_hz = 1.0;
  mo.f_hi_hz = 200.0;
  mo.rms = 0.5;
  mo.seed = seed;
  auto u = afm::doctor::Multisine(mo);
  EXPECT_TRUE(u.ok());
  const size_t n = u->size();
  Recording rec;
  rec.sample_rate_hz = fs;
  rec.u = *u;
  rec.nominal.gain = 0.3;
  rec.nominal.poles = {{380.0, 0.05}};
  rec.extra_names = {"x_m", "y_m"};
  rec.extra.assign(2, std::vector<double>(n));
  std::vector<double> v(n);
  for (size_t i = 0; i < n; ++i) {
    const double t = i / fs, ph = std::fmod(5.0 * t, 1.0);
    const double xn = ph < 0.5 ? 4.0 * ph - 1.0 : 3.0 - 4.0 * ph, yn = 2.0 * i / (n - 1.0) - 1.0;
    rec.extra[0][i] = 5e-6 * xn;
    rec.extra[1][i] = 5e-6 * yn;
    v[i] = rec.u[i] + lin_x * xn + bow * (xn * xn + yn * yn);
  }
  afm::signal::ModalTf g = rec.nominal;
  auto b = afm::signal::LtiBatch::Create(g, 1.0 / fs);
  rec.y.resize(n);
  b->Run(v.data(), n, rec.y.data());
  afm::Rng rng(seed, "lateral.noise");
  for (double& y : rec.y) y += 1e-3 * rng.Normal();
  return rec;
}

TEST(DoctorNonlinear, LateralCouplingIntoZIsNamedWithItsTerms) {
  const Recording rec = LateralRecording(0.01, 0.02, 3);
  afm::doctor::Options o;
  o.keep_signals = false;
  auto r = afm::doctor::Diagnose(rec, o);
  ASSERT_TRUE(r.ok()) << r.message();
  const afm::Json rep = r->ToJson();
  ASSERT_FALSE(rep["missing_physics"].empty()) << r->summary;
  EXPECT_EQ(rep["missing_physics"][0]["effect"], "lateral_coupling") << rep["missing_physics"].dump(1);
  const afm::Json* f = Finding(rep, "lateral_coupling");
  ASSERT_NE(f, nullptr);
  std::printf("lateral: %s; held-out fit %.3f %% -> %.3f %%\n", (*f)["parameters"].dump().c_str(), r->fit_nominal_percent,
              r->fit_best_percent);
  std::map<std::string, double> w;
  for (const auto& t : (*f)["parameters"]["terms"]) w[t["term"]] = t["input_units_at_full_scale"];
  ASSERT_EQ(w.size(), 4u);  // linear and quadratic terms of both axes
  EXPECT_NEAR(w["x_m"], 0.01, 1.5e-3);
  EXPECT_NEAR(w["y_m"], 0.0, 1.5e-3);
  EXPECT_NEAR(w["x_m^2"], 0.02, 3e-3);
  EXPECT_NEAR(w["y_m^2"], 0.02, 3e-3);
}

TEST(DoctorNonlinear, LateralChannelsWithoutCouplingStayClean) {
  for (uint64_t seed : {1u, 2u}) {
    const Recording rec = LateralRecording(0.0, 0.0, seed);
    afm::doctor::Options o;
    o.keep_signals = false;
    auto r = afm::doctor::Diagnose(rec, o);
    ASSERT_TRUE(r.ok()) << r.message();
    EXPECT_FALSE(r->mismatch) << "seed " << seed << ": " << r->summary;
    bool tried = false;
    for (const auto& c : r->candidates) tried = tried || (c.effect == "lateral_coupling" && c.status.rfind("rejected", 0) == 0);
    EXPECT_TRUE(tried) << "the lateral candidate must have been fitted and rejected";
  }
}

}  // namespace
