// I, PI and the proper PID of thesis eq. 6.20: closed-loop regulation on a small ZOH plant built
// here from afm::signal blocks, frequency responses against their formulas, linearisations
// against the real-time implementation, and the stated vendor-gain mapping.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/control/linear.hpp"
#include "afm/control/registry.hpp"
#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;
using namespace afm::control;

namespace {

constexpr double kFs = 60000.0, kT = 1.0 / kFs;

std::unique_ptr<Controller> Make(const std::string& name, const Json& p) {
  auto c = ControllerRegistry::Create(name, p);
  EXPECT_TRUE(c.ok()) << c.message();
  return std::move(c.value());
}

// Plant: DC gain 0.3 V/V, one lightly damped bending pair 380 Hz / zeros 430 Hz (thesis-rig's
// first pair), exact ZOH at 60 kHz.
signal::LtiStepper BendingPlant() {
  signal::ModalTf g;
  g.gain = 0.3;
  g.poles = {{380.0, 0.05}};
  g.zeros = {{430.0, 0.05}};
  return signal::LtiStepper(signal::ZohDiscretize(g.ToStateSpace().value(), kT));
}

// Measured response of a controller at f: drive the error with a sine (psd = -A sin, set-point 0),
// correlate the output over an integer number of periods after the transient.
signal::cd MeasuredResponse(Controller& c, double f, double amp = 1e-3) {
  c.Reset();
  const int per = static_cast<int>(std::lround(kFs / f));
  const double fr = kFs / per;  // exactly periodic
  const int settle = std::max(20 * per, 6000), n = 10 * per;
  signal::cd acc = 0;
  for (int k = 0; k < settle + n; ++k) {
    const double ph = TwoPi(fr) * k * kT;
    Measurement m;
    m.setpoint_V = 0.0;
    m.psd_V = -amp * std::sin(ph);  // error = amp sin
    const double u = c.Update(m);
    if (k >= settle) acc += u * std::exp(signal::cd(0, -ph));
  }
  return acc * 2.0 / static_cast<double>(n) / signal::cd(0, -1) / amp;  // relative to sin
}

TEST(Integral, RegulatesBendingPlantToSetpoint) {
  auto c = Make("i", {{"ki", 500.0}});
  auto plant = BendingPlant();
  double y = 0;
  for (int k = 0; k < 60000; ++k) {  // 1 s
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = k < 30000 ? 0.5 : -0.2;
    y = plant.Advance(c->Update(m));
    if (k == 29999) {
      EXPECT_NEAR(y, 0.5, 1e-4);
    }
  }
  EXPECT_NEAR(y, -0.2, 1e-4);
  // Steady state: the integrator holds set-point / DC gain.
  EXPECT_NEAR(c->last_output(), -0.2 / 0.3, 1e-3);
}

TEST(Integral, SignConventionPositiveGainRaisesVz) {
  auto c = Make("i", {{"ki", 100.0}});
  Measurement m;
  m.psd_V = 0.0;
  m.setpoint_V = 0.5;  // deflection below the set-point
  double u = 0;
  for (int k = 0; k < 10; ++k) u = c->Update(m);
  EXPECT_NEAR(u, 10 * 100.0 * kT * 0.5, 1e-12);  // backward Euler: u[k] = u[k-1] + ki T e[k]
}

TEST(Integral, LinearisationMatchesUpdate) {
  auto c = Make("i", {{"ki", 1234.0}});
  auto lin = c->Linearize().value();
  for (double f : {3.0, 100.0, 2000.0, 15000.0}) {
    const signal::cd h = MeasuredResponse(*c, f);
    const signal::cd hl = LtiResponse(lin, kFs / std::lround(kFs / f));
    EXPECT_LT(std::abs(h - hl) / std::abs(hl), 1e-6) << f;
    // and C(z) = ki T z / (z - 1)
    const signal::cd z = std::exp(signal::cd(0, TwoPi(kFs / std::lround(kFs / f)) * kT));
    EXPECT_LT(std::abs(hl - 1234.0 * kT * z / (z - 1.0)) / std::abs(hl), 1e-9);
  }
}

TEST(Pi, LinearisationMatchesUpdate) {
  auto c = Make("pi", {{"kp", 0.4}, {"ki", 900.0}});
  auto lin = c->Linearize().value();
  for (double f : {5.0, 300.0, 6000.0}) {
    const double fr = kFs / std::lround(kFs / f);
    EXPECT_LT(std::abs(MeasuredResponse(*c, f) - LtiResponse(lin, fr)) / std::abs(LtiResponse(lin, fr)), 1e-6);
    const signal::cd z = std::exp(signal::cd(0, TwoPi(fr) * kT));
    EXPECT_LT(std::abs(LtiResponse(lin, fr) - (0.4 + 900.0 * kT * z / (z - 1.0))), 1e-9);
  }
}

// Thesis 6.4: a proper PID with zeros at 400 Hz and a pole at 500 Hz.
TEST(Pid620, FrequencyResponseMatchesEquation620) {
  const double wz = TwoPi(400.0), zeta = 0.3, ki = 2000.0;
  // kd s^2 + kp s + ki with zeros at wz: kd = ki / wz^2, kp = 2 zeta ki / wz.
  auto c = Make("pid", {{"ki", ki}, {"kp", 2 * zeta * ki / wz}, {"kd", ki / (wz * wz)}, {"rolloff_hz", 500.0}});
  auto* pid = dynamic_cast<PidController*>(c.get());
  ASSERT_NE(pid, nullptr);
  const Pid620 k = pid->coefficients();
  EXPECT_NEAR(k.a0, TwoPi(500.0), 1e-9);
  EXPECT_NEAR(k.b0, TwoPi(500.0) * ki, 1e-6);
  EXPECT_NEAR(k.ki(), ki, 1e-9);
  auto lin = c->Linearize().value();
  for (double f : {1.0, 10.0, 100.0, 400.0, 500.0, 1000.0, 2000.0}) {
    const double fr = kFs / std::lround(kFs / f);
    const signal::cd s(0, TwoPi(fr));
    const signal::cd formula = (k.b2 * s * s + k.b1 * s + k.b0) / (s * (s + k.a0));
    const signal::cd measured = MeasuredResponse(*c, fr);
    // Tustin's frequency warping: |tan(wT/2)/(wT/2) - 1| < 0.4 % up to 2 kHz.
    EXPECT_LT(std::abs(measured - formula) / std::abs(formula), 0.01) << f << " Hz";
    EXPECT_LT(std::abs(measured - LtiResponse(lin, fr)) / std::abs(formula), 1e-6) << f << " Hz";
  }
  // The zeros: |Gc| has its minimum near 400 Hz relative to the I part ki/s.
  const signal::cd g400 = k.Response(400.0);
  EXPECT_LT(std::abs(g400), 0.7 * std::abs(ki / signal::cd(0, TwoPi(400.0))));
}

TEST(Pid620, DirectCoefficientsAreAccepted) {
  auto c = Make("pid", {{"b2", 1.0}, {"b1", 2000.0}, {"b0", 3e6}, {"a0", 3141.6}});
  auto* pid = dynamic_cast<PidController*>(c.get());
  EXPECT_NEAR(pid->coefficients().ki(), 3e6 / 3141.6, 1e-9);
  const signal::cd s(0, TwoPi(50.0));
  const signal::cd f = (1.0 * s * s + 2000.0 * s + 3e6) / (s * (s + 3141.6));
  EXPECT_LT(std::abs(MeasuredResponse(*c, 50.0) - f) / std::abs(f), 1e-3);
}

TEST(Pid620, VendorMappingIsTheStatedConvention) {
  const Pid620 v = VendorPidTo620(150, 150, 50);
  EXPECT_NEAR(v.ki(), 150 * 60000.0 / 16384.0, 1e-9);  // 549.3 1/s
  EXPECT_NEAR(v.kp(), 150 / 16384.0, 1e-12);
  EXPECT_NEAR(v.kd(), 50 / 16384.0 / 60000.0, 1e-15);
  EXPECT_NEAR(v.a0, TwoPi(500.0), 1e-9);
  auto c = Make("pid", {{"vendor", {{"P", 150}, {"I", 150}, {"D", 50}}}});
  auto* pid = dynamic_cast<PidController*>(c.get());
  EXPECT_NEAR(pid->coefficients().ki(), 549.316, 1e-3);
}

TEST(Pid620, RegulatesBendingPlant) {
  auto c = Make("pid", {{"vendor", {{"P", 150}, {"I", 150}, {"D", 50}}}});
  auto plant = BendingPlant();
  double y = 0;
  for (int k = 0; k < 60000; ++k) {
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = 0.4;
    y = plant.Advance(c->Update(m));
  }
  EXPECT_NEAR(y, 0.4, 1e-4);
}

}  // namespace
