// The robust adaptive output controller (thesis 6.8-6.9): design from measured characteristics
// (6.9.1), linearisation equals the real-time update with adaptation off, regulation of a plant
// with a bending pole-zero pair, estimates inside the projection bounds, rejection of a constant
// input disturbance, and closed-loop stability on thesis-rig at the default tuning.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "afm/control/loop_analysis.hpp"
#include "afm/control/raoc.hpp"
#include "afm/control/registry.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"
#include "thesis_rig.hpp"

using namespace afm;
using namespace afm::control;

namespace {

constexpr double kT = 1.0 / 60000.0;

Json Design(const RaocTuning& t = {}) {
  auto j = RaocDesignFromCharacteristics(RaocCharacteristics{}, RaocBoundWidths{}, t);
  EXPECT_TRUE(j.ok()) << j.message();
  return j.value();
}

std::unique_ptr<RaocController> Make(const Json& p) {
  auto c = ControllerRegistry::Create("raoc", p);
  EXPECT_TRUE(c.ok()) << c.message();
  return std::unique_ptr<RaocController>(dynamic_cast<RaocController*>(c.value().release()));
}

// Plant with the thesis-rig first bending pair (380 Hz poles, 430 Hz zeros, damping 0.02), DC
// gain 0.3 V/V, plus the amplifier's two 8 kHz sections: exact ZOH.
signal::ModalTf BendingPlant() {
  signal::ModalTf g;
  g.gain = 0.3;
  g.poles = {{380.0, 0.02}, {8000.0, 0.707}, {8000.0, 0.707}};
  g.zeros = {{430.0, 0.02}};
  return g;
}

TEST(RaocDesign, FollowsSection691) {
  RaocCharacteristics c;
  c.dc_gain_V_per_V = 0.25;
  c.f_r1_hz = 400;
  c.zeta_r1 = 0.03;
  c.f_z1_hz = 450;
  c.zeta_z1 = 0.04;
  RaocBoundWidths w;
  auto j = RaocDesignFromCharacteristics(c, w);
  ASSERT_TRUE(j.ok()) << j.message();
  auto p = RaocParams::FromJson(j.value(), "raoc", kT);
  ASSERT_TRUE(p.ok()) << p.message();
  const double wr = TwoPi(400), wz = TwoPi(450);
  EXPECT_NEAR(p->a0.nominal, wr * wr, 1e-6 * wr * wr);         // a0 = w_r1^2
  EXPECT_NEAR(p->a1.nominal, 2 * 0.03 * wr, 1e-9);             // a1 = 2 zeta w_r1
  EXPECT_NEAR(p->b0.nominal, 0.25 * wr * wr, 1e-6 * wr * wr);  // b0 = G(0) a0
  const double b2 = 0.25 * (wr / wz) * (wr / wz);
  EXPECT_NEAR(p->b2.nominal, b2, 1e-12);                 // high-frequency gain
  EXPECT_NEAR(p->b1.nominal, 2 * 0.04 * wz * b2, 1e-9);  // b1 = 2 zeta_z w_z b2
  // Bounds: resonance within a factor 1.5, damping 0.1 % .. 20 %, DC gain an order of magnitude.
  EXPECT_NEAR(p->a0.max / p->a0.min, std::pow(1.5, 4), 1e-9);
  EXPECT_NEAR(p->a1.min, 2 * 0.001 * wr / 1.5, 1e-9);
  EXPECT_NEAR(p->a1.max, 2 * 0.2 * wr * 1.5, 1e-9);
  EXPECT_NEAR(p->b0.max / p->b0.min, 10.0 * std::pow(1.5, 4), 1e-3);
  // Appendix A pattern: p at 2.63 f_r1 (1 kHz for 380 Hz).
  EXPECT_NEAR(p->p_hz, 400 * 1000.0 / 380.0, 1e-9);
  // Bad characteristics are named.
  c.f_z1_hz = -1;
  auto bad = RaocDesignFromCharacteristics(c, w);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("f_z1_hz"), std::string::npos);
}

TEST(Raoc, LinearisationEqualsUpdateWithoutAdaptation) {
  Json p = Design();
  p["adapt"] = false;
  auto c = Make(p);
  const ControllerLti lin = c->Linearize().value();
  signal::LtiStepper ref(lin);
  Rng rng(3);
  for (int k = 0; k < 20000; ++k) {
    Measurement m;
    m.setpoint_V = 0.0;
    m.psd_V = 1e-3 * std::sin(k * 0.01) + 2e-4 * rng.Normal();
    const double u = c->Update(m);
    const double ul = ref.Step(m.setpoint_V - m.psd_V);
    ASSERT_NEAR(u, ul, 1e-9 + 1e-7 * std::fabs(ul)) << "k=" << k;
  }
}

