// Euler-Bernoulli cantilever (thesis 2.4, App. A, Ch. 3): roots of cos cosh + 1 = 0, the Appendix
// A frequencies/stiffnesses in both modulus conventions, modal mass and compliance sums, mode-shape
// boundary conditions, and the state space's static and base-excitation responses against closed
// beam formulas. Validate/FromJson errors name the field.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"
#include "afm/physics/cantilever.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

Cantilever Make(const std::string& name, int modes = 3) {
  auto p = BuiltInCantilever(name);
  EXPECT_TRUE(p.ok()) << p.message();
  CantileverParams q = *p;
  q.modes = modes;
  auto c = Cantilever::Create(q);
  EXPECT_TRUE(c.ok()) << c.message();
  return *c;
}

std::complex<double> Gain(const signal::StateSpace& ss, int out, int in, double f_hz) {
  return ss.Response(std::complex<double>(0.0, TwoPi(f_hz)))(out, in);
}

}  // namespace

TEST(EulerBernoulli, RootsMatchTabulatedValuesAndAsymptote) {
  // Tabulated to 15 digits (clamped-free beam).
  EXPECT_NEAR(EulerBernoulliRoot(1), 1.87510406871196, 1e-12);
  EXPECT_NEAR(EulerBernoulliRoot(2), 4.69409113297418, 1e-12);
  EXPECT_NEAR(EulerBernoulliRoot(3), 7.85475743823761, 1e-12);
  EXPECT_NEAR(EulerBernoulliRoot(4), 10.9955407348755, 1e-12);
  for (int n = 1; n <= 60; ++n) {
    const double x = EulerBernoulliRoot(n);
    // Residual of the frequency equation in its well-conditioned form cos x + 1/cosh x.
    EXPECT_LT(std::fabs(std::cos(x) + 1.0 / std::cosh(x)), 1e-13) << n;
    // Asymptote (2n - 1) pi / 2; the deviation decays like 2 e^-x.
    const double asym = (2 * n - 1) * kPi / 2.0;
    EXPECT_LT(std::fabs(x - asym), 2.5 * std::exp(-asym) + 1e-13) << n;
  }
  EXPECT_NEAR(EulerBernoulliRoot(12), 11.5 * kPi, 1e-12);
}

TEST(EulerBernoulli, ModeShapesSatisfyBoundaryConditionsAndOrthogonality) {
  for (int n : {1, 2, 3, 5, 10, 20, 40}) {
    ClampedFreeMode m(EulerBernoulliRoot(n));
    const double b = m.beta_l();
    EXPECT_NEAR(m.Phi(1.0), 1.0, 1e-12);
    EXPECT_NEAR(m.Phi(0.0), 0.0, 1e-12);
    EXPECT_NEAR(m.dPhi(0.0) / b, 0.0, 1e-12);
    // Free end: zero moment and shear, relative to the scale b^2, b^3 of those derivatives.
    EXPECT_NEAR(m.d2Phi(1.0) / (b * b), 0.0, 1e-9) << n;
    EXPECT_NEAR(m.d3Phi(1.0) / (b * b * b), 0.0, 1e-9) << n;
    EXPECT_LT(std::fabs(m.Phi(0.37)), 2.0) << n;  // no cosh blow-up
  }
  // Orthogonality by a fine midpoint rule.
  ClampedFreeMode a(EulerBernoulliRoot(2)), c(EulerBernoulliRoot(5));
  double s = 0.0, saa = 0.0;
  const int N = 200000;
  for (int k = 0; k < N; ++k) {
    const double x = (k + 0.5) / N;
    s += a.Phi(x) * c.Phi(x) / N;
    saa += a.Phi(x) * a.Phi(x) / N;
  }
  EXPECT_NEAR(s, 0.0, 1e-8);
  EXPECT_NEAR(saa, 0.25, 1e-8);  // tip-normalised: int phi^2 = 1/4
}

TEST(Cantilever, AppendixAPlateModulus) {
  const Cantilever c = Make("appendix_a");
  const double f1 = c.flexural_modes()[0].f_hz, k = c.static_stiffness_n_per_m();
  EXPECT_NEAR(f1, 11.5e3, 0.02 * 11.5e3);
  EXPECT_NEAR(k, 0.038, 0.02 * 0.038);
  // Closed form: w1 = 1.8751^2 sqrt(E I / ((1 - v^2) rho A L^4)).
  const double L = 350e-6, w = 35e-6, t = 1e-6, E = 169e9 / (1 - 0.09), rho = 2430;
  const double I = w * t * t * t / 12, A = w * t;
  const double f1_exact = std::pow(1.87510406871196, 2) * std::sqrt(E * I / (rho * A * std::pow(L, 4))) / (2 * kPi);
  EXPECT_NEAR(f1, f1_exact, 1e-9 * f1_exact);
  EXPECT_NEAR(k, 3 * E * I / (L * L * L), 1e-12 * k);
  // Higher modes scale with (b_i L)^2.
  EXPECT_NEAR(c.flexural_modes()[1].f_hz / f1, std::pow(4.69409113297418 / 1.87510406871196, 2), 1e-9);
}

