// Creep (thesis 2.3.6, 4.9): the LTI model's fast/final ratio is the product of the pole/zero
// ratios, its stepper is the exact step response, creep is linear in amplitude and independent
// of the ramp rate, the double step follows the LTI model while the thesis's (time-explicit) log
// model predicts much less creep after the second step, and FitCreepLti recovers the thesis
// poles and zeros from a noiseless step.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "afm/core/rng.hpp"
#include "afm/physics/creep.hpp"

using namespace afm;
using namespace afm::physics;

TEST(LtiCreep, FastToFinalRatioIsProductOfPoleZeroRatios) {
  const LtiCreepParams p;  // thesis 3rd-order fit
  const double product = (3.98 / 4.48) * (79.57 / 84.79) * (1.59 / 1.71);
  EXPECT_NEAR(p.FastGain(), product, 1e-12);
  EXPECT_NEAR(p.FastGain(), 0.775, 0.01 * 0.775);  // thesis: about 0.775 (22.5 % creep)
  EXPECT_NEAR(p.StepResponse(0.0), product, 1e-12);
  EXPECT_NEAR(p.StepResponse(1e5), 1.0, 1e-12);
  auto c = LtiCreep::Create(p, 1.0 / 60000.0);
  ASSERT_TRUE(c.ok()) << c.message();
  const double y0 = c->Step(1.0);
  EXPECT_NEAR(y0, product, 1e-6 * product);  // first sample after the step: fast part only
}

TEST(LtiCreep, StepperIsTheExactStepResponse) {
  const LtiCreepParams p;
  const double dt = 1e-3;
  auto c = LtiCreep::Create(p, dt);
  ASSERT_TRUE(c.ok());
  double maxerr = 0;
  for (int k = 0; k <= 180000; ++k) {
    const double y = c->Step(100.0);
    if (k % 997 == 0) maxerr = std::max(maxerr, std::fabs(y - 100.0 * p.StepResponse(k * dt)));
  }
  EXPECT_LT(maxerr, 1e-8 * 100.0);
  // A settled creep block stays at its input.
  c->SetSteadyState(50.0);
  EXPECT_NEAR(c->Step(50.0), 50.0, 1e-9);
}

TEST(LtiCreep, LinearInAmplitudeAndIndependentOfRampRate) {
  const CreepReplayOptions o;
  auto r = ReplayThesisCreepExperiments(LtiCreepParams(), LogCreepParams(), o);
  ASSERT_TRUE(r.ok()) << r.message();
  std::cout << "fast/final " << r->fast_over_final << ", creep fraction at 180 s " << r->lti_creep_fraction_180s
            << "\nlinearity max rel diff (t > ramp + 1 s) " << r->linearity_max_rel_diff
            << "\nramp 200us vs 10ms: max rel diff after 0.11 s " << r->ramp_max_rel_diff_after << ", at 20 s " << r->ramp_rel_diff_end
            << "\n";
  // 260 nm vs 104 nm x 2.5 (Fig. 4-26), ramped at the same rate (so the 260 nm ramp lasts 1.2 s
  // longer), agree to 1 % of 260 nm from 1 s after the ramps on; the residue is that lag.
  EXPECT_LT(r->linearity_max_rel_diff, 0.01);
  // 200 us and 10 ms ramps (Fig. 4-27) converge: within 0.2 % of the amplitude 0.1 s after the
  // slow ramp, within 2e-5 after 20 s (a 4.9 ms lag times the creep rate left at 20 s).
  EXPECT_LT(r->ramp_max_rel_diff_after, 0.002);
  EXPECT_LT(r->ramp_rel_diff_end, 2e-5);
  // Creep is more than 20 % of the total (thesis 2.3.6).
  EXPECT_GT(r->lti_creep_fraction_180s, 0.20);
  // Steps of different amplitude scale exactly (linear block).
  auto c = LtiCreep::Create(LtiCreepParams(), 1e-3);
  ASSERT_TRUE(c.ok());
  LtiCreep big = *c, small = *c;
  double maxd = 0;
  for (int k = 0; k < 20000; ++k) maxd = std::max(maxd, std::fabs(big.Step(260.0) - 2.5 * small.Step(104.0)));
  EXPECT_LT(maxd, 1e-10);
}

