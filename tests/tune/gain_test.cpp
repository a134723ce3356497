// Thesis 6.5 steps 4-5 as the `gain` procedure computes them, and the thesis's own tuning example
// (THESIS_NOTES 10, item 6).
#include <gtest/gtest.h>

#include <cmath>

#include "../control/thesis_rig.hpp"
#include "afm/tune/gain.hpp"

using namespace afm;

namespace {
constexpr double kPi = 3.14159265358979323846;

tune::GainInputs ThesisRigInputs() {
  tune::GainInputs in;
  in.frf = control::FrfFromModel(ThesisRig(), control::LogSpace(1.0, 20000.0, 3000));
  in.dc_gain_V_per_V = 0.3;
  in.f_r1_hz = 380;
  in.f_z1_hz = 430;
  in.pull_off_V = -0.42;
  in.noise_pp_V = 0.005;
  in.k_zp_m_per_V = 131e-9;
  return in;
}

// max |Su| DCgain above w0 for C = ki/s on the inputs' FRF.
double SuAboveW0(const tune::GainInputs& in, double ki) {
  control::ControllerLti c = control::UnitIntegral(1.0 / 60000.0);
  c.C *= ki;
  c.D *= ki;
  auto r = control::AnalyzeLoopFrf(c, in.frf);
  EXPECT_TRUE(r.ok());
  double m = 0;
  for (size_t i = 0; i < r->f_hz.size(); ++i)
    if (r->f_hz[i] > std::min(in.f_r1_hz, in.f_z1_hz)) m = std::max(m, std::abs(r->Su[i]) * in.dc_gain_V_per_V);
  return m;
}
}  // namespace

// The selected gain meets |Su| < delta / DCgain above w0, and 10 % more does not.
TEST(SelectIGain, ChosenGainMeetsTheBoundAndTenPercentMoreDoesNot) {
  const auto in = ThesisRigInputs();
  auto s = tune::SelectIGain(in);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_LT(SuAboveW0(in, s->ki_per_s), 0.4);
  EXPECT_GE(SuAboveW0(in, 1.1 * s->ki_per_s), 0.4);
  EXPECT_LE(s->w3db_hz, in.f_r1_hz);
}

// Set-point 3 noise p-p above pull-off; speeds from 6.25 / 6.26 with that margin.
TEST(SelectIGain, SetpointAndSpeedRange) {
  auto in = ThesisRigInputs();
  auto s = tune::SelectIGain(in);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_NEAR(s->setpoint_V, -0.42 + 3 * 0.005, 1e-12);
  EXPECT_NEAR(s->margin_V, 0.015, 1e-12);
  EXPECT_NEAR(s->v_max_m_s, 0.015 * std::tan(20 * kPi / 180) * s->ki_per_s * 131e-9, 1e-12);
  EXPECT_NEAR(s->v_min_m_s, 4 * 20e-9 * s->w3db_hz, 1e-12);
  in.setpoint_V = 0.0;
  auto z = tune::SelectIGain(in);
  ASSERT_TRUE(z.ok());
  EXPECT_NEAR(z->margin_V, 0.42, 1e-12);
  EXPECT_NEAR(z->ki_per_s, s->ki_per_s, 1e-9);  // the gain does not depend on the set-point
}

TEST(SelectIGain, RefusesAbsurdInputsNamingTheField) {
  auto in = ThesisRigInputs();
  in.dc_gain_V_per_V = -1;
  EXPECT_NE(tune::SelectIGain(in).message().find("dc_gain_V_per_V"), std::string::npos);
  in = ThesisRigInputs();
  in.pull_off_V = 0.5;
  EXPECT_NE(tune::SelectIGain(in).message().find("pull_off_V"), std::string::npos);
  in = ThesisRigInputs();
  in.setpoint_V = -1.0;  // below pull-off
  EXPECT_NE(tune::SelectIGain(in).message().find("setpoint_V"), std::string::npos);
  in = ThesisRigInputs();
  for (double g : {-1.0, 21.0, std::nan("")}) {
    in.min_gain_margin_db = g;
    EXPECT_NE(tune::SelectIGain(in).message().find("min_gain_margin_db"), std::string::npos) << g;
  }
  in = ThesisRigInputs();
  in.frf.f_hz.resize(3);
  EXPECT_EQ(tune::SelectIGain(in).status().code(), StatusCode::kInvalidArgument);
}

// The minimum gain margin: with 6 dB asked the chosen gain keeps 6 dB on the plant and is lower
// than with the default 2 dB, which thesis-rig's |Su| bound does not reach (the same gain as 0 dB).
TEST(SelectIGain, MinimumGainMarginHoldsOnThePlant) {
  auto in = ThesisRigInputs();
  in.min_gain_margin_db = 0;
  auto s0 = tune::SelectIGain(in);
  in.min_gain_margin_db = 2;
  auto s2 = tune::SelectIGain(in);
  in.min_gain_margin_db = 6;
  auto s6 = tune::SelectIGain(in);
  ASSERT_TRUE(s0.ok() && s2.ok() && s6.ok());
  EXPECT_DOUBLE_EQ(s2->ki_per_s, s0->ki_per_s);
  EXPECT_LT(s6->ki_per_s, s2->ki_per_s);
  control::ControllerLti c = control::UnitIntegral(1.0 / 60000.0);
  c.C *= s6->ki_per_s;
  c.D *= s6->ki_per_s;
  auto r = control::AnalyzeLoopFrf(c, in.frf);
  ASSERT_TRUE(r.ok());
  EXPECT_GE(r->margins.gain_margin_db, 6.0 - 1e-6);
  EXPECT_LT(r->margins.gain_margin_db, 6.5);  // the bisection's tolerance: close to the bound
}

