// In-contact Vz -> PSD dynamics: pole-zero flipping with the stiffness ratio (thesis 4.6.1).
#include "afm/physics/incontact.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"

namespace afm::physics {
namespace {

using cd = std::complex<double>;

InContactReduced Reduce(double k, const InContactParams& p = InContactParams::ThesisDefault()) {
  auto r = ReduceInContact(p, k);
  EXPECT_TRUE(r.ok()) << r.message();
  return *r;
}

TEST(InContact, PolesIndependentOfRatio) {
  const InContactReduced ref = Reduce(4.0);
  for (double k : {0.3, 1.0, 1.5, 2.0, 7.0, 20.0, 1e4}) {
    const InContactReduced m = Reduce(k);
    EXPECT_EQ(m.a0, ref.a0);
    EXPECT_EQ(m.a1, ref.a1);
    EXPECT_EQ(m.pole.f_hz, 380.0);
    EXPECT_EQ(m.pole.zeta, 0.02);
  }
}

TEST(InContact, PoleZeroFlippingAt7And4And1p5) {
  const InContactReduced hard = Reduce(7.0), mid = Reduce(4.0), soft = Reduce(1.5);
  ASSERT_TRUE(hard.zeros_complex && mid.zeros_complex && soft.zeros_complex);
  EXPECT_GT(hard.zero.f_hz, 1.03 * hard.pole.f_hz);       // pole, then zero
  EXPECT_NEAR(mid.zero.f_hz / mid.pole.f_hz, 1.0, 0.01);  // cancellation
  EXPECT_LT(soft.zero.f_hz, 0.85 * soft.pole.f_hz);       // zero, then pole (flipped)
  // At k = 4 the mode vanishes from the response: no peak, no notch at 380 Hz.
  EXPECT_NEAR(std::abs(mid.Response(380.0)) / std::abs(mid.Response(0.0)), 1.0, 0.02);
  // Elsewhere it is prominent: a resonance peak well above the DC level for k = 1.5 and a
  // dip-then-peak for k = 7.
  EXPECT_GT(std::abs(soft.Response(380.0)) / std::abs(soft.Response(0.0)), 5.0);
  EXPECT_LT(std::abs(hard.Response(hard.zero.f_hz)) / std::abs(hard.Response(0.0)), 0.5);
  // The zero frequency rises monotonically with the ratio.
  double prev = 0.0;
  for (double k : {1.0, 1.2, 1.5, 2.0, 3.0, 4.0, 5.0, 7.0, 10.0, 100.0}) {
    const InContactReduced m = Reduce(k);
    ASSERT_TRUE(m.zeros_complex);
    EXPECT_GT(m.zero.f_hz, prev);
    prev = m.zero.f_hz;
  }
  EXPECT_NEAR(Reduce(1e6).zero.f_hz, 430.0, 0.01);  // rigid-sample target (thesis 6.9.2)
}

TEST(InContact, CrossoverNearFourIndependentOfCantileverAndOptics) {
  for (double kc : {0.01, 0.038, 0.4}) {
    InContactParams p = InContactParams::ThesisDefault();
    p.kc_n_per_m = kc;
    p.psd_V_per_rad *= 3.0;
    double lo = 1.0, hi = 100.0;  // rho(k) is increasing; find rho = 0
    for (int i = 0; i < 100; ++i) {
      const double m = std::sqrt(lo * hi);
      (Reduce(m, p).rho < 0 ? lo : hi) = m;
    }
    EXPECT_NEAR(lo, 4.0, 1e-6);
  }
}

TEST(InContact, DcGainLimitedByKcForLargeAndKsForSmallRatio) {
  const InContactParams p = InContactParams::ThesisDefault();
  const double zt = p.kz_m_per_V + p.bend_kz_m_per_V + p.tip_offset_m * p.k_theta_rad_per_V;
  const InContactReduced hard = Reduce(1e4), soft = Reduce(1e-4);
  EXPECT_NEAR(hard.dc_force_n_per_V / (p.kc_n_per_m * zt), 1.0, 1e-3);         // kc-limited
  EXPECT_NEAR(soft.dc_force_n_per_V / (1e-4 * p.kc_n_per_m * zt), 1.0, 1e-3);  // ks-limited
  // In between it depends on both: it moves with the ratio.
  EXPECT_NEAR(Reduce(1.0).dc_force_n_per_V / (p.kc_n_per_m * zt), 0.5, 1e-12);
  // The PSD DC gain saturates for a rigid sample at the 0.3 V/V target.
  EXPECT_NEAR(std::fabs(Reduce(1e9).dc_gain_V_per_V), 0.3, 1e-6);
  EXPECT_NEAR(std::abs(Reduce(7.0).Response(1e-3)) / std::fabs(Reduce(7.0).dc_gain_V_per_V), 1.0, 1e-9);
}

TEST(InContact, ThesisFormMatchesPhysicalChain) {
  // y = S (th + 3 w / (2 Lc)), w = -r (z_h + x_tip th), th = kth G, z_h = kz + kzb G.
  InContactParams p = InContactParams::ThesisDefault();
  p.bend_kz_m_per_V = 2e-9;
  for (double k : {0.7, 1.5, 4.0, 7.0}) {
    const InContactReduced m = Reduce(k, p);
    EXPECT_NEAR(m.b1 / m.b2, m.a1, 1e-12 * m.a1);
    const double r = k / (1 + k);
    for (double f : {10.0, 300.0, 380.0, 500.0, 3000.0}) {
      const cd s(0, TwoPi(f));
      const double w = TwoPi(p.bend_f_hz);
      const cd G = w * w / (s * s + 2 * p.bend_zeta * w * s + w * w);
      const cd th = p.k_theta_rad_per_V * G, zh = p.kz_m_per_V + p.bend_kz_m_per_V * G;
      const cd y = p.psd_V_per_rad * (th - 1.5 * r * (zh + p.tip_offset_m * th) / p.cantilever_length_m);
      EXPECT_LT(std::abs(m.Response(f) - y), 1e-10 * std::abs(y)) << "k " << k << " f " << f;
    }
  }
}

TEST(InContact, ModalTfAgreesAndRealZerosForVerySoftContact) {
  for (double k : {7.0, 4.0, 1.5, 0.5}) {
    const InContactReduced m = Reduce(k);
    auto tf = m.ToModalTf();
    ASSERT_TRUE(tf.ok()) << tf.message();
    for (double f : {1.0, 200.0, 380.0, 1000.0}) {
      EXPECT_LT(std::abs(tf->Response(f) - m.Response(f)), 1e-9 * std::abs(m.Response(f))) << k << " " << f;
    }
  }
  // Below k ~ 0.88 (outside the thesis's range) the zeros are real, one non-minimum-phase, and
  // the DC gain has changed sign: the holder tilt dominates the weak deflection.
  const InContactReduced vs = Reduce(0.5);
  EXPECT_FALSE(vs.zeros_complex);
  EXPECT_GT(std::max(vs.zero_roots[0].real(), vs.zero_roots[1].real()), 0.0);
  EXPECT_TRUE(std::isfinite(vs.dc_gain_V_per_V));
  EXPECT_LT(vs.dc_gain_V_per_V * Reduce(7.0).dc_gain_V_per_V, 0.0);
}

TEST(InContact, FullOrderReducesToReducedModel) {
  // One bending mode, a very stiff longitudinal mode and a very fast cantilever: the full order
  // must equal the reduced model well below those.
  ScannerModal s;
  ScannerMode b;
  b.kind = ScannerModeKind::kBending;
  b.f_hz = 380.0;
  b.zeta = 0.02;
  b.dc_gain(kOutThetaY, kVz) = -1e-8;
  ScannerMode l;
  l.kind = ScannerModeKind::kLongitudinal;
  l.f_hz = 1e6;
  l.zeta = 0.01;
  l.dc_gain(kOutZ, kVz) = 131e-9 / kHvAmplifierGain;
  s.modes = {b, l};
  InContactParams p = InContactParams::ThesisDefault();
  p.cantilever_f_hz = 1e7;
  auto q = InContactParamsForScanner(s, p);
  ASSERT_TRUE(q.ok()) << q.message();
  EXPECT_NEAR(q->kz_m_per_V, 131e-9, 1e-18);
  const std::vector<double> f = {10.0, 200.0, 380.0, 430.0, 1000.0};
  for (double k : {1.5, 4.0, 7.0}) {
    auto full = FullOrderInContactResponse(s, *q, k, f);
    ASSERT_TRUE(full.ok()) << full.message();
    const InContactReduced m = Reduce(k, *q);
    for (size_t i = 0; i < f.size(); ++i)
      EXPECT_LT(std::abs((*full)[i] - m.Response(f[i])), 1e-4 * std::abs(m.Response(f[i]))) << k << " " << f[i];
  }
  // With the thesis scanner the low-frequency behaviour is the reduced one within the static
  // share of the higher bending modes (10 %).
  auto fd = FullOrderInContactResponse(ScannerModal::ThesisDefault(), InContactParams::ThesisDefault(), 7.0, {1.0});
  ASSERT_TRUE(fd.ok());
  EXPECT_NEAR(std::abs((*fd)[0]) / std::fabs(Reduce(7.0).dc_gain_V_per_V), 1.0, 0.1);
}

TEST(InContact, DefaultsEqualTargetsAndValidateNamesField) {
  const InContactParams a = InContactParams::ThesisDefault(), b;
  EXPECT_NEAR(a.k_theta_rad_per_V / b.k_theta_rad_per_V, 1.0, 1e-12);
  EXPECT_NEAR(a.psd_V_per_rad / b.psd_V_per_rad, 1.0, 1e-12);
  EXPECT_NEAR(a.tip_offset_m / b.tip_offset_m, 1.0, 1e-12);

  InContactParams p;
  p.kz_m_per_V = 0;
  EXPECT_NE(p.Validate().message().find("in_contact.kz_m_per_v"), std::string::npos) << p.Validate().message();
  p = InContactParams{};
  p.bend_zeta = -1;
  EXPECT_NE(p.Validate().message().find("bend_zeta"), std::string::npos);
  EXPECT_NE(ReduceInContact(InContactParams{}, -2.0).message().find("ratio"), std::string::npos);
  auto j = InContactParams::FromJson(Json{{"kc_n_per_m", 0.1}, {"stiffnes", 1}}, "contact");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("contact.stiffnes"), std::string::npos) << j.message();
  auto jr = InContactParams::FromJson(Json::parse(InContactParams{}.ToJson().dump()), "contact");
  ASSERT_TRUE(jr.ok()) << jr.message();
  EXPECT_EQ(jr->psd_V_per_rad, InContactParams{}.psd_V_per_rad);
  InContactTargets t;
  t.crossover_ratio = 0;
  EXPECT_NE(InContactParamsFromTargets(t).message().find("crossover_ratio"), std::string::npos);
}

}  // namespace
}  // namespace afm::physics