TEST(Cantilever, AppendixAPlainModulus) {
  const Cantilever c = Make("appendix_a_plain");
  EXPECT_NEAR(c.flexural_modes()[0].f_hz, 11.0e3, 0.02 * 11.0e3);
  EXPECT_NEAR(c.static_stiffness_n_per_m(), 0.0345, 0.02 * 0.0345);
  // The two conventions differ by sqrt(1 - v^2) in frequency and (1 - v^2) in stiffness.
  const Cantilever p = Make("appendix_a");
  EXPECT_NEAR(c.flexural_modes()[0].f_hz / p.flexural_modes()[0].f_hz, std::sqrt(0.91), 1e-12);
  EXPECT_NEAR(c.static_stiffness_n_per_m() / p.static_stiffness_n_per_m(), 0.91, 1e-12);
}

TEST(Cantilever, OtherBuiltIns) {
  // Cantilever B: within the vendor's ranges of thesis 4.3 (10-17 kHz, 0.07-0.4 N/m).
  const Cantilever b = Make("b");
  EXPECT_GT(b.flexural_modes()[0].f_hz, 10e3);
  EXPECT_LT(b.flexural_modes()[0].f_hz, 17e3);
  EXPECT_GT(b.static_stiffness_n_per_m(), 0.07);
  EXPECT_LT(b.static_stiffness_n_per_m(), 0.4);
  // Ch. 3 piezoresistive calibration cantilever: f_c = 785 Hz (plate modulus), within 1 %.
  const Cantilever pz = Make("piezoresistive_ch3");
  EXPECT_NEAR(pz.flexural_modes()[0].f_hz, 785.0, 7.85);
  // Intro example: given 13 kHz and 0.2 N/m are reproduced exactly.
  const Cantilever in = Make("intro_si3n4");
  EXPECT_NEAR(in.flexural_modes()[0].f_hz, 13e3, 1e-6);
  EXPECT_NEAR(in.static_stiffness_n_per_m(), 0.2, 1e-12);
}

TEST(Cantilever, ModalMassAndStaticComplianceConverge) {
  const Cantilever c = Make("appendix_a", 40);
  const double m = c.mass_kg(), kc = c.static_stiffness_n_per_m();
  for (const auto& md : c.flexural_modes()) EXPECT_NEAR(md.modal_mass_kg, m / 4, 1e-9 * m) << md.beta_l;
  // k_1 = (1.8751^4 / 12) E'I/L^3 = 1.0302 kc
  EXPECT_NEAR(c.flexural_modes()[0].modal_stiffness_n_per_m / kc, std::pow(1.87510406871196, 4) / 12, 1e-9);
  double prev_err = 1.0;
  for (int n : {1, 2, 3, 5, 10, 20, 40}) {
    const Cantilever cn = Make("appendix_a", n);
    const double err = std::fabs(cn.ModalStaticCompliance() * kc - 1.0);
    EXPECT_LT(err, prev_err) << n;
    prev_err = err;
    // Tail ~ sum_{j>n} 12/(b_j L)^4 ~ (12 (2/pi)^4) / (6 (2n)^3): below 1.1x that bound.
    const double bound = 12.0 * std::pow(2.0 / kPi, 4) / (6.0 * std::pow(2.0 * n, 3));
    EXPECT_LT(err, 1.1 * bound + 1e-12) << n;
  }
  EXPECT_LT(prev_err, 1e-5);
}

TEST(Cantilever, SlopePerDeflection) {
  const Cantilever c = Make("appendix_a");
  const double L = 350e-6;
  EXPECT_NEAR(c.StaticSlopePerDeflection() * L, 1.5, 1e-12);
  // Mode 1: phi'(L) / phi(L) = 1.3765 / L.
  EXPECT_NEAR(c.ModalSlopePerDeflection(0) * L, 1.3765, 1e-4);
  // Spot at mid-length: static slope there = 3 (L x - x^2/2) / L^3 per deflection = 1.125/L.
  auto p = *BuiltInCantilever("appendix_a");
  p.spot_position = 0.5;
  EXPECT_NEAR(Cantilever::Create(p)->StaticSlopePerDeflection() * L, 1.125, 1e-12);
}

