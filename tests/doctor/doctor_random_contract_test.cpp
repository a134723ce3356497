// The randomised suite's generator and scorer (issue 14 part 1, doctor/random_suite.hpp): a draw
// is a deterministic function of (class, seed, draw, options); the drawn values lie in the
// documented ranges; the recording is what the doctor reads (it survives a write and a read);
// the perfect model (the clean output) recovers the truth up to the noise; options out of range
// are refused with the field named; the scorer counts a perfect report as perfect.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <numeric>

#include "afm/doctor/random_suite.hpp"
#include "afm/signal/spectra.hpp"

namespace {

using afm::doctor::DrawRandomCase;
using afm::doctor::RandomCase;
using afm::doctor::RandomClassNames;
using afm::doctor::RandomSuiteOptions;

// The CI part of the length range (docs/doctor.md "Randomised suite"); the ranges of the effects
// are the issue's.
RandomSuiteOptions CiOptions() {
  RandomSuiteOptions o;
  o.min_samples = 10000;
  o.max_samples = 20000;
  return o;
}

double Std(const std::vector<double>& v, size_t a, size_t b) {
  const double m = std::accumulate(v.begin() + a, v.begin() + b, 0.0) / (b - a);
  double s = 0;
  for (size_t i = a; i < b; ++i) s += (v[i] - m) * (v[i] - m);
  return std::sqrt(s / (b - a));
}

TEST(DoctorRandomSuite, ThirteenClasses) {
  const auto c = RandomClassNames();
  ASSERT_EQ(c.size(), 13u);
  EXPECT_EQ(c.front(), "creep");
  EXPECT_EQ(c.back(), "null_pole");
}

TEST(DoctorRandomSuite, SameSeedSameRecordingOtherDrawOther) {
  const auto o = CiOptions();
  for (const auto& cls : RandomClassNames()) {
    auto a = DrawRandomCase(cls, 7, 3, o), b = DrawRandomCase(cls, 7, 3, o), c = DrawRandomCase(cls, 7, 4, o),
         d = DrawRandomCase(cls, 8, 3, o);
    ASSERT_TRUE(a.ok() && b.ok() && c.ok() && d.ok()) << cls << ": " << a.message() << c.message() << d.message();
    EXPECT_EQ(a->rec.u, b->rec.u) << cls;
    EXPECT_EQ(a->rec.y, b->rec.y) << cls;
    EXPECT_EQ(a->drawn.dump(), b->drawn.dump()) << cls;
    EXPECT_NE(a->rec.y, c->rec.y) << cls << ": draws 3 and 4 gave the same recording";
    EXPECT_NE(a->rec.y, d->rec.y) << cls << ": seeds 7 and 8 gave the same recording";
  }
}

// Every drawn quantity within its range, for five draws of every class.
TEST(DoctorRandomSuite, DrawnValuesWithinTheirRanges) {
  const auto o = CiOptions();
  for (const auto& cls : RandomClassNames())
    for (int k = 0; k < 5; ++k) {
      auto r = DrawRandomCase(cls, 11, k, o);
      ASSERT_TRUE(r.ok()) << cls << " draw " << k << ": " << r.message();
      const RandomCase& c = *r;
      const auto& d = c.drawn;
      const std::string at = cls + " draw " + std::to_string(k) + ": " + d.dump();
      const size_t n = c.rec.size();
      EXPECT_GE(n, 10000u) << at;
      EXPECT_LE(n, 20000u) << at;
      EXPECT_EQ(c.rec.y.size(), n);
      EXPECT_EQ(c.y_clean.size(), n);
      const double fs = c.rec.sample_rate_hz;
      EXPECT_GE(fs, o.sample_rate_hz.lo * (1 - 1e-12)) << at;
      EXPECT_LE(fs, o.sample_rate_hz.hi * (1 + 1e-12)) << at;
      EXPECT_FALSE(c.rec.input_name.empty());
      EXPECT_FALSE(c.rec.output_name.empty());
      if (!c.rec.time_name.empty()) {
        ASSERT_EQ(c.rec.t.size(), n);
        EXPECT_NEAR(c.rec.t[n - 1] - c.rec.t[0], (n - 1) / fs, 1e-9 * n / fs);
      }
      const double nf = d["noise"]["fraction_of_output_std"].get<double>();
      EXPECT_GE(nf, o.noise_fraction.lo) << at;
      EXPECT_LE(nf, o.noise_fraction.hi) << at;
      EXPECT_LE(std::fabs(c.rec.nominal.gain / d["true_gain"].get<double>() - 1.0), o.max_gain_error + 1e-12) << at;
      // Each true effect at least min_visibility noise RMS on the held-out part.
      ASSERT_EQ(c.visibility.size(), c.truth.size()) << at;
      for (double v : c.visibility) EXPECT_GE(v, o.min_visibility) << at;
      const auto& tp = c.truth_parameters;
      for (const auto& e : c.truth) EXPECT_TRUE(tp.contains(e)) << at;
      if (tp.contains("creep")) {
        const double a = tp["creep"]["creep_fraction"].get<double>(), tau = tp["creep"]["equivalent_time_constant_s"].get<double>();
        EXPECT_GE(a, o.creep_fraction.lo - 1e-12) << at;
        EXPECT_LE(a, o.creep_fraction.hi + 1e-12) << at;
        EXPECT_GE(tau, o.creep_time_constant_s.lo) << at;
        EXPECT_LE(tau, o.creep_time_constant_s.hi) << at;
        for (double p : d["creep"]["pole_hz"]) {
          EXPECT_GE(1.0 / (2 * M_PI * p), o.creep_time_constant_s.lo * (1 - 1e-12)) << at;
          EXPECT_LE(1.0 / (2 * M_PI * p), o.creep_time_constant_s.hi * (1 + 1e-12)) << at;
        }
      }
      if (tp.contains("unmodeled_mode")) {
        const double f = tp["unmodeled_mode"]["f_hz"].get<double>() / (0.5 * fs), z = tp["unmodeled_mode"]["zeta"].get<double>();
        const double s = d["unmodeled_mode"]["strength_of_dc_gain"].get<double>();
        EXPECT_GE(f, o.mode_frequency_nyquist.lo - 1e-12) << at;
        EXPECT_LE(f, o.mode_frequency_nyquist.hi + 1e-12) << at;
        EXPECT_GE(z, o.mode_zeta.lo * (1 - 1e-12)) << at;
        EXPECT_LE(z, o.mode_zeta.hi * (1 + 1e-12)) << at;
        EXPECT_GE(s, o.mode_strength.lo * (1 - 1e-12)) << at;
        EXPECT_LE(s, o.mode_strength.hi * (1 + 1e-12)) << at;
      }
      if (tp.contains("actuator_lag")) {
        const double ds = tp["actuator_lag"]["equivalent_delay_s"].get<double>() * fs;
        EXPECT_GE(ds, o.delay_samples.lo * (1 - 1e-9)) << at;
        EXPECT_LE(ds, o.delay_samples.hi * (1 + 1e-9)) << at;
      }
      if (tp.contains("drift")) {
        const double f = d["drift"]["fraction_of_range_per_s"].get<double>();
        EXPECT_GE(f, o.drift_rate.lo * (1 - 1e-12)) << at;
        EXPECT_LE(f, o.drift_rate.hi * (1 + 1e-12)) << at;
      }
      if (tp.contains("contact_stiffness")) {
        const double k = d["contact_stiffness"]["stiffness_ratio"].get<double>();
        EXPECT_GE(k, o.stiffness_ratio.lo * (1 - 1e-12)) << at;
        EXPECT_LE(k, o.stiffness_ratio.hi * (1 + 1e-12)) << at;
      }
      if (tp.contains("hysteresis")) {
        // The loop width is set by two secant steps on the hysteretic share: near its target
        // (within a quarter of it), unless the share hit its bound.
        const double w = tp["hysteresis"]["loop_width_fraction"].get<double>();
        const double target = d["hysteresis"]["target_loop_width_fraction"].get<double>();
        EXPECT_GE(target, o.loop_width.lo) << at;
        EXPECT_LE(target, o.loop_width.hi) << at;
        EXPECT_GT(w, 0.0) << at;
        if (d["hysteresis"]["hysteretic_share"].get<double>() < 0.79) {
          EXPECT_NEAR(w, target, 0.25 * target) << at;
        }
      }
      if (tp.contains("sensitivity_nonlinearity")) {
        const double hi = tp["sensitivity_nonlinearity"]["slope_change_at_max_input"].get<double>();
        const double lo = tp["sensitivity_nonlinearity"]["slope_change_at_min_input"].get<double>();
        EXPECT_LE(std::max(std::fabs(hi), std::fabs(lo)), o.sensitivity_change.hi + 1e-9) << at;
        EXPECT_GT(std::max(std::fabs(hi), std::fabs(lo)), 0.0) << at;
      }
      if (cls == "null_pole") {
        const double e = std::fabs(d["pole_error"]["relative_error"].get<double>());
        EXPECT_GE(e, o.pole_error.lo) << at;
        EXPECT_LE(e, o.pole_error.hi) << at;
      }
    }
}

// The perfect model is the clean output: the recording minus it is the drawn noise (zero mean,
// the drawn RMS), and its held-out fit is what that noise allows.
TEST(DoctorRandomSuite, PerfectModelRecoversTheTruthUpToTheNoise) {
  const auto o = CiOptions();
  for (const auto& cls : RandomClassNames()) {
    auto r = DrawRandomCase(cls, 5, 0, o);
    ASSERT_TRUE(r.ok()) << r.message();
    const size_t n = r->rec.size();
    std::vector<double> e(n);
    for (size_t i = 0; i < n; ++i) e[i] = r->rec.y[i] - r->y_clean[i];
    EXPECT_NEAR(Std(e, 0, n), r->noise_rms, 1e-9 * r->noise_rms) << cls;
    EXPECT_NEAR(std::accumulate(e.begin(), e.end(), 0.0) / n, 0.0, 1e-9 * r->noise_rms) << cls;
    const double nf = r->drawn["noise"]["fraction_of_output_std"].get<double>();
    EXPECT_NEAR(r->noise_rms, nf * Std(r->y_clean, 0, n), 1e-12 * r->noise_rms) << cls;
    // Held-out fit of the perfect model: 100 (1 - |e| / |y - mean|) on the last 30 %.
    const size_t v0 = static_cast<size_t>(0.7 * n);
    const double fit = afm::signal::FitPercent(r->rec.y.data() + v0, r->y_clean.data() + v0, n - v0);
    const double expect =
        100.0 * (1.0 - std::sqrt(std::inner_product(e.begin() + v0, e.end(), e.begin() + v0, 0.0) / (n - v0)) / Std(r->rec.y, v0, n));
    EXPECT_NEAR(fit, expect, 1e-9) << cls;
    EXPECT_GT(fit, 90.0) << cls << ": noise is at most 3 % of the output's spread";
  }
}

// The recording is the doctor's format: written as sidecar + CSV and read back, it is the same.
TEST(DoctorRandomSuite, RecordingSurvivesWriteAndRead) {
  auto r = DrawRandomCase("creep+hysteresis", 3, 1, CiOptions());
  ASSERT_TRUE(r.ok()) << r.message();
  const std::string dir = ::testing::TempDir() + "/random_rec";
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(afm::recording::WriteRecording(dir + "/rec.json", r->rec).ok());
  auto back = afm::recording::LoadRecording(dir + "/rec.json");
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->size(), r->rec.size());
  EXPECT_EQ(back->input_name, r->rec.input_name);
  EXPECT_EQ(back->output_name, r->rec.output_name);
  EXPECT_DOUBLE_EQ(back->sample_rate_hz, r->rec.sample_rate_hz);
  EXPECT_DOUBLE_EQ(back->nominal.gain, r->rec.nominal.gain);
  for (size_t i = 0; i < back->size(); i += 997) {
    EXPECT_NEAR(back->y[i], r->rec.y[i], 1e-9 * (1 + std::fabs(r->rec.y[i])));
    EXPECT_NEAR(back->u[i], r->rec.u[i], 1e-9 * (1 + std::fabs(r->rec.u[i])));
  }
}