TEST(Creep, DoubleStepFollowsLtiNotTheTimeExplicitLogModel) {
  auto r = ReplayThesisCreepExperiments(LtiCreepParams(), LogCreepParams());
  ASSERT_TRUE(r.ok()) << r.message();
  std::cout << "log fast gain " << r->log_fast_gain << ", log vs LTI step rms " << r->log_vs_lti_step_rms << "\ncreep of 170 nm at 19 s "
            << r->double_creep_at_t1_nm << " nm\ncreep after the 2nd step: LTI " << r->double_creep_after_lti_nm << " nm, log "
            << r->double_creep_after_log_nm << " nm, superposition " << r->double_creep_after_superposition_nm
            << " nm; max discrepancy log-LTI " << r->double_max_discrepancy_log_nm << " nm; state-matched 340 nm curve vs LTI "
            << r->state_matched_max_diff_nm << " nm\n";
  // Both models describe the single step alike (the thesis fitted both to the same data).
  EXPECT_LT(r->log_vs_lti_step_rms, 0.03);
  // The creep of the first 170 nm step by 19 s: the thesis reads 24 nm off Fig. 4-30.
  EXPECT_NEAR(r->double_creep_at_t1_nm, 24.0, 4.0);
  // After the second step the time-explicit log model creeps far less than the LTI model: its
  // creep has "slowed down" with time since t = 0 whatever the strain state.
  EXPECT_GT(r->double_creep_after_lti_nm, 1.5 * r->double_creep_after_log_nm);
  EXPECT_GT(r->double_max_discrepancy_log_nm, 10.0);
  // Superposed log step responses (a hereditary LTI operator) stay close to the LTI prediction.
  EXPECT_NEAR(r->double_creep_after_superposition_nm, r->double_creep_after_lti_nm, 0.35 * r->double_creep_after_lti_nm);
}

TEST(Creep, DoubleStepOfTheStepperIsTheSuperposition) {
  const LtiCreepParams p;
  auto c = LtiCreep::Create(p, 1e-3);
  ASSERT_TRUE(c.ok());
  double maxerr = 0;
  for (int k = 0; k < 60000; ++k) {
    const double t = k * 1e-3;
    const double y = c->Step(k < 19000 ? 170.0 : 340.0);
    const double exact = 170.0 * p.StepResponse(t) + 170.0 * (k >= 19000 ? p.StepResponse(t - 19.0) : 0.0);
    maxerr = std::max(maxerr, std::fabs(y - exact));
  }
  EXPECT_LT(maxerr, 1e-7);
}

TEST(LogCreep, StepFollowsTheThesisFormula) {
  LogCreepParams p;  // gamma 0.12, t0 0.18 s
  p.fast_gain = 0.8;
  auto c = LogCreep::Create(p, 1e-3);
  ASSERT_TRUE(c.ok());
  for (int k = 0; k < 100; ++k) EXPECT_EQ(c->Step(0.0), 0.0);  // origin = first non-zero input
  for (int k = 0; k <= 100000; ++k) {
    const double y = c->Step(10.0);
    const double t = k * 1e-3;
    const double z0 = 8.0;
    const double expect = t < p.t0_s ? z0 : z0 * (1.0 + 0.12 * std::log10(t / 0.18));
    if (k % 1000 == 0) {
      EXPECT_NEAR(y, expect, 1e-9) << "t=" << t;
    }
  }
  // Superposition of a single step is the same curve.
  LogCreepParams s = p;
  s.rule = LogCreepRule::kSuperposition;
  std::vector<double> u(5000, 10.0);
  const auto a = LogCreepResponse(p, u, 1e-3), b = LogCreepResponse(s, u, 1e-3);
  for (size_t k = 0; k < u.size(); k += 250) EXPECT_NEAR(a[k], b[k], 1e-9);
  // The stepper refuses the history-dependent rule.
  EXPECT_FALSE(LogCreep::Create(s, 1e-3).ok());
}