TEST(Cantilever, DampingDefaultsScaleAsDocumented) {
  const Cantilever c = Make("appendix_a", 3);
  const auto& m = c.flexural_modes();
  for (int i = 0; i < 3; ++i) {
    const double r = m[i].omega_rad_s / m[0].omega_rad_s;
    EXPECT_NEAR(m[i].zeta, 0.01 / r + 1e-4 * r, 1e-12) << i;
  }
  auto p = *BuiltInCantilever("appendix_a");
  p.damping.zeta = {0.02, 0.03, 0.04};
  const Cantilever e = *Cantilever::Create(p);
  EXPECT_NEAR(e.flexural_modes()[2].zeta, 0.04, 1e-12);
}

TEST(Cantilever, StateSpaceStaticGainsMatchBeamFormulas) {
  const Cantilever c = Make("appendix_a", 30);
  const signal::StateSpace ss = c.StateSpace();
  namespace io = cantilever_io;
  const double L = 350e-6, EI = c.flexural_rigidity_n_m2();
  const double f = 1e-3;  // Hz: quasi-static
  // Tip force: deflection L^3/(3 EI), slope L^2/(2 EI).
  EXPECT_NEAR(Gain(ss, io::kDeflection, io::kForce, f).real() * 3 * EI / (L * L * L), 1.0, 1e-5);
  EXPECT_NEAR(Gain(ss, io::kSlope, io::kForce, f).real() * 2 * EI / (L * L), 1.0, 2e-4);
  // Tip moment: deflection L^2/(2 EI) (Maxwell reciprocity), slope L/EI (converges slowly).
  EXPECT_NEAR(Gain(ss, io::kDeflection, io::kBendingMoment, f).real() * 2 * EI / (L * L), 1.0, 2e-4);
  EXPECT_NEAR(Gain(ss, io::kSlope, io::kBendingMoment, f).real() * EI / L, 1.0, 0.02);
  // Static base displacement or rotation: no relative deflection.
  EXPECT_NEAR(std::abs(Gain(ss, io::kDeflection, io::kBaseDisplacement, 0.0)), 0.0, 1e-9);
  EXPECT_NEAR(std::abs(Gain(ss, io::kDeflection, io::kBaseRotation, 0.0)), 0.0, 1e-12);
  // Quasi-static twist: theta = M_t L / (G J_t); into the PSD with k_xc.
  const double tw = L / (c.shear_modulus_pa() * c.torsion_constant_m4());
  EXPECT_NEAR(Gain(ss, io::kTwist, io::kTwistingMoment, f).real() / tw, 1.0, 1e-12);
  EXPECT_NEAR(Gain(ss, io::kPsdSlope, io::kTwistingMoment, f).real() / tw, c.params().twist_coupling, 1e-12);
  // Modal-force input i drives mode i with compliance 1/k_i at the tip.
  EXPECT_NEAR(Gain(ss, io::kDeflection, io::kModalForce0 + 1, f).real() * c.flexural_modes()[1].modal_stiffness_n_per_m, 1.0, 1e-9);
}

TEST(Cantilever, BaseExcitationIsAUniformInertialLoad) {
  // Low-frequency base motion u_b = U e^{jwt}: acceleration -w^2 U acts as the uniform load
  // -rho A a, so the relative tip deflection is w^2 U rho A L^4 / (8 E'I) (beam formula).
  const Cantilever c = Make("appendix_a", 20);
  const signal::StateSpace ss = c.StateSpace();
  const double L = 350e-6, f = 10.0, w = TwoPi(f);
  const double expect = w * w * c.mass_per_length_kg_per_m() * std::pow(L, 4) / (8 * c.flexural_rigidity_n_m2());
  const auto g = Gain(ss, cantilever_io::kDeflection, cantilever_io::kBaseDisplacement, f);
  EXPECT_NEAR(g.real() / expect, 1.0, 1e-3);
  // Far above the modes kept, the tip stays in place: the feedthrough -sum phi_i(1) int phi_i /
  // int phi_i^2 -> -1 as the modal expansion of a rigid translation converges (like 1/n at the tip).
  const double e20 = std::fabs(ss.D(cantilever_io::kDeflection, cantilever_io::kBaseDisplacement) + 1.0);
  const double e40 = std::fabs(Make("appendix_a", 40).StateSpace().D(cantilever_io::kDeflection, cantilever_io::kBaseDisplacement) + 1.0);
  EXPECT_LT(e20, 0.04);
  EXPECT_LT(e40, 0.55 * e20);
  // Thesis Ch. 3: the piezoresistive cantilever moves 0.1 of the scanner displacement at 200 Hz
  // (f_c = 785 Hz). The full (dynamic) beam model gives 0.109; the quasi-static beam 0.100.
  const Cantilever pz = Make("piezoresistive_ch3", 10);
  const double r = std::abs(Gain(pz.StateSpace(), cantilever_io::kDeflection, cantilever_io::kBaseDisplacement, 200.0));
  EXPECT_NEAR(r, 0.1, 0.012);
}