TEST(Raoc, RegulatesBendingPlantAndKeepsEstimatesInBounds) {
  auto c = Make(Design());
  signal::LtiStepper plant(signal::ZohDiscretize(BendingPlant().ToStateSpace().value(), kT));
  double y = 0;
  double err_first = 0, err_late = 0;
  for (int k = 0; k < 30000; ++k) {  // 0.5 s: set-point steps of 0.25 V every 0.1 s
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = (k / 6000) % 2 ? 0.35 : 0.1;
    y = plant.Advance(c->Update(m));
    const auto est = c->estimates();
    for (int i = 0; i < 6; ++i) {
      ASSERT_GE(est.theta[i], c->theta_min()[i]) << i;
      ASSERT_LE(est.theta[i], c->theta_max()[i]) << i;
    }
    ASSERT_GE(est.rho, c->rho_min());
    ASSERT_LE(est.rho, c->rho_max());
    const double e = std::fabs(y - m.setpoint_V);
    if (k < 6000 && k > 1200) err_first = std::max(err_first, e);  // 20 ms after the first step
    if (k % 6000 > 3000) err_late = std::max(err_late, e);         // 50 ms after every step
  }
  EXPECT_LT(err_first, 5e-4);  // 0.2 % of the step
  EXPECT_LT(err_late, 2e-3);   // 0.8 %: adaptation drifts the estimates within their bounds
  EXPECT_NEAR(c->last_output(), 0.1 / 0.3, 5e-3);
}

TEST(Raoc, ProjectionHoldsEstimatesOnTheirBounds) {
  // Adaptation gains 1e4 times the design: the estimates run into the box and stay on it.
  Json p = Design();
  std::vector<double> g = p["gamma_theta"].get<std::vector<double>>();
  for (double& x : g) x *= 1e4;
  p["gamma_theta"] = g;
  p["gamma_rho"] = p["gamma_rho"].get<double>() * 1e4;
  auto c = Make(p);
  signal::LtiStepper plant(signal::ZohDiscretize(BendingPlant().ToStateSpace().value(), kT));
  Rng rng(5);
  double y = 0;
  for (int k = 0; k < 12000; ++k) {
    Measurement m;
    m.psd_V = y + 0.02 * rng.Normal();
    m.setpoint_V = 0.2 + 0.1 * std::sin(TwoPi(50.0) * k * kT);
    const double u = c->Update(m);
    ASSERT_TRUE(std::isfinite(u));
    y = plant.Advance(u);
    const auto e = c->estimates();
    for (int i = 0; i < 6; ++i) {
      ASSERT_GE(e.theta[i], c->theta_min()[i]);
      ASSERT_LE(e.theta[i], c->theta_max()[i]);
    }
  }
  EXPECT_TRUE(c->sticky_status() & kProjectionActive);
}

TEST(Raoc, RejectsAConstantInputDisturbance) {
  auto c = Make(Design());
  signal::LtiStepper plant(signal::ZohDiscretize(BendingPlant().ToStateSpace().value(), kT));
  const double sp = 0.2;
  c->Preset(sp / 0.3, sp, sp);
  plant.SetSteadyState(sp / 0.3);
  double y = sp, u = 0, peak = 0;
  const double di = 1.0;  // +1 V at the plant input from t = 0
  for (int k = 0; k < 12000; ++k) {
    Measurement m;
    m.psd_V = y;
    m.setpoint_V = sp;
    u = c->Update(m);
    y = plant.Advance(u + di);
    peak = std::max(peak, std::fabs(y - sp));
  }
  EXPECT_GT(peak, 0.02);                // the disturbance was felt (0.3 V at DC without control)
  EXPECT_LT(std::fabs(y - sp), 1e-4);   // and is rejected after 0.2 s
  EXPECT_NEAR(u, sp / 0.3 - di, 1e-3);  // the command carries -1 V
}

TEST(Raoc, DefaultTuningIsStableOnThesisRigAndBeatsTheI) {
  const signal::ModalTf rig = ThesisRig();
  auto c = Make(Design());
  auto r = AnalyzeLoop(c->Linearize().value(), rig);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_TRUE(r->margins.stable) << "closed-loop pole radius " << r->margins.max_pole_radius;
  auto ki = HighestIGainForMargin(rig, 6.0);
  ASSERT_TRUE(ki.ok()) << ki.message();
  auto i = ControllerRegistry::Create("i", {{"ki", ki->gain}});
  auto ri = AnalyzeLoop((*i)->Linearize().value(), rig);
  // Output-disturbance (topography) rejection at 10 Hz and 30 Hz: at least 10 times better.
  auto s_at = [](const LoopReport& rep, double f) {
    size_t j = 0;
    while (j + 1 < rep.f_hz.size() && rep.f_hz[j] < f) ++j;
    return std::abs(rep.S[j]);
  };
  EXPECT_LT(s_at(r.value(), 10.0), 0.1 * s_at(ri.value(), 10.0));
  EXPECT_LT(s_at(r.value(), 30.0), 0.1 * s_at(ri.value(), 30.0));
}

TEST(Raoc, ShiftOutputIsBumpless) {
  Json p = Design();
  p["adapt"] = false;
  auto c = Make(p);
  c->Preset(1.0, 0.3, 0.3);
  Measurement m;
  m.psd_V = 0.3;
  m.setpoint_V = 0.3;
  EXPECT_NEAR(c->Update(m), 1.0, 1e-9);
  c->ShiftOutput(0.5);
  for (int k = 0; k < 500; ++k) ASSERT_NEAR(c->Update(m), 1.5, 1e-6) << k;
}

}  // namespace
