// The doctor's model chain: exact ZOH simulation against the LTI stepper, creep zeros, the
// play-operator hysteresis, and the separable least squares (model.hpp, candidates.hpp).
#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"
#include "afm/doctor/candidates.hpp"
#include "afm/doctor/model.hpp"
#include "afm/physics/profile.hpp"

using namespace afm::doctor;

TEST(DoctorModel, SimulationMatchesTheLtiStepperOnTheThesisRig) {
  auto prof = afm::physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(prof.ok());
  afm::signal::ModalTf tf = prof->modal.tf;
  tf.delay_s = 1.4 / 60000.0;  // fractional delay exercises B1
  const double dt = 1.0 / 60000.0;
  std::vector<double> u(3000);
  for (size_t k = 0; k < u.size(); ++k) u[k] = 0.2 + 0.5 * std::sin(0.01 * k) + (k > 1000 ? 0.3 : 0.0);
  auto sim = afm::signal::LtiBatch::Create(tf, dt);
  ASSERT_TRUE(sim.ok()) << sim.message();
  std::vector<double> y(u.size());
  sim->Run(u.data(), u.size(), y.data());
  auto ss = tf.ToStateSpace();
  ASSERT_TRUE(ss.ok());
  afm::signal::LtiStepper st(afm::signal::ZohDiscretize(*ss, dt, tf.delay_s));
  st.SetSteadyState(u[0]);
  for (size_t k = 0; k < u.size(); ++k) {
    const double ref = st.Step(u[k]);  // output before the update: y[k] = C x[k] + D u[k-d]
    ASSERT_NEAR(y[k], ref, 1e-10) << k;
  }
  EXPECT_NEAR(y[0], 0.3 * u[0], 1e-9);  // at rest: DC gain 0.3
}

TEST(DoctorModel, CreepZerosOfOnePoleAndTheChain) {
  // C(s) = (1 - a) + a / (1 + s/p) = (1 + (1 - a) s / p) / (1 + s / p): zero at p / (1 - a).
  const auto z = CreepZerosHz({2.0}, {0.2});
  ASSERT_EQ(z.size(), 1u);
  EXPECT_NEAR(z[0], 2.0 / 0.8, 1e-9);
  const auto z2 = CreepZerosHz({0.1, 3.0}, {0.1, 0.1});
  ASSERT_EQ(z2.size(), 2u);
  EXPECT_GT(z2[0], 0.1);  // interlaced: p1 < z1 < p2 < z2
  EXPECT_LT(z2[0], 3.0);
  EXPECT_GT(z2[1], 3.0);
  ModelSpec m;
  m.nominal.gain = 5.0;
  m.creep_poles_hz = {0.1, 3.0};
  m.creep_fractions = {0.1, 0.1};
  auto tf = m.ChainTf();
  ASSERT_TRUE(tf.ok());
  EXPECT_NEAR(std::abs(tf->Response(0.0)), 1.0, 1e-12);  // unit DC gain (gain re-estimated)
  EXPECT_NEAR(std::abs(tf->Response(1e4)), 0.8, 1e-3);   // fast gain 1 - sum a
}

TEST(DoctorModel, PlayOperatorIsRateIndependentAndOpensALoop) {
  PlayHysteresis h;
  h.radii = {0.1};
  h.weights = {0.5};
  h.linear_weight = 0.5;
  // Triangle at two rates: the same path gives the same output at equal phase.
  auto run = [&](int per_cycle) {
    std::vector<double> u(3 * per_cycle), v;
    for (int i = 0; i < 3 * per_cycle; ++i) {
      const double ph = static_cast<double>(i % per_cycle) / per_cycle;
      u[i] = ph < 0.5 ? -1 + 4 * ph : 3 - 4 * ph;
    }
    v = u;
    h.AddTo(u.data(), u.size(), v.data());
    return v;
  };
  const auto a = run(100), b = run(1000);
  for (int i = 0; i < 300; i += 7) EXPECT_NEAR(a[i], b[i * 10], 1e-9);
  // Loop opening: descending - ascending = 2 r w = 0.1 at mid range.
  PolySensitivity none;
  double gap = 0;
  const double lw = LoopWidthFraction(h, none, -1, 1, &gap);
  EXPECT_NEAR(gap, 0.1, 1e-6);
  EXPECT_NEAR(lw, 0.1 / 1.9, 1e-3);  // branch range F(1) - F(-1) = 2 (0.5 + 0.5 * 0.9)
}

TEST(DoctorModel, SeparableLeastSquaresRecoversGainOffsetDriftAndNonNegativeWeights) {
  const size_t n = 4000;
  std::vector<double> u(n), y(n), s(n), r(n);
  for (size_t k = 0; k < n; ++k) {
    s[k] = std::sin(0.01 * k);
    r[k] = std::cos(0.003 * k);
    y[k] = 2.5 * s[k] - 0.7 + 0.3 * (k / double(n)) - 0.4 * r[k];
  }
  FitContext c;
  c.u = &u;
  c.y = &y;
  c.dt = 1.0;
  c.n = n;
  c.duration_s = n;
  c.fit0 = 0;
  c.fit1 = 3000;
  c.val0 = 3000;
  c.val1 = n;
  const LinearPart lp = SolveLinear(c, s.data(), 1, {r.data()});
  ASSERT_TRUE(lp.ok);
  EXPECT_NEAR(lp.a(), 2.5, 1e-9);
  EXPECT_NEAR(lp.o(), -0.7, 1e-9);
  EXPECT_NEAR(lp.coef[2], 0.3, 1e-9);
  EXPECT_NEAR(lp.coef[3], -0.4, 1e-9);
  EXPECT_NEAR(lp.sse_fit, 0.0, 1e-9);
  // With the extra weight constrained >= 0 it must end on the bound.
  const LinearPart nn = SolveLinear(c, s.data(), 1, {r.data()}, {0}, 1.0);
  EXPECT_EQ(nn.coef[3], 0.0);
  EXPECT_GT(nn.sse_fit, 1.0);
}

// The options are checked against CandidateNames() without building a candidate: the names must
// be those of MakeCandidates(), in its order.
TEST(DoctorModel, CandidateNamesAreTheEffectsOfMakeCandidatesInOrder) {
  std::vector<std::string> built;
  for (const auto& c : MakeCandidates()) built.push_back(c->effect());
  EXPECT_EQ(CandidateNames(), built);
  EXPECT_GE(built.size(), 7u);
}