// The first pair on thesis-rig's FRF: 380 Hz resonance, 430 Hz zero; a flat FRF has none.
TEST(FindFirstModes, ThesisRigPairAndNoneOnAFlatResponse) {
  const auto in = ThesisRigInputs();
  auto m = tune::FindFirstModes(in.frf);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_NEAR(m->f_r1_hz, 380, 0.01 * 380);
  EXPECT_NEAR(m->f_z1_hz, 430, 0.01 * 430);
  control::Frf flat = in.frf;
  for (auto& h : flat.h) h = 0.3;
  auto none = tune::FindFirstModes(flat);
  EXPECT_EQ(none.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(none.message().find("resonance not found"), std::string::npos);
}

// A well-damped first pair (zeta 0.1 at 380 Hz / 430 Hz, the damping the thesis's tuning example
// implies): its peak and notch lie about 6 % outside the natural frequencies, which FitFirstModes
// recovers within 0.5 % by the pole-zero fit, keeping the picks; an FRF without coherence keeps
// the picks unfitted.
TEST(FitFirstModes, FitRecoversTheNaturalFrequenciesOfADampedPair) {
  signal::ModalTf g = ThesisRig();
  g.poles[0].zeta = 0.1;
  g.zeros[0].zeta = 0.1;
  const control::Frf frf = control::FrfFromModel(g, control::LogSpace(1.0, 20000.0, 3000));
  auto picks = tune::FindFirstModes(frf);
  ASSERT_TRUE(picks.ok()) << picks.message();
  EXPECT_LT(picks->f_r1_hz, 0.97 * 380);  // the peak of |G| sits below the pole
  EXPECT_GT(picks->f_z1_hz, 1.03 * 430);  // the notch above the zero
  const std::vector<double> coherence(frf.f_hz.size(), 1.0);
  auto m = tune::FitFirstModes(frf, coherence, 0.3);
  ASSERT_TRUE(m.ok()) << m.message();
  EXPECT_TRUE(m->fitted);
  EXPECT_NEAR(m->f_r1_hz, 380, 0.005 * 380);
  EXPECT_NEAR(m->f_z1_hz, 430, 0.005 * 430);
  EXPECT_NEAR(m->zeta_r1, 0.1, 0.01);
  EXPECT_NEAR(m->fit_dc_gain_V_per_V, 0.3, 0.003);
  EXPECT_DOUBLE_EQ(m->peak_hz, picks->f_r1_hz);
  EXPECT_DOUBLE_EQ(m->notch_hz, picks->f_z1_hz);
  auto unfitted = tune::FitFirstModes(frf, {}, 0.3);
  ASSERT_TRUE(unfitted.ok());
  EXPECT_FALSE(unfitted->fitted);
  EXPECT_DOUBLE_EQ(unfitted->f_r1_hz, picks->f_r1_hz);
}

// The thesis's example: with its inputs and the damping fixed by its w_-3dB (115 Hz), the
// bisection reproduces the bandwidth; the printed ki = 4600 is not what the bisection gives on
// any plant of the family together with 115 Hz, because for an I loop the Su bandwidth follows
// ki DCgain / 2 pi (within 25 % here for every resonance and damping tried).
TEST(TuningExample, BandwidthFollowsKiTimesDcGain) {
  auto ex = tune::ThesisTuningExample();
  ASSERT_TRUE(ex.ok()) << ex.message();
  EXPECT_NEAR(ex->selection.w3db_hz, 115, 0.05 * 115);
  // The reading that makes the printed numbers consistent: the thesis's ki is twice the loop's
  // integral gain (gain.hpp); in that convention the bisection's gain is the thesis's 4600 1/s.
  EXPECT_NEAR(ex->ki_thesis_convention, 4600, 0.15 * 4600);
  EXPECT_NEAR(ex->selection.v_min_m_s * 1e6, 9.2, 0.2 * 9.2);
  // The upper speed: (6.25) as printed, with the thesis's ki and k_zp 131 nm/V, is the thesis's
  // 307 um/s; the loop's own ramp-error bound is DCgain ki / ki_thesis = 0.15 of it.
  EXPECT_NEAR(ex->v_max_printed_6_25_m_s * 1e6, 307, 0.2 * 307);
  EXPECT_NEAR(ex->selection.v_max_m_s / ex->v_max_printed_6_25_m_s, 0.3 / 2, 1e-9);
  ASSERT_EQ(ex->family.size(), 20u);
  for (const auto& p : ex->family) {
    const double flat = p.ki_per_s * 0.3 / (2 * kPi);
    EXPECT_NEAR(p.w3db_hz / flat, 1.0, 0.25) << p.f_r1_hz << " Hz, zeta " << p.zeta;
  }
  // 4600 1/s on the example plant: Su bandwidth near 4600 * 0.3 / 2 pi = 220 Hz, and the
  // |Su| bound of delta = 0.4 is broken above w0.
  EXPECT_GT(ex->thesis_ki_w3db_hz, 190);
  EXPECT_GT(ex->thesis_ki_su_above_w0, 0.4);
}
