// Creep compensation (thesis Ch. 5): the inverse filter times the creep model it inverts is flat
// up to 1 kHz; in the time domain it removes the creep of a step; it stays within the DAC range.
// The creep model is built here from afm::signal blocks (the thesis's 3rd-order LTI fit).
#include <gtest/gtest.h>

#include <cmath>

#include "afm/control/registry.hpp"
#include "afm/control/series.hpp"
#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;
using namespace afm::control;

namespace {

constexpr double kT = 1.0 / 60000.0;
const std::vector<double> kPoles = {3.98e-3, 79.57e-3, 1.59};
const std::vector<double> kZeros = {4.48e-3, 84.79e-3, 1.71};

// G_creep(s) = prod (s/wz + 1) / (s/wp + 1) as a modal TF (unit DC gain).
signal::ModalTf CreepModel() {
  signal::ModalTf g;
  g.gain = 1.0;
  g.real_poles_hz = kPoles;
  g.real_zeros_hz = kZeros;
  return g;
}

TEST(CreepInverse, TimesCreepModelIsFlatTo1kHz) {
  CreepInverseFilter f;
  ASSERT_TRUE(f.Configure(kPoles, kZeros, 1e4, kT).ok());
  const signal::ModalTf g = CreepModel();
  double worst = 0, worst_f = 0;
  for (int i = 0; i <= 600; ++i) {
    const double fr = 1e-4 * std::pow(1e3 / 1e-4, i / 600.0);  // 0.1 mHz .. 1 kHz
    const double mag = std::abs(f.Response(fr) * g.Response(fr));
    if (std::fabs(mag - 1.0) > worst) {
      worst = std::fabs(mag - 1.0);
      worst_f = fr;
    }
  }
  EXPECT_LT(worst, 0.01) << "at " << worst_f << " Hz";
  // Without the inverse the creep model alone is far from flat (fast gain 0.775).
  EXPECT_NEAR(std::abs(g.Response(100.0)), 0.7752, 1e-3);
  // The roll-off pole: -3 dB near 10 kHz.
  EXPECT_NEAR(std::abs(f.Response(1e4) * g.Response(1e4)), 1 / std::sqrt(2.0), 0.01);
}

TEST(CreepInverse, RemovesTheCreepOfAStep) {
  CreepInverseFilter f;
  ASSERT_TRUE(f.Configure(kPoles, kZeros, 1e4, kT).ok());
  signal::LtiStepper creep(signal::ZohDiscretize(CreepModel().ToStateSpace().value(), kT));
  // 100 s at 60 kHz is 6e6 samples; the slowest time constant is 40 s: run 120 s.
  double y_fast = 0, y_end = 0, y_raw_fast = 0;
  signal::LtiStepper raw(signal::ZohDiscretize(CreepModel().ToStateSpace().value(), kT));
  double y_raw_end = 0;
  const int n = static_cast<int>(120.0 / kT);
  for (int k = 0; k < n; ++k) {
    const double y = creep.Advance(f.Step(1.0));
    const double yr = raw.Advance(1.0);
    if (k == 600) {  // 10 ms
      y_fast = y;
      y_raw_fast = yr;
    }
    y_end = y;
    y_raw_end = yr;
  }
  EXPECT_NEAR(y_raw_fast, 0.78, 0.015);  // the uncompensated scanner creeps 22 % after 10 ms
  EXPECT_GT(y_raw_end - y_raw_fast, 0.15);
  EXPECT_NEAR(y_fast, 1.0, 0.005);  // compensated: at the final value within 10 ms
  EXPECT_NEAR(y_end, 1.0, 0.005);   // and stays there
}

TEST(CreepInverse, RejectsMismatchedModel) {
  CreepInverseFilter f;
  auto s = f.Configure({1.0, 2.0}, {1.5}, 1e4, kT, "controller");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("controller.zero_hz"), std::string::npos) << s.message();
  auto c = ControllerRegistry::Create("creep_comp", {{"pole_hz", {1.0}}, {"inner", {{"name", "i"}, {"params", {{"ki", 1.0}}}}}});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("zero_hz"), std::string::npos) << c.message();
}

