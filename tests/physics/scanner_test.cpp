// Piezo tube scanner: geometry path (thesis 2.3.1-2.3.4, App. A) and modal path (4.5, 4.6.1).
#include "afm/physics/scanner.hpp"

#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <cmath>

#include "afm/core/units.hpp"

namespace afm::physics {
namespace {

ScannerGeometryParams WithEccentricity(double dx, double dy) {
  ScannerGeometryParams p;
  p.piezo.eccentricity_x_m = dx;
  p.piezo.eccentricity_y_m = dy;
  return p;
}

ScannerGainMatrix StaticOf(const ScannerGeometryParams& p) {
  auto g = BuildScannerGeometry(p);
  EXPECT_TRUE(g.ok()) << g.message();
  return g->modal.StaticGain();
}

double MaxAbsAsym(const Eigen::MatrixXd& m) { return (m - m.transpose()).cwiseAbs().maxCoeff(); }

TEST(RayleighRitz, TwoTermMatricesSymmetricPositiveDefinite) {
  const PiezoTubeParams pz;
  const double area = kPi * (pz.outer_radius_m * pz.outer_radius_m - pz.inner_radius_m * pz.inner_radius_m);
  const double ei = 0.25 * kPi * (std::pow(pz.outer_radius_m, 4) - std::pow(pz.inner_radius_m, 4)) / pz.s11_m2_per_n;
  const RayleighRitz2 rr = RayleighRitzLateral(pz.density_kg_m3 * area, pz.length_m, pz.end_mass_kg, ei, pz.b_lateral_kg_m_s);
  EXPECT_EQ(rr.M(0, 1), rr.M(1, 0));
  EXPECT_EQ(rr.K(0, 1), rr.K(1, 0));
  EXPECT_EQ(rr.C(0, 1), rr.C(1, 0));
  EXPECT_EQ(Eigen::LLT<Eigen::Matrix2d>(rr.M).info(), Eigen::Success);
  EXPECT_EQ(Eigen::LLT<Eigen::Matrix2d>(rr.K).info(), Eigen::Success);
  // K = EI [[4L, 6L^2], [6L^2, 12L^3]] (thesis Eq. 2.29): the bending energy of z^2, z^3.
  const double L = pz.length_m;
  EXPECT_NEAR(rr.K(0, 0), ei * 4 * L, 1e-12 * rr.K(0, 0));
  EXPECT_NEAR(rr.K(1, 1), ei * 12 * L * L * L, 1e-12 * rr.K(1, 1));
  // The first eigenvalue reproduces the tip-mass cantilever: w^2 ~ 3 EI / (L^3 (m0 + 0.24 m_tube)).
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix2d> es(rr.K, rr.M);
  const double mt = pz.density_kg_m3 * area * L;
  const double w_ref = std::sqrt(3 * ei / (L * L * L * (pz.end_mass_kg + 0.2357 * mt)));
  EXPECT_NEAR(std::sqrt(es.eigenvalues()(0)) / w_ref, 1.0, 2e-3);
}

TEST(RayleighRitz, AssembledCoupledMatricesSymmetricPositiveDefinite) {
  auto g = BuildScannerGeometry(ScannerGeometryParams{});
  ASSERT_TRUE(g.ok()) << g.message();
  for (const Eigen::MatrixXd* m : {&g->lateral_M, &g->lateral_K, &g->axial_M, &g->axial_K}) {
    EXPECT_LT(MaxAbsAsym(*m), 1e-12 * m->cwiseAbs().maxCoeff());
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(*m);
    EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  }
  // Damping is positive semi-definite.
  for (const Eigen::MatrixXd* c : {&g->lateral_C, &g->axial_C}) {
    Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(*c);
    EXPECT_GE(es.eigenvalues().minCoeff(), -1e-12 * es.eigenvalues().maxCoeff());
  }
}

TEST(Longitudinal, RootsSatisfyFrequencyEquation) {
  for (double mu : {1e-4, 0.0464, 0.5, 3.0, 40.0}) {
    const auto x = RodTipMassRoots(mu, 12);
    ASSERT_EQ(x.size(), 12u);
    for (int n = 0; n < 12; ++n) {
      EXPECT_NEAR(x[n] * std::tan(x[n]), mu, 1e-8 * std::max(1.0, mu)) << "mu " << mu << " n " << n;
      EXPECT_GE(x[n], n * kPi);
      EXPECT_LE(x[n], n * kPi + 0.5 * kPi);
      if (n) {
        EXPECT_GT(x[n], x[n - 1]);
      }
    }
  }
}

TEST(Longitudinal, LimitsQuarterWaveAndSpringMass) {
  const PiezoTubeParams pz;
  const double area = kPi * (pz.outer_radius_m * pz.outer_radius_m - pz.inner_radius_m * pz.inner_radius_m);
  const double L = pz.length_m, m_rod = pz.density_kg_m3 * area * L;
  const double c = 1.0 / std::sqrt(pz.density_kg_m3 * pz.s11_m2_per_n);
  // m0 -> 0: quarter-wave rod w_n = (2n - 1) pi c / (2 L).
  // (the first-order correction is -x_n / mu, mu = m_rod / m0).
  const auto light = RodTipMassRoots(m_rod / 1e-13, 5);
  for (int n = 0; n < 5; ++n) EXPECT_NEAR(light[n], (2 * n + 1) * kPi / 2, 1e-8);
  const auto none = RodTipMassRoots(std::numeric_limits<double>::infinity(), 3);
  EXPECT_DOUBLE_EQ(none[2], 5 * kPi / 2);
  // Heavy m0: spring-mass sqrt(k / m0), k = E A / L.
  const double k = area / (pz.s11_m2_per_n * L);
  const double m0 = 1000 * m_rod;
  const double w1 = RodTipMassRoots(m_rod / m0, 1)[0] * c / L;
  EXPECT_NEAR(w1 / std::sqrt(k / m0), 1.0, 2e-4);
  // Appendix A m0: Rayleigh's m0 + m_rod / 3 is within 0.1 %.
  const double wa = RodTipMassRoots(m_rod / pz.end_mass_kg, 1)[0] * c / L;
  EXPECT_NEAR(wa / std::sqrt(k / (pz.end_mass_kg + m_rod / 3)), 1.0, 1e-3);
}

TEST(ExtensionTube, BeamTipMassRootsLimits) {
  const auto free = BeamTipMassRoots(0.0, 3);
  ASSERT_EQ(free.size(), 3u);
  EXPECT_NEAR(free[0], 1.87510, 1e-4);
  EXPECT_NEAR(free[1], 4.69409, 1e-4);
  EXPECT_NEAR(free[2], 7.85476, 1e-4);
  // Heavy tip mass: w^2 = 3 EI / (L^3 (M + 0.236 m)), i.e. b^4 = 3 / (R + 0.236).
  const double R = 50.0;
  const double b = BeamTipMassRoots(R, 1)[0];
  EXPECT_NEAR(std::pow(b, 4) / (3.0 / (R + 0.2357)), 1.0, 1e-3);
  // Roots satisfy the frequency equation (thesis Eq. 2.35 form).
  for (double x : BeamTipMassRoots(1.3, 4)) {
    const double f = 1 + std::cos(x) * std::cosh(x) + 1.3 * x * (std::cos(x) * std::sinh(x) - std::sin(x) * std::cosh(x));
    EXPECT_NEAR(f / std::cosh(x), 0.0, 1e-10);
  }
}

TEST(Geometry, StaticBendingMatchesEndMomentFormula) {
  // Concentric tube: a voltage moment M at the piezo end and a rigid extension give
  // theta = M Lp / EI, x = M Lp^2 / (2 EI) + Lm theta; the two-term Ritz basis is exact here.
  const auto p = WithEccentricity(0, 0);
  auto g = BuildScannerGeometry(p);
  ASSERT_TRUE(g.ok());
  const auto G = g->modal.StaticGain();
  const double M = -g->section.moment_x_per_V[kVxPlus];
  const double ei = g->section.jxx_m4 / p.piezo.s11_m2_per_n;
  const double th = M * p.piezo.length_m / ei;
  EXPECT_NEAR(G(kOutThetaY, kVxPlus) / th, 1.0, 1e-9);
  EXPECT_NEAR(G(kOutX, kVxPlus) / (th * (0.5 * p.piezo.length_m + p.extension.length_m)), 1.0, 1e-9);
  // Free strain: z / Vz = -d31 Lp / (Ro - Ri), up to the truncated rod-mode series (< 0.2 %).
  const double z_ref = -p.piezo.d31_m_per_V * p.piezo.length_m / (p.piezo.outer_radius_m - p.piezo.inner_radius_m);
  EXPECT_NEAR(G(kOutZ, kVz) / z_ref, 1.0, 2e-3);
  // Each outer electrode drives a quarter of the wall in the opposite sense.
  EXPECT_NEAR(G(kOutZ, kVxPlus) / G(kOutZ, kVz), -0.25, 1e-6);
}

TEST(Eccentricity, ZeroGivesNoVzBending) {
  const auto G = StaticOf(WithEccentricity(0, 0));
  const double ref = std::fabs(G(kOutThetaY, kVxPlus));
  for (int o : {kOutX, kOutY, kOutThetaX, kOutThetaY})
    EXPECT_LT(std::fabs(G(o, kVz)), 1e-12 * (o == kOutX || o == kOutY ? std::fabs(G(kOutX, kVxPlus)) : ref)) << ScannerOutputName(o);
}

TEST(Eccentricity, CouplingGrowsWithEccentricity) {
  double prev = 0.0, at45 = 0.0, at9 = 0.0;
  for (double d : {1e-6, 2e-6, 4.5e-6, 9e-6, 20e-6}) {
    const auto G = StaticOf(WithEccentricity(d, 0));
    const double c = std::fabs(G(kOutThetaY, kVz));
    EXPECT_GT(c, prev) << "delta " << d;
    EXPECT_GT(std::fabs(G(kOutX, kVz)), 0.0);
    prev = c;
    if (d == 4.5e-6) at45 = c;
    if (d == 9e-6) at9 = c;
  }
  EXPECT_NEAR(at9 / at45, 2.0, 0.1);  // about linear in delta for delta << wall
  // The Vz-driven holder displacement points along the eccentricity (here 45 deg).
  const auto G = StaticOf(WithEccentricity(3e-6, 3e-6));
  EXPECT_NEAR(std::atan2(G(kOutY, kVz), G(kOutX, kVz)) * 180 / kPi, -135.0, 1.0);
}

TEST(Eccentricity, PrincipalAxesDifferFromXY) {
  const PiezoTubeParams pz;  // delta = (4.5, -0.1) um
  const TubeCrossSection cs = AnalyzeTubeCrossSection(pz, 4096);
  const double ecc_deg = std::atan2(pz.eccentricity_y_m, pz.eccentricity_x_m) * 180 / kPi;
  double ang = cs.principal_angle_rad * 180 / kPi;  // axis 1; the other is 90 deg away
  const double off = std::remainder(ang - ecc_deg, 90.0);
  EXPECT_NEAR(off, 0.0, 0.05);
  EXPECT_GT(std::fabs(std::remainder(ang, 90.0)), 1.0);  // not the X/Y axes
  EXPECT_NE(cs.jxy_m4, 0.0);
  // The centroid moves away from the bore: -delta Ri^2 / (Ro^2 - Ri^2) to first order.
  const double k = pz.inner_radius_m * pz.inner_radius_m / (pz.outer_radius_m * pz.outer_radius_m - pz.inner_radius_m * pz.inner_radius_m);
  EXPECT_NEAR(cs.centroid_x_m / (-pz.eccentricity_x_m * k), 1.0, 1e-3);
}

TEST(Electrodes, SymmetricXDriveGivesPureXBending) {
  ScannerStateSpaceOptions axes;
  axes.inputs = ScannerInputSet::kAxes;
  for (const auto& p : {WithEccentricity(0, 0), WithEccentricity(4.5e-6, 0)}) {
    auto g = BuildScannerGeometry(p);
    ASSERT_TRUE(g.ok());
    for (double f : {0.0, 150.0, 2000.0}) {
      const auto H = g->modal.Response(f, axes);  // input 0 = Vx (x+ = +Vx, x- = -Vx)
      const double x = std::abs(H(kOutX, 0)), th = std::abs(H(kOutThetaY, 0));
      EXPECT_GT(x, 0.0);
      EXPECT_LT(std::abs(H(kOutY, 0)), 1e-10 * x) << "f " << f;
      EXPECT_LT(std::abs(H(kOutThetaX, 0)), 1e-10 * th) << "f " << f;
      if (p.piezo.eccentricity_x_m == 0) {
        EXPECT_LT(std::abs(H(kOutZ, 0)), 1e-10 * x) << "f " << f;
      }
    }
  }
}

TEST(ModalPath, JsonRoundTrip) {
  auto g = BuildScannerGeometry(ScannerGeometryParams{});
  ASSERT_TRUE(g.ok());
  for (const ScannerModal& m : {ScannerModal::ThesisDefault(), g->modal}) {
    const Json j = Json::parse(m.ToJson().dump());
    auto back = ScannerModal::FromJson(j, "scanner");
    ASSERT_TRUE(back.ok()) << back.message();
    ASSERT_EQ(back->modes.size(), m.modes.size());
    for (size_t i = 0; i < m.modes.size(); ++i) {
      EXPECT_EQ(back->modes[i].label, m.modes[i].label);
      EXPECT_EQ(back->modes[i].kind, m.modes[i].kind);
      EXPECT_EQ(back->modes[i].f_hz, m.modes[i].f_hz);
      EXPECT_EQ(back->modes[i].zeta, m.modes[i].zeta);
      EXPECT_TRUE(back->modes[i].dc_gain == m.modes[i].dc_gain);
    }
  }
  auto gp = ScannerGeometryParams::FromJson(Json::parse(ScannerGeometryParams{}.ToJson().dump()), "geo");
  ASSERT_TRUE(gp.ok()) << gp.message();
  EXPECT_EQ(gp->piezo.eccentricity_x_m, PiezoTubeParams{}.eccentricity_x_m);
}

TEST(ModalPath, ThesisDefaultMatchesThesisNumbers) {
  const ScannerModal m = ScannerModal::ThesisDefault();
  ASSERT_TRUE(m.Validate().ok());
  const auto G = m.StaticGain();
  EXPECT_NEAR(G(kOutZ, kVz) * kHvAmplifierGain, 131e-9, 1e-15);                 // k_zp per control volt
  EXPECT_NEAR((G(kOutX, kVxPlus) - G(kOutX, kVxMinus)) * 200.0, 20e-6, 1e-12);  // +-20 um
  EXPECT_NEAR((G(kOutY, kVyPlus) - G(kOutY, kVyMinus)) * 200.0, 20e-6, 1e-12);
  EXPECT_NEAR(std::fabs(G(kOutThetaY, kVz) / G(kOutZ, kVz)) * 5e-6, 2e-5, 1e-12);  // thesis 3.3
  const int b1 = m.DominantMode(ScannerModeKind::kBending, kOutThetaY, kVz);
  const int l1 = m.DominantMode(ScannerModeKind::kLongitudinal, kOutZ, kVz);
  ASSERT_GE(b1, 0);
  ASSERT_GE(l1, 0);
  EXPECT_EQ(m.modes[b1].f_hz, 380.0);
  EXPECT_EQ(m.modes[l1].f_hz, 4600.0);
  // The bending resonance is visible from Vz (the coupling the feedback loop sees).
  const double peak = std::abs(m.Response(380.0)(kOutThetaY, kVz));
  EXPECT_GT(peak, 10.0 * std::fabs(G(kOutThetaY, kVz)));
}

TEST(ModalPath, StateSpaceMatchesModalResponse) {
  const ScannerModal m = ScannerModal::ThesisDefault();
  for (auto set : {ScannerInputSet::kElectrodes, ScannerInputSet::kAxes}) {
    ScannerStateSpaceOptions opt;
    opt.inputs = set;
    opt.volts_per_input = kHvAmplifierGain;
    auto ss = m.ToStateSpace(opt);
    ASSERT_TRUE(ss.ok()) << ss.message();
    EXPECT_EQ(ss->outputs(), kScannerOutputs);
    EXPECT_EQ(ss->inputs(), set == ScannerInputSet::kAxes ? 3 : 5);
    EXPECT_TRUE(ss->D.isZero());
    for (double f : {0.0, 50.0, 380.0, 4600.0, 15000.0}) {
      const Eigen::MatrixXcd h1 = ss->Response(signal::cd(0, TwoPi(f)));
      const Eigen::MatrixXcd h2 = m.Response(f, opt);
      EXPECT_LT((h1 - h2).cwiseAbs().maxCoeff(), 1e-9 * h2.cwiseAbs().maxCoeff()) << "f " << f;
    }
    // Stable, and the exact ZOH equivalent keeps the static gain.
    Eigen::EigenSolver<Eigen::MatrixXd> es(ss->A);
    EXPECT_LT(es.eigenvalues().real().maxCoeff(), 0.0);
    const auto d = signal::ZohDiscretize(*ss, 1.0 / 60000.0);
    const Eigen::MatrixXd n = Eigen::MatrixXd::Identity(d.states(), d.states()) - d.Ad;
    const Eigen::MatrixXd dc = d.C * n.lu().solve(d.B0 + d.B1) + d.D;
    const Eigen::MatrixXd dc_ref = m.StaticGain() * ScannerInputMap(set) * kHvAmplifierGain;
    EXPECT_LT((dc - dc_ref).cwiseAbs().maxCoeff(), 1e-8 * dc_ref.cwiseAbs().maxCoeff());
  }
}

TEST(ModalPath, ValidateNamesTheField) {
  ScannerModal m = ScannerModal::ThesisDefault();
  m.modes[2].f_hz = -5;
  EXPECT_NE(m.Validate().message().find("modes[2].f_hz"), std::string::npos) << m.Validate().message();
  m = ScannerModal::ThesisDefault();
  m.modes[1].zeta = -0.1;
  EXPECT_NE(m.Validate().message().find("modes[1].zeta"), std::string::npos);
  m = ScannerModal::ThesisDefault();
  m.modes[0].dc_gain(kOutZ, kVz) = std::nan("");
  EXPECT_NE(m.Validate().message().find("modes[0].dc_gain.z[4]"), std::string::npos) << m.Validate().message();
  EXPECT_FALSE(ScannerModal{}.Validate().ok());

  Json j = ScannerModal::ThesisDefault().ToJson();
  j["modes"][0]["bogus"] = 1;
  auto r = ScannerModal::FromJson(j, "scanner");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("scanner.modes[0].bogus"), std::string::npos) << r.message();
  j = ScannerModal::ThesisDefault().ToJson();
  j["modes"][3]["dc_gain"]["x"] = {1e-9, 2e-9};
  r = ScannerModal::FromJson(j, "scanner");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("scanner.modes[3].dc_gain.x"), std::string::npos) << r.message();
  j = ScannerModal::ThesisDefault().ToJson();
  j["modes"][0]["kind"] = "torsion";
  EXPECT_NE(ScannerModal::FromJson(j, "scanner").message().find("modes[0].kind"), std::string::npos);

