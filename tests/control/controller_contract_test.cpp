// The controller contract, checked for every registered controller: configuration errors name the
// field, Update never returns a non-finite value, a NaN/inf measurement holds (or retracts), the
// output stays in the DAC range with anti-windup (bounded recovery after a long saturation).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "afm/control/raoc.hpp"
#include "afm/control/registry.hpp"
#include "afm/core/rng.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;
using namespace afm::control;

namespace {

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

Json RaocParamsJson() {
  auto j = RaocDesignFromCharacteristics(RaocCharacteristics{});
  EXPECT_TRUE(j.ok()) << j.message();
  return j.value();
}

// A valid parameter set per controller (inner controller: I).
Json ValidParams(const std::string& name) {
  const Json inner = {{"name", "i"}, {"params", {{"ki", 800.0}}}};
  if (name == "i") return {{"ki", 800.0}};
  if (name == "pi") return {{"kp", 0.2}, {"ki", 800.0}};
  if (name == "pid") return {{"kp", 0.1}, {"ki", 800.0}, {"kd", 1e-5}, {"rolloff_hz", 500.0}};
  if (name == "creep_comp") return {{"pole_hz", {3.98e-3, 79.57e-3, 1.59}}, {"zero_hz", {4.48e-3, 84.79e-3, 1.71}}, {"inner", inner}};
  if (name == "feedforward") return {{"inner", inner}};
  if (name == "raoc") return RaocParamsJson();
  return Json::object();
}

std::unique_ptr<Controller> Make(const std::string& name, Json params = Json()) {
  if (params.is_null()) params = ValidParams(name);
  ControllerContext ctx;
  ctx.max_samples_per_pass = 4096;
  auto c = ControllerRegistry::Create(name, params, ctx);
  EXPECT_TRUE(c.ok()) << name << ": " << c.message();
  return c.ok() ? std::move(c.value()) : nullptr;
}

// The plant of the closed-loop contract tests: DC gain 0.3 V/V with a bending pole pair at
// 380 Hz and zeros at 430 Hz (damping 0.05), exact ZOH at 60 kHz; Step returns the next sample.
struct BendingPlant {
  signal::LtiStepper s;
  double y = 0;  // the latest output (the controller's next psd_V)
  BendingPlant() {
    signal::ModalTf g;
    g.gain = 0.3;
    g.poles = {{380.0, 0.05}};
    g.zeros = {{430.0, 0.05}};
    s.Configure(signal::ZohDiscretize(g.ToStateSpace().value(), 1.0 / 60000.0));
  }
  double Step(double u) { return y = s.Advance(u); }
  // One closed-loop sample: c sees y against setpoint_V; its command drives the plant. Returns it.
  double Close(Controller& c, double setpoint_V) {
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = setpoint_V;
    const double u = c.Update(m);
    Step(u);
    return u;
  }
};

// Every test of a controller starts from the registry's controller with its valid parameters,
// unconnected to the bending plant.
class EveryController : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    c = Make(GetParam());
    ASSERT_NE(c, nullptr);
  }
  // n closed-loop samples at setpoint_V; returns the last command.
  double Run(double setpoint_V, int n) {
    double u = 0;
    for (int k = 0; k < n; ++k) u = plant.Close(*c, setpoint_V);
    return u;
  }
  std::unique_ptr<Controller> c;
  BendingPlant plant;
};

TEST_P(EveryController, ValidParamsConfigure) {
  EXPECT_EQ(c->name(), GetParam());
  EXPECT_TRUE(c->configured());
  EXPECT_TRUE(c->Linearize().ok());
}

TEST_P(EveryController, UnknownFieldIsNamed) {
  Json p = ValidParams(GetParam());
  p["kii"] = 1.0;
  auto c = ControllerRegistry::Create(GetParam(), p);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("kii"), std::string::npos) << c.message();
}

TEST_P(EveryController, BadCommonFieldIsNamed) {
  Json p = ValidParams(GetParam());
  p["on_invalid"] = "explode";
  auto c = ControllerRegistry::Create(GetParam(), p);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("on_invalid"), std::string::npos) << c.message();
}

TEST_P(EveryController, UpdateNeverReturnsNonFinite) {
  Rng rng(7);
  double y = 0;
  for (int k = 0; k < 60000; ++k) {
    Measurement m;
    m.setpoint_V = 0.2;
    // Mostly a closed loop; every 97th sample garbage: NaN, inf, -inf or a huge value.
    m.psd_V = y + 1e-3 * rng.Normal();
    if (k % 97 == 0) {
      const int w = (k / 97) % 4;
      m.psd_V = w == 0 ? kNaN : (w == 1 ? kInf : (w == 2 ? -kInf : 1e30));
    }
    if (k % 389 == 0) m.setpoint_V = kNaN;
    m.phase = (k / 1000) % 2 ? ScanPhase::kRetrace : ScanPhase::kTrace;
    m.line = k / 2000;
    m.sample_in_pass = k % 1000;
    m.x_frac = (k / 1000) % 2 ? 1.0 - (k % 1000) / 999.0 : (k % 1000) / 999.0;
    const double u = c->Update(m);
    ASSERT_TRUE(std::isfinite(u)) << "k=" << k;
    ASSERT_GE(u, -10.0);
    ASSERT_LE(u, 10.0);
    y = plant.Step(u);
  }
}