TEST(CreepCompController, LinearisationIsInnerTimesFilter) {
  auto c = ControllerRegistry::Create("creep_comp",
                                      {{"pole_hz", kPoles}, {"zero_hz", kZeros}, {"inner", {{"name", "i"}, {"params", {{"ki", 700.0}}}}}});
  ASSERT_TRUE(c.ok()) << c.message();
  auto* cc = dynamic_cast<CreepCompController*>(c->get());
  auto lin = cc->Linearize().value();
  for (double f : {0.01, 1.0, 100.0, 3000.0}) {
    const signal::cd z = std::exp(signal::cd(0, TwoPi(f) * kT));
    const signal::cd expect = 700.0 * kT * z / (z - 1.0) * cc->filter().Response(f);
    EXPECT_LT(std::abs(LtiResponse(lin, f) - expect) / std::abs(expect), 1e-6) << f;
  }
}

TEST(CreepCompController, RegulatesACreepingPlantWithinRange) {
  // Plant: creep model in series with a 0.3 V/V first-order 200 Hz stage.
  auto c = ControllerRegistry::Create("creep_comp",
                                      {{"pole_hz", kPoles}, {"zero_hz", kZeros}, {"inner", {{"name", "i"}, {"params", {{"ki", 700.0}}}}}});
  ASSERT_TRUE(c.ok());
  signal::ModalTf g = CreepModel();
  g.gain = 0.3;
  g.real_poles_hz.push_back(200.0);
  signal::LtiStepper plant(signal::ZohDiscretize(g.ToStateSpace().value(), kT));
  // 1 s at an unreachable set-point (3.5 V needs 11.7 V): saturated, the filter's slow states
  // must not wind up; then -2 V (6.7 V, 8.6 V at the compensator's fast gain): reached and held
  // without creep within 0.1 s.
  double y = 0, umax = -1e9, umin = 1e9, worst_late = 0;
  for (int k = 0; k < 90000; ++k) {
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = k < 60000 ? 3.5 : -2.0;
    const double u = (*c)->Update(m);
    umax = std::max(umax, u);
    umin = std::min(umin, u);
    y = plant.Advance(u);
    if (k > 66000) worst_late = std::max(worst_late, std::fabs(y + 2.0));
  }
  EXPECT_DOUBLE_EQ(umax, 10.0);
  EXPECT_GE(umin, -10.0);
  EXPECT_TRUE((*c)->sticky_status() & kSaturatedHigh);
  EXPECT_LT(worst_late, 0.01);
}

// The height image of a creep-compensated loop comes from the inner command (height_output):
// with the plant creeping (z = creep(u)), the applied command keeps drifting to hold a constant
// deflection while the inner command, proportional to z, stays put.
TEST(CreepCompController, HeightOutputIsTheInnerCommandAndIsCreepFree) {
  auto c = ControllerRegistry::Create("creep_comp",
                                      {{"pole_hz", kPoles}, {"zero_hz", kZeros}, {"inner", {{"name", "i"}, {"params", {{"ki", 700.0}}}}}});
  ASSERT_TRUE(c.ok());
  auto* cc = dynamic_cast<CreepCompController*>(c->get());
  ASSERT_NE(cc, nullptr);
  signal::ModalTf g = CreepModel();
  g.gain = 0.3;
  signal::LtiStepper plant(signal::ZohDiscretize(g.ToStateSpace().value(), kT));
  double y = 0, u_lo = 1e9, u_hi = -1e9, h_lo = 1e9, h_hi = -1e9;
  for (int k = 0; k < 120000; ++k) {  // 2 s at a -1 V set-point
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = -1.0;
    const double u = (*c)->Update(m);
    ASSERT_EQ((*c)->height_output(), cc->inner()->last_output());
    y = plant.Advance(u);
    if (k >= 30000) {  // after 0.5 s: the loop has settled, the creep has not
      u_lo = std::min(u_lo, u);
      u_hi = std::max(u_hi, u);
      h_lo = std::min(h_lo, (*c)->height_output());
      h_hi = std::max(h_hi, (*c)->height_output());
    }
  }
  EXPECT_NEAR(0.5 * (h_lo + h_hi), -1.0 / 0.3, 0.01);  // height command = deflection / DC gain
  EXPECT_LT(h_hi - h_lo, 1e-3);                        // creep-free
  EXPECT_GT(u_hi - u_lo, 30 * (h_hi - h_lo));          // the applied command creeps
  // Without a pre-filter the height output is the command itself.
  auto i = ControllerRegistry::Create("i", {{"ki", 700.0}});
  ASSERT_TRUE(i.ok());
  Measurement m;
  m.psd_V = 0.2;
  m.setpoint_V = 0.1;
  const double u = (*i)->Update(m);
  EXPECT_EQ((*i)->height_output(), u);
}

}  // namespace
