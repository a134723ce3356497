// Loop analysis: margins of known cases against their analytic values, the 6 dB gain-margin I
// gain on thesis-rig (checked by analysis and by closed-loop simulation at the stability limit),
// the thesis 6.5 bisection on an FRF, and the FRF file round trip.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "afm/control/loop_analysis.hpp"
#include "afm/control/registry.hpp"
#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"
#include "thesis_rig.hpp"

using namespace afm;
using namespace afm::control;

namespace {

constexpr double kFs = 60000.0, kT = 1.0 / kFs;

ControllerLti IGain(double ki) {
  ControllerLti c = UnitIntegral(kT);
  c.C *= ki;
  c.D *= ki;
  return c;
}

// Pure gain plant G0 with one sample of computation delay and the backward-Euler I:
// L(z) = ki T G0 z/(z-1) z^-1 = k / (z - 1), k = ki T G0. Exactly:
//   phase crossing at Nyquist (z = -1): |L| = k/2, GM = 20 log10(2/k);
//   gain crossing |z - 1| = 2 sin(wT/2) = k, phase -(90 deg + wT/2): PM = 90 deg - wT/2.
TEST(LoopAnalysis, DiscreteIOnPureGainMatchesAnalytic) {
  signal::ModalTf g;
  g.gain = 0.3;
  const double ki = 4000.0, k = ki * kT * 0.3;
  LoopOptions o;
  o.computation_delay_samples = 1;
  auto r = AnalyzeLoop(IGain(ki), g, o);
  ASSERT_TRUE(r.ok()) << r.message();
  const double wc = 2.0 / kT * std::asin(k / 2.0);
  EXPECT_NEAR(r->margins.gain_margin_db, 20 * std::log10(2.0 / k), 1e-6);
  EXPECT_NEAR(r->margins.gm_freq_hz, kFs / 2, 1e-6);
  EXPECT_NEAR(r->margins.crossover_hz, wc / (2 * kPi), 1e-6 * wc);
  EXPECT_NEAR(r->margins.phase_margin_deg, 90.0 - wc * kT / 2 * 180 / kPi, 1e-6);
  EXPECT_TRUE(r->margins.stable);
  // At k = 2 (GM = 0 dB) the closed-loop pole z = 1 - k sits on the unit circle.
  auto edge = AnalyzeLoop(IGain(2.0 / (kT * 0.3) * 1.001), g, o);
  EXPECT_FALSE(edge->margins.stable);
}

// I on a first-order plant, L(s) = ki G0 / (s (1 + s/wp)), analysed without the computation delay
// and far below Nyquist: PM = 90 deg - atan(wc/wp) with ki G0 = wc sqrt(1 + (wc/wp)^2); the ZOH
// adds its half-sample lag wc T/2.
TEST(LoopAnalysis, IOnFirstOrderPlantMatchesAnalytic) {
  signal::ModalTf g;
  g.gain = 0.3;
  g.real_poles_hz = {100.0};
  const double wp = TwoPi(100.0), wc = TwoPi(150.0);
  const double ki = wc * std::sqrt(1 + (wc / wp) * (wc / wp)) / 0.3;
  LoopOptions o;
  o.computation_delay_samples = 0;
  auto r = AnalyzeLoop(IGain(ki), g, o);
  ASSERT_TRUE(r.ok());
  const double pm = 90.0 - std::atan(wc / wp) * 180 / kPi;
  // Backward Euler I: phase -90 + wT/2; ZOH: -wT/2: they cancel to first order.
  EXPECT_NEAR(r->margins.crossover_hz, 150.0, 0.5);
  EXPECT_NEAR(r->margins.phase_margin_deg, pm, 0.3);
  EXPECT_TRUE(r->margins.stable);
  // Su at low frequency tends to 1/DC gain; S = 1 - T everywhere.
  EXPECT_NEAR(r->margins.su_low_freq, 1 / 0.3, 1e-3);
  for (size_t i = 0; i < r->f_hz.size(); i += 97) EXPECT_LT(std::abs(r->S[i] + r->T[i] - 1.0), 1e-12);
}

TEST(LoopAnalysis, SixDbMarginIGainOnThesisRig) {
  const signal::ModalTf rig = ThesisRig();
  LoopOptions o;
  auto g = HighestIGainForMargin(rig, 6.0, o);
  ASSERT_TRUE(g.ok()) << g.message();
  std::printf(
      "thesis-rig: ki(6 dB) = %.1f 1/s, GM %.3f dB at %.1f Hz, crossover %.1f Hz, "
      "Su -3 dB %.1f Hz\n",
      g->gain, g->gm_db, g->gm_freq_hz, g->crossover_hz, g->su_bandwidth_hz);
  EXPECT_NEAR(g->gm_db, 6.0, 0.01);
  EXPECT_TRUE(g->stable);
  // The limiting crossing is the first bending resonance (380 Hz).
  EXPECT_NEAR(g->gm_freq_hz, 380.0, 10.0);
  // Twice the gain is the stability limit (6 dB): 0.97x stable, 1.03x unstable.
  auto below = AnalyzeLoop(IGain(2 * g->gain * 0.97), rig, o);
  auto above = AnalyzeLoop(IGain(2 * g->gain * 1.03), rig, o);
  EXPECT_TRUE(below->margins.stable);
  EXPECT_FALSE(above->margins.stable);
}

// The same limit seen in the time domain: the I-controller (the real-time implementation) closed
// on the exact ZOH thesis-rig model with one sample of computation delay.
// Envelope ratio max|e| over [0.25, 0.35] s / max|e| over [0.05, 0.15] s after a small set-point
// step (no saturation): < 1 decaying, > 1 growing.
double GrowthOfOscillation(double ki, const signal::ModalTf& rig) {
  auto c = ControllerRegistry::Create("i", {{"ki", ki}});
  signal::LtiStepper plant(signal::ZohDiscretize(rig.ToStateSpace().value(), kT, kT));
  double y = 0, early = 0, late = 0;
  const int n = static_cast<int>(0.35 * kFs);
  for (int k = 0; k < n; ++k) {
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = 0.01;
    y = plant.Advance((*c)->Update(m));
    const double t = k * kT, e = std::fabs(y - 0.01);
    if (t > 0.05 && t < 0.15) early = std::max(early, e);
    if (t > 0.25) late = std::max(late, e);
  }
  return late / early;
}

TEST(LoopAnalysis, SixDbGainIsHalfTheOscillationLimitInSimulation) {
  const signal::ModalTf rig = ThesisRig();
  auto g = HighestIGainForMargin(rig, 6.0);
  ASSERT_TRUE(g.ok());
  EXPECT_LT(GrowthOfOscillation(g->gain, rig), 0.1);             // decays
  EXPECT_LT(GrowthOfOscillation(2 * 0.97 * g->gain, rig), 1.0);  // still decays
  EXPECT_GT(GrowthOfOscillation(2 * 1.03 * g->gain, rig), 1.0);  // grows
}

TEST(LoopAnalysis, BisectionOnThesisRigFrf) {
  const signal::ModalTf rig = ThesisRig();
  const Frf frf = FrfFromModel(rig, LogSpace(1.0, 20000.0, 2000));
  auto b = TuneIGainBisection(frf, 380.0, 430.0, 0.3);
  ASSERT_TRUE(b.ok()) << b.message();
  std::printf("thesis 6.5 bisection on thesis-rig: ki = %.1f 1/s, w-3dB = %.1f Hz, %zu steps\n", b->ki, b->w3db_hz, b->steps.size());
  ASSERT_FALSE(b->passing.empty());
  ASSERT_FALSE(b->failing.empty());
  // The selected gain passes, the lowest failing gain is above it and within 1 %.
  const double kfail = *std::min_element(b->failing.begin(), b->failing.end());
  EXPECT_GT(kfail, b->ki);
  EXPECT_LT(kfail / b->ki, 1.01);
  // Passing gains meet the specification (checked independently).
  ControllerLti c = IGain(b->ki);
  auto r = AnalyzeLoopFrf(c, frf, LoopOptions{});
  ASSERT_TRUE(r.ok());
  double su_max = 0;
  for (size_t i = 0; i < r->f_hz.size(); ++i)
    if (r->f_hz[i] > 380.0) su_max = std::max(su_max, std::abs(r->Su[i]));
  EXPECT_LT(su_max, 0.4 / 0.3);
  EXPECT_LE(b->w3db_hz, 380.0);
  // The bisection's gain exceeds the 6 dB-margin gain here (the delta = 0.4 limit allows a
  // smaller margin) but keeps the loop stable.
  auto model = AnalyzeLoop(c, rig);
  EXPECT_TRUE(model->margins.stable);
  EXPECT_GT(model->margins.gain_margin_db, 1.0);
}

TEST(LoopAnalysis, FrfCsvRoundTrip) {
  const signal::ModalTf rig = ThesisRig();
  const Frf frf = FrfFromModel(rig, LogSpace(10.0, 5000.0, 50));
  const std::string path = ::testing::TempDir() + "/frf_roundtrip.csv";
  ASSERT_TRUE(WriteFrfCsv(path, frf).ok());
  auto back = ReadFrfCsv(path);
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->f_hz.size(), frf.f_hz.size());
  for (size_t i = 0; i < frf.h.size(); ++i) EXPECT_LT(std::abs(back->h[i] - frf.h[i]), 1e-9 * std::abs(frf.h[i]));
  std::remove(path.c_str());
  auto missing = ReadFrfCsv(path);
  EXPECT_FALSE(missing.ok());
}

