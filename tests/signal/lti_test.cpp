// Contracts of the LTI blocks: realisation equals the modal transfer function, the ZOH
// discretisation is the exact discrete equivalent (checked against the alias sum), the fractional
// delay is exact, and JSON errors name the field.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;
using namespace afm::signal;

namespace {
ModalTf ThesisRig() {
  ModalTf g;
  g.gain = 0.3;
  g.poles = {{380, 0.02}, {3400, 0.02}, {8000, 0.707}, {8000, 0.707}, {11500, 0.03}};
  g.zeros = {{430, 0.02}, {3800, 0.02}};
  return g;
}

// Exact ZOH equivalent from the continuous response by the alias sum:
// Hd(e^{jwT}) = sum_k G(j(w + k ws)) (1 - e^{-j(w + k ws)T}) / (j(w + k ws) T).
cd AliasSum(const ModalTf& g, double f, double fs, int terms) {
  cd h = 0;
  const double T = 1.0 / fs;
  for (int k = -terms; k <= terms; ++k) {
    const double fk = f + k * fs;
    const cd s(0, TwoPi(fk));
    h += g.Response(fk) * (1.0 - std::exp(-s * T)) / (s * T);
  }
  return h;
}
}  // namespace

TEST(Lti, RealisationMatchesTransferFunction) {
  ModalTf g = ThesisRig();
  g.real_poles_hz = {50.0};
  g.real_zeros_hz = {70.0};
  auto ss = g.ToStateSpace();
  ASSERT_TRUE(ss.ok()) << ss.message();
  EXPECT_EQ(ss->states(), g.order());
  for (double f : {0.1, 10.0, 379.0, 430.0, 1000.0, 3400.0, 8000.0, 11500.0, 30000.0}) {
    cd a = ss->Response11(cd(0, TwoPi(f)));
    cd b = g.Response(f);
    EXPECT_NEAR(std::abs(a - b) / std::abs(b), 0.0, 1e-9) << "f = " << f;
  }
  EXPECT_EQ(ThesisRig().order(), 10);
  EXPECT_EQ(ThesisRig().relative_degree(), 6);
}

TEST(Lti, ZohIsTheExactDiscreteEquivalent) {
  const ModalTf g = ThesisRig();
  const double fs = 60000;
  auto d = ZohDiscretize(*g.ToStateSpace(), 1.0 / fs);
  for (double f : {10.0, 100.0, 380.0, 1000.0, 3400.0, 5000.0, 10000.0, 20000.0}) {
    cd hd = d.Response(f)(0, 0);
    cd ha = AliasSum(g, f, fs, 400);
    EXPECT_NEAR(std::abs(hd - ha) / std::abs(ha), 0.0, 2e-4) << "f = " << f;
  }
  // Half-sample lag of the hold: 360 * f T / 2 = 15 deg at 5 kHz and 60 kHz sampling.
  const double lag = std::arg(d.Response(5000)(0, 0) / g.Response(5000)) * 180 / kPi;
  EXPECT_NEAR(lag, -15.0, 0.3);
}

TEST(Lti, FractionalDelayIsExact) {
  ModalTf g;
  g.gain = 2.0;
  g.poles = {{800, 0.3}};
  const double fs = 10000, delay = 2.37e-4;  // 2.37 samples
  auto d = ZohDiscretize(*g.ToStateSpace(), 1.0 / fs, delay);
  EXPECT_EQ(d.delay_samples, 2);
  EXPECT_TRUE(d.fractional);
  ModalTf gd = g;
  gd.delay_s = delay;
  for (double f : {10.0, 300.0, 1000.0, 3000.0}) {
    cd hd = d.Response(f)(0, 0);
    cd ha = AliasSum(gd, f, fs, 2000);
    EXPECT_NEAR(std::abs(hd - ha) / std::abs(ha), 0.0, 2e-3) << "f = " << f;
  }
  // Stepper: the step response starts moving exactly after the delay.
  LtiStepper st(d);
  std::vector<double> y;
  for (int k = 0; k < 6; ++k) y.push_back(st.Step(1.0));
  EXPECT_EQ(y[0], 0.0);
  EXPECT_EQ(y[1], 0.0);
  EXPECT_EQ(y[2], 0.0);
  EXPECT_GT(y[3], 0.0);  // driven for 0.63 T by t = 3 T
  EXPECT_GT(y[4], y[3]);
}

TEST(Lti, StepperSteadyStateAndDcGain) {
  const ModalTf g = ThesisRig();
  auto d = ZohDiscretize(*g.ToStateSpace(), 1.0 / 60000);
  LtiStepper st(d);
  st.SetSteadyState(2.0);
  for (int k = 0; k < 100; ++k) EXPECT_NEAR(st.Step(2.0), 0.6, 1e-12);
}

TEST(Lti, JsonRoundTripAndFieldNamedErrors) {
  const ModalTf g = ThesisRig();
  auto back = ModalTf::FromJson(g.ToJson(), "tf");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_NEAR(std::abs(back->Response(1234.0) - g.Response(1234.0)), 0.0, 1e-12);
  Json j = g.ToJson();
  j["poles"][1]["zeta"] = -0.1;
  auto bad = ModalTf::FromJson(j, "tf");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("tf.poles[1].zeta"), std::string::npos) << bad.message();
  Json k = g.ToJson();
  k["polls"] = 1;
  auto unk = ModalTf::FromJson(k, "tf");
  ASSERT_FALSE(unk.ok());
  EXPECT_NE(unk.message().find("tf.polls"), std::string::npos) << unk.message();
  Json m = g.ToJson();
  m.erase("gain");
  EXPECT_NE(ModalTf::FromJson(m, "tf").message().find("tf.gain"), std::string::npos);
  Json imp = g.ToJson();
  imp["poles"] = Json::array();
  EXPECT_FALSE(ModalTf::FromJson(imp, "tf").ok());  // improper
}

TEST(Lti, FirstOrderHoldIsExactForRamps) {
  ModalTf g;
  g.gain = 1.5;
  g.poles = {{2000, 0.1}};
  g.real_poles_hz = {500};
  auto ss = *g.ToStateSpace();
  const double T = 1.0 / 10000;
  auto foh = FohDiscretize(ss, T);
  // Reference: the same ramp input through a ZOH model sampled 1000 times faster.
  auto fine = ZohDiscretize(ss, T / 1000);
  Vec x = Vec::Zero(ss.states()), xf = Vec::Zero(ss.states());
  auto u = [](double t) { return std::sin(2 * 3.14159265358979 * 300 * t) + 0.5 * t; };
  for (int k = 0; k < 50; ++k) {
    x = foh.Ad * x + foh.B0 * u(k * T) + foh.B1 * u((k + 1) * T);
    for (int j = 0; j < 1000; ++j) {
      const double t0 = k * T + j * T / 1000;
      // Linear interpolation of u between the coarse samples, at the fine interval's midpoint.
      const double a = (t0 + 0.5 * T / 1000 - k * T) / T;
      const double ui = (1 - a) * u(k * T) + a * u((k + 1) * T);
      xf = fine.Ad * xf + fine.B0 * ui;
    }
    EXPECT_NEAR((ss.C * x)(0), (ss.C * xf)(0), 1e-6 * 1.5) << k;
  }
}