TEST(FitCreepLti, RecoversThesisPolesAndZerosFromNoiselessStep) {
  const LtiCreepParams truth;
  std::vector<double> t, z;
  for (int k = -20; k <= 3600; ++k) {  // 20 Hz for 3 min, 1 s of baseline before the step at 0
    const double tk = k * 0.05;
    t.push_back(tk);
    z.push_back(5.0 + 260.0 * truth.StepResponse(tk));
  }
  auto fit = FitCreepLti(t, z, 3);
  ASSERT_TRUE(fit.ok()) << fit.message();
  std::cout << "fit: " << fit->summary.BriefReport() << "\n";
  for (int i = 0; i < 3; ++i) {
    std::cout << "  pole " << fit->model.pole_hz[i] << " Hz, zero " << fit->model.zero_hz[i] << " Hz\n";
    EXPECT_NEAR(fit->model.pole_hz[i], truth.pole_hz[i], 1e-3 * truth.pole_hz[i]) << i;
    EXPECT_NEAR(fit->model.zero_hz[i], truth.zero_hz[i], 1e-3 * truth.zero_hz[i]) << i;
  }
  EXPECT_NEAR(fit->final_value, 260.0, 1e-4);
  EXPECT_NEAR(fit->initial_value, 5.0, 1e-9);
  EXPECT_LT(fit->rms_residual, 1e-5);
}

TEST(FitCreepLti, NoisyStepGivesTheCreepFraction) {
  // 0.5 nm RMS noise on a 260 nm step: a 3rd-order fit recovers the fast/final ratio to 1 %.
  const LtiCreepParams truth;
  Rng rng(7, "creep-fit");
  std::vector<double> t, z;
  for (int k = 0; k <= 3600; ++k) {
    t.push_back(k * 0.05);
    z.push_back(260.0 * truth.StepResponse(k * 0.05) + 0.5 * rng.Normal());
  }
  auto fit = FitCreepLti(t, z, 3);
  ASSERT_TRUE(fit.ok()) << fit.message();
  EXPECT_NEAR(fit->model.FastGain(), truth.FastGain(), 0.01 * truth.FastGain());
  EXPECT_NEAR(fit->final_value, 260.0, 1.0);
  EXPECT_LT(fit->rms_residual, 0.6);
}

TEST(CreepParams, ValidateAndJsonNameTheField) {
  LtiCreepParams p;
  p.zero_hz.pop_back();
  Status s = p.Validate();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("zero_hz"), std::string::npos) << s.message();
  p = LtiCreepParams();
  p.pole_hz[1] = -1.0;
  s = p.Validate();
  EXPECT_NE(s.message().find("pole_hz[1]"), std::string::npos) << s.message();
  p = LtiCreepParams();
  p.pole_hz[2] = p.pole_hz[0];
  EXPECT_NE(p.Validate().message().find("pole_hz[2]"), std::string::npos);

  auto j = LtiCreepParams::FromJson(Json{{"pole_hz", {1.0, 2.0}}, {"zero_hz", {1.5}}}, "creep");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("creep.zero_hz"), std::string::npos) << j.message();
  // The plants' spelling "poles_hz" / "zeros_hz" is the same field; an unknown key is refused.
  auto alias = LtiCreepParams::FromJson(Json{{"poles_hz", {1.0}}, {"zeros_hz", {1.5}}}, "creep");
  ASSERT_TRUE(alias.ok()) << alias.message();
  EXPECT_DOUBLE_EQ(alias->FastGain(), 1.0 / 1.5);
  auto u = LtiCreepParams::FromJson(Json{{"pole_frequencies", {1.0}}}, "creep");
  ASSERT_FALSE(u.ok());
  EXPECT_NE(u.message().find("creep.pole_frequencies"), std::string::npos) << u.message();
  auto range = LtiCreepParams::FromJson(Json{{"pole_hz", {2e6}}, {"zero_hz", {1.0}}}, "creep");
  ASSERT_FALSE(range.ok());
  EXPECT_NE(range.message().find("creep.pole_hz[0]"), std::string::npos) << range.message();
  auto ok = LtiCreepParams::FromJson(LtiCreepParams().ToJson(), "creep");
  ASSERT_TRUE(ok.ok());
  EXPECT_DOUBLE_EQ(ok->FastGain(), LtiCreepParams().FastGain());

  auto l = LogCreepParams::FromJson(Json{{"gamma", -0.1}}, "log");
  ASSERT_FALSE(l.ok());
  EXPECT_NE(l.message().find("log.gamma"), std::string::npos) << l.message();
  auto rule = LogCreepParams::FromJson(Json{{"rule", "restart"}}, "log");
  ASSERT_FALSE(rule.ok());
  EXPECT_NE(rule.message().find("log.rule"), std::string::npos) << rule.message();
  LogCreepParams lp;
  lp.t0_s = 0;
  EXPECT_NE(lp.Validate().message().find("t0_s"), std::string::npos);
}