TEST_P(EveryController, InvalidInputHoldsLastOutput) {
  double u = Run(0.3, 3000);
  ASSERT_GT(std::fabs(u), 0.01);  // it is doing something
  for (double bad : {kNaN, kInf, -kInf}) {
    Measurement m;
    m.psd_V = bad;
    m.setpoint_V = 0.3;
    for (int k = 0; k < 100; ++k) {
      EXPECT_EQ(c->Update(m), u);
      EXPECT_TRUE(c->status() & kInvalidInput);
    }
  }
  EXPECT_EQ(c->invalid_samples(), 300u);
  // Resumes from the frozen state: the first valid sample continues where it stopped.
  Measurement m;
  m.psd_V = plant.y;
  m.setpoint_V = 0.3;
  const double u1 = c->Update(m);
  EXPECT_FALSE(c->status() & kInvalidInput);
  EXPECT_LT(std::fabs(u1 - u), 0.05);
}

TEST_P(EveryController, RetractModeRampsDownAndLatches) {
  Json p = ValidParams(GetParam());
  p["on_invalid"] = "retract";
  p["retract_rate_V_per_s"] = 6e4;  // 1 V per sample
  auto c = Make(GetParam(), p);
  ASSERT_NE(c, nullptr);
  c->Preset(4.0, 0.3, 0.3);
  Measurement m;
  m.psd_V = 0.3;
  m.setpoint_V = 0.3;
  EXPECT_NEAR(c->Update(m), 4.0, 0.05);
  m.psd_V = kNaN;
  EXPECT_NEAR(c->Update(m), 3.0, 0.051);
  m.psd_V = 0.3;  // valid again: stays retracting (latched)
  double u = 0;
  for (int k = 0; k < 20; ++k) u = c->Update(m);
  EXPECT_DOUBLE_EQ(u, -10.0);
  EXPECT_TRUE(c->status() & kRetracted);
  c->Reset();
  EXPECT_FALSE(c->Update(m) < -9.99);  // Reset leaves retract
}

TEST_P(EveryController, NoWindupAfterLongSaturation) {
  // Set-point unreachable for 2 s (5 V of deflection needs 16.7 V; 10 V gives 3 V): saturated.
  double u = Run(5.0, 120000);
  EXPECT_NEAR(u, 10.0, 1e-9);
  EXPECT_TRUE(c->sticky_status() & kSaturatedHigh);
  // Then a reachable set-point below: the output must leave saturation at once (no integrator
  // to unwind) and settle within 0.2 s.
  int left = -1;
  for (int k = 0; k < 12000; ++k) {
    u = plant.Close(*c, 0.6);  // needs 2 V
    if (left < 0 && u < 9.99) left = k;
  }
  EXPECT_GE(left, 0);
  EXPECT_LE(left, 60) << "samples to leave saturation";
  EXPECT_NEAR(plant.y, 0.6, 0.01);
}

INSTANTIATE_TEST_SUITE_P(Registry, EveryController, ::testing::Values("i", "pi", "pid", "creep_comp", "feedforward", "raoc"));

TEST(Registry, UnknownNameListsKnownOnes) {
  auto c = ControllerRegistry::Create("pd", Json::object());
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("unknown controller \"pd\""), std::string::npos) << c.message();
  EXPECT_NE(c.message().find("raoc"), std::string::npos);
}

TEST(Registry, RangeErrorNamesFieldAndRange) {
  auto c = ControllerRegistry::Create("i", {{"ki", -5.0}});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("controller.ki"), std::string::npos) << c.message();
  EXPECT_NE(c.message().find("[0, 1e+08]"), std::string::npos) << c.message();
  auto m = ControllerRegistry::Create("i", Json::object());
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.message().find("ki: missing"), std::string::npos) << m.message();
}

TEST(Registry, InnerErrorsCarryTheirPath) {
  Json p = ValidParams("creep_comp");
  p["inner"]["params"]["ki"] = "fast";
  auto c = ControllerRegistry::Create("creep_comp", p);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("controller.inner.params.ki"), std::string::npos) << c.message();
  Json q = ValidParams("feedforward");
  q["inner"]["name"] = "nope";
  auto d = ControllerRegistry::Create("feedforward", q);
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.message().find("controller.inner.name"), std::string::npos) << d.message();
}

TEST(Registry, PidFormsAreExclusive) {
  auto c = ControllerRegistry::Create("pid", {{"ki", 10.0}, {"b0", 1.0}, {"b1", 1.0}, {"b2", 0.0}, {"a0", 3000.0}});
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("exactly one form"), std::string::npos) << c.message();
}

TEST(Registry, RaocBoundsMustContainNominal) {
  Json p = RaocParamsJson();
  p["a0"]["nominal"] = 2.0 * p["a0"]["max"].get<double>();
  auto c = ControllerRegistry::Create("raoc", p);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.message().find("a0"), std::string::npos) << c.message();
}

TEST(Registry, RuntimeRegistrationAddsAController) {
  ControllerRegistry::Instance().Register("i_test_copy", "test", [] { return ControllerRegistry::Instance().entries().at("i").make(); });
  auto c = ControllerRegistry::Create("i_test_copy", {{"ki", 5.0}});
  ASSERT_TRUE(c.ok()) << c.message();
  EXPECT_EQ((*c)->name(), "i");
}

TEST(Contract, UnconfiguredControllerOutputsZeroWithFault) {
  auto c = ControllerRegistry::Instance().entries().at("i").make();
  Measurement m;
  m.psd_V = 1.0;
  EXPECT_EQ(c->Update(m), 0.0);
  EXPECT_TRUE(c->status() & kFault);
}

TEST(Contract, PresetIsBumpless) {
  for (const char* name : {"i", "pi", "pid", "creep_comp", "feedforward", "raoc"}) {
    auto c = Make(name);
    ASSERT_NE(c, nullptr);
    c->Preset(2.5, 0.75, 0.75);
    Measurement m;
    m.psd_V = 0.75;
    m.setpoint_V = 0.75;
    for (int k = 0; k < 1000; ++k) ASSERT_NEAR(c->Update(m), 2.5, 1e-6) << name << " k=" << k;
  }
}

}  // namespace