  ScannerGeometryParams g;
  g.piezo.inner_radius_m = 7e-3;
  EXPECT_NE(g.Validate().message().find("piezo.inner_radius_m"), std::string::npos) << g.Validate().message();
  g = ScannerGeometryParams{};
  g.piezo.eccentricity_x_m = 0.5e-3;
  EXPECT_NE(g.Validate().message().find("eccentricity_x_m"), std::string::npos);
  g = ScannerGeometryParams{};
  g.section_points = 1001;
  EXPECT_NE(g.Validate().message().find("section_points"), std::string::npos);
  g = ScannerGeometryParams{};
  g.extension.tip_mass_kg = -1;
  EXPECT_NE(g.Validate().message().find("extension.tip_mass_kg"), std::string::npos);
  auto gj = ScannerGeometryParams::FromJson(Json{{"piezo", {{"lenght_m", 0.04}}}}, "geo");
  ASSERT_FALSE(gj.ok());
  EXPECT_NE(gj.message().find("geo.piezo.lenght_m"), std::string::npos) << gj.message();
}

TEST(Geometry, PredictedModesAsDocumented) {
  // The header's explanation: the Appendix A masses as printed put the first modes 2.5-3x below
  // the measurements; masses ten times smaller bring them within 20 %.
  auto first = [](const ScannerModal& m, ScannerModeKind k) {
    double f = 1e30;
    for (const auto& md : m.modes)
      if (md.kind == k) f = std::min(f, md.f_hz);
    return f;
  };
  auto as_printed = BuildScannerGeometry(ScannerGeometryParams{});
  ASSERT_TRUE(as_printed.ok());
  EXPECT_LT(first(as_printed->modal, ScannerModeKind::kBending), 380.0 / 2.0);
  EXPECT_LT(first(as_printed->modal, ScannerModeKind::kLongitudinal), 4600.0 / 2.0);
  ScannerGeometryParams light;
  light.piezo.end_mass_kg *= 0.1;
  light.extension.tip_mass_kg *= 0.1;
  auto scaled = BuildScannerGeometry(light);
  ASSERT_TRUE(scaled.ok());
  EXPECT_NEAR(first(scaled->modal, ScannerModeKind::kBending) / 380.0, 1.0, 0.2);
  EXPECT_NEAR(first(scaled->modal, ScannerModeKind::kLongitudinal) / 4600.0, 1.0, 0.1);
  // The x and y bending frequencies split by far less than the 160 Hz to the 540 Hz peak.
  const auto& md = as_printed->modal.modes;
  EXPECT_LT(std::fabs(md[1].f_hz - md[0].f_hz), 1.0);
}

}  // namespace
}  // namespace afm::physics