TEST(Cantilever, TorsionModesConvergeToStaticTwist) {
  auto p = *BuiltInCantilever("appendix_a");
  p.torsion_modes = 20;
  const Cantilever c = *Cantilever::Create(p);
  const double Lgj = p.length_m / (c.shear_modulus_pa() * c.torsion_constant_m4());
  double s = 0;
  for (int n = 1; n <= 20; ++n) s += 1.0 / c.Torsion(n).modal_stiffness_n_m_per_rad;
  EXPECT_NEAR(c.Torsion(1).modal_stiffness_n_m_per_rad * Lgj, kPi * kPi / 8, 1e-12);
  // Partial sum of the compliances: (8 / pi^2) sum_{n <= 20} 1/(2n - 1)^2 of the static twist.
  double partial = 0;
  for (int n = 1; n <= 20; ++n) partial += 8.0 / (kPi * kPi * (2 * n - 1) * (2 * n - 1));
  EXPECT_NEAR(s / Lgj, partial, 1e-12);
  EXPECT_NEAR(partial, 1.0, 0.011);
  const auto g = Gain(c.StateSpace(), cantilever_io::kTwist, cantilever_io::kTwistingMoment, 1e-3);
  EXPECT_NEAR(g.real() / Lgj, partial, 1e-9);
  // Twist is much faster than bending (thesis 2.4.2): first torsional mode >> first bending.
  EXPECT_GT(c.Torsion(1).f_hz, 10 * c.flexural_modes()[0].f_hz);
}

TEST(Cantilever, ThermalRms) {
  const Cantilever c = Make("appendix_a", 3);
  const double T = 295.0, kc = c.static_stiffness_n_per_m();
  EXPECT_NEAR(c.ThermalDeflectionRms(T), std::sqrt(kBoltzmann * T / kc), 1e-20);
  EXPECT_NEAR(c.ThermalDeflectionRms(T, 3 * kc), std::sqrt(kBoltzmann * T / (4 * kc)), 1e-20);
  EXPECT_NEAR(c.ModeThermalRms(0, T), std::sqrt(kBoltzmann * T / c.flexural_modes()[0].modal_stiffness_n_per_m), 1e-20);
}

TEST(Cantilever, ValidateAndJsonNameTheField) {
  CantileverParams p;
  p.length_m = -1;
  EXPECT_NE(p.Validate().message().find("length_m"), std::string::npos);
  p = CantileverParams();
  p.spot_position = 1.5;
  EXPECT_NE(p.Validate().message().find("spot_position"), std::string::npos);
  p = CantileverParams();
  p.given_f1_hz = 13e3;
  EXPECT_NE(p.Validate().message().find("given_stiffness_n_per_m"), std::string::npos);
  p = CantileverParams();
  p.damping.zeta = {0.1};
  EXPECT_NE(p.Validate().message().find("damping.zeta"), std::string::npos);

  auto bad = CantileverParams::FromJson(Json::parse(R"({"lenght_um": 300})"), "cantilever");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("lenght_um"), std::string::npos) << bad.message();
  bad = CantileverParams::FromJson(Json::parse(R"({"modes": 0})"), "cantilever");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("cantilever.modes"), std::string::npos) << bad.message();
  bad = CantileverParams::FromJson(Json::parse(R"({"damping": {"air_zeta": 0.1}})"), "c");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("c.damping.air_zeta"), std::string::npos) << bad.message();
  bad = CantileverParams::FromJson(Json::parse(R"({"builtin": "nope"})"), "c");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("c.builtin"), std::string::npos) << bad.message();

  auto good = CantileverParams::FromJson(
      Json::parse(R"({"builtin": "b", "modulus": "plain", "modes": 2, "damping": {"zeta": [0.01, 0.02]}})"), "c");
  ASSERT_TRUE(good.ok()) << good.message();
  EXPECT_EQ(good->convention, ModulusConvention::kPlain);
  EXPECT_NEAR(good->length_m, 450e-6, 1e-15);
  EXPECT_EQ(good->damping.zeta.size(), 2u);
}