TEST(DoctorRandomSuite, OptionsOutOfRangeNameTheField) {
  std::string err;
  RandomSuiteOptions o;
  EXPECT_TRUE(o.IsValid(&err)) << err;
  o.creep_fraction = {0.3, 0.03};
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.find("creep_fraction"), std::string::npos) << err;
  EXPECT_NE(err.find("(0, 0.6]"), std::string::npos) << err;
  o = RandomSuiteOptions{};
  o.min_samples = 10;
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.find("min_samples"), std::string::npos) << err;
  o = RandomSuiteOptions{};
  o.mode_frequency_nyquist = {0.1, 1.2};
  EXPECT_FALSE(o.IsValid(&err));
  EXPECT_NE(err.find("mode_frequency_nyquist"), std::string::npos) << err;
  auto r = DrawRandomCase("creep", 1, 0, o);
  EXPECT_FALSE(r.ok());
  EXPECT_NE(r.message().find("mode_frequency_nyquist"), std::string::npos) << r.message();
  auto u = DrawRandomCase("gravity", 1, 0, RandomSuiteOptions{});
  EXPECT_FALSE(u.ok());
  EXPECT_NE(u.message().find("gravity"), std::string::npos) << u.message();
}

// A report that names exactly the truth with the true parameters scores as perfect; one that
// names another effect does not; a clean report on a null is clean.
TEST(DoctorRandomSuite, ScorerCountsTruthAndFalseAlarms) {
  auto r = DrawRandomCase("creep+drift", 2, 0, CiOptions());
  ASSERT_TRUE(r.ok()) << r.message();
  afm::doctor::Report rep;
  rep.mismatch = true;
  rep.val_begin = static_cast<size_t>(0.7 * r->rec.size());
  rep.val_end = r->rec.size();
  const auto& tp = r->truth_parameters;
  afm::doctor::EffectFinding creep, drift;
  creep.effect = "creep";
  creep.selected = true;
  creep.parameters = {{"creep_fraction", tp["creep"]["creep_fraction"]},
                      {"fractions", {tp["creep"]["creep_fraction"].get<double>()}},
                      {"time_constants_s", {tp["creep"]["equivalent_time_constant_s"].get<double>()}}};
  drift.effect = "drift";
  drift.selected = true;
  drift.parameters = {{"rate_per_s", 1.05 * tp["drift"]["rate_per_s"].get<double>()}};
  rep.missing_physics = {drift, creep};
  rep.fit_best_percent = 97.0;
  auto s = afm::doctor::ScoreRandomCase(*r, rep);
  EXPECT_TRUE(s.effects_equal);
  EXPECT_EQ(s.comparable_params, 3);
  EXPECT_NEAR(s.max_param_error, 0.05, 1e-9);
  EXPECT_NEAR(s.gap_points, s.fit_perfect_percent - 97.0, 1e-12);
  rep.missing_physics[0].effect = "hysteresis";
  s = afm::doctor::ScoreRandomCase(*r, rep);
  EXPECT_FALSE(s.effects_equal);
  EXPECT_TRUE(std::isnan(s.max_param_error));

  auto nr = DrawRandomCase("null", 2, 0, CiOptions());
  ASSERT_TRUE(nr.ok()) << nr.message();
  afm::doctor::Report clean;
  EXPECT_TRUE(afm::doctor::ScoreRandomCase(*nr, clean).effects_equal);
  clean.mismatch = true;
  clean.missing_physics = {drift};
  EXPECT_FALSE(afm::doctor::ScoreRandomCase(*nr, clean).effects_equal);
}

}  // namespace