TEST(LoopAnalysis, FrfPathAgreesWithModelPathBelowNyquist) {
  const signal::ModalTf rig = ThesisRig();
  const Frf frf = FrfFromModel(rig, LogSpace(0.5, 25000.0, 4000));
  auto a = AnalyzeLoop(IGain(700.0), rig);
  LoopOptions o;
  o.f_min_hz = 0.5;
  auto b = AnalyzeLoopFrf(IGain(700.0), frf, o);
  ASSERT_TRUE(a.ok() && b.ok());
  // The ZOH/delay factors vs the exact discretisation: margins agree closely (aliasing is small).
  EXPECT_NEAR(a->margins.gain_margin_db, b->margins.gain_margin_db, 0.05);
  EXPECT_NEAR(a->margins.crossover_hz, b->margins.crossover_hz, 0.05);
}

TEST(LoopAnalysis, OptionsAreValidated) {
  LoopOptions o;
  o.points = 3;
  auto r = AnalyzeLoop(IGain(1.0), ThesisRig(), o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("loop.points"), std::string::npos);
}

}  // namespace

// Thesis 6.5 step 5: at v_max the I loop's steady error on the steepest slope equals the margin
// to pull-off (simulated: discrete I loop, hard sample y = DC u + S h, S = DC / k_zp, the surface
// rising at v cot a_p); the lower bound is 4 R_p f (thesis: 4 x 20 nm x 115 Hz = 9.2 um/s).
TEST(ScanSpeedRange, UpperBoundPutsTheSteadyRampErrorAtThePullOffMargin) {
  const double margin = 0.44, a_p = 20.0 * M_PI / 180.0, ki = 1000.0, kzp = 1.3e-7, dc = 0.3;
  auto r = control::ScanSpeedRangeI(margin, a_p, ki, kzp, 20e-9, 115.0);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_NEAR(r->v_min_m_s, 9.2e-6, 1e-12);
  const double T = 1.0 / 60000.0;
  for (double dcg : {dc, 1.0}) {  // the DC gain does not enter the steady ramp error
    const double s_m_per_V = dcg / kzp;
    double u = 0, e = 0;
    for (int k = 0; k < 60000; ++k) {
      const double h = r->v_max_m_s / std::tan(a_p) * k * T;
      const double y = dcg * u + s_m_per_V * h;
      e = y;  // set-point 0
      u -= ki * T * e;
    }
    EXPECT_NEAR(e, margin, 1e-3 * margin) << "DC gain " << dcg;
  }
  EXPECT_FALSE(control::ScanSpeedRangeI(0, a_p, ki, kzp, 20e-9, 115).ok());
  EXPECT_FALSE(control::ScanSpeedRangeI(margin, 0, ki, kzp, 20e-9, 115).ok());
}
