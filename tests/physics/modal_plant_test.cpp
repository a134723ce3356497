// The linear modal plant and the thesis-rig profile (thesis 6.9.2): a sine sweep through the
// time-domain plant reproduces the exact ZOH discrete equivalent of the analytic transfer function
// (0.5 % / 0.5 deg up to 10 kHz), contact is lost below pull-off, the noise has the profile's RMS,
// creep has the thesis's fast-to-final ratio, and bad profiles are refused naming the field.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"

using namespace afm;
using namespace afm::physics;

namespace {
ModalPlantParams RigParams(bool noise) {
  auto p = LoadProfile("thesis-rig");
  EXPECT_TRUE(p.ok()) << p.message();
  ModalPlantParams m = p->modal;
  if (!noise) m.noise_rms_m = 0.0;
  return m;
}

// Steady-state complex gain of the plant from Vz to PSD at f (exact integer periods in N samples).
std::complex<double> MeasureGain(ModalPlant& plant, double f, double amp) {
  const double fs = 1.0 / plant.sample_period_s();
  const int settle = static_cast<int>(0.4 * fs), N = static_cast<int>(0.1 * fs);
  plant.Reset(1);
  plant.SetSteadyState(0.0, true);
  PlantInput in;
  PlantOutput out;
  std::complex<double> acc = 0;
  for (int k = 0; k < settle + N; ++k) {
    const double ph = TwoPi(f) * k / fs;
    in.vz_V = amp * std::sin(ph);
    plant.Step(in, &out);
    if (k >= settle) acc += out.psd_V * std::exp(std::complex<double>(0, -ph));
  }
  // u = amp sin = amp Im e^{j ph}; y = Im(H amp e^{j ph}) -> sum y e^{-j ph} = N amp H / (2j).
  return acc * std::complex<double>(0, 2) / (amp * N);
}
}  // namespace

TEST(ThesisRig, ProfileIsTenthOrderRelativeDegreeSix) {
  auto p = LoadProfile("thesis-rig");
  ASSERT_TRUE(p.ok()) << p.message();
  EXPECT_EQ(p->kind, "modal");
  EXPECT_EQ(p->modal.tf.order(), 10);
  EXPECT_EQ(p->modal.tf.relative_degree(), 6);
  // PSD sensitivity in contact = gain / k_zp = 0.3 / 131 nm = 2.29 mV/nm.
  EXPECT_NEAR(p->modal.psd_V_per_m() * 1e-9 * 1e3, 2.29, 0.005);
}

TEST(ThesisRig, SineSweepMatchesExactDiscreteEquivalent) {
  const ModalPlantParams m = RigParams(false);
  auto plant = ModalPlant::Create(m);
  ASSERT_TRUE(plant.ok()) << plant.message();
  auto ss = m.tf.ToStateSpace();
  auto d = signal::ZohDiscretize(*ss, 1.0 / m.sample_rate_hz);
  for (double f : {10.0, 100.0, 200.0, 380.0, 430.0, 1000.0, 2000.0, 3400.0, 3800.0, 5000.0, 8000.0, 10000.0}) {
    const auto meas = MeasureGain(**plant, f, 0.01);
    // Step(u[k]) returns y at t_{k+1}: the response is z Hd(z).
    const auto ref = d.Response(f)(0, 0) * std::exp(std::complex<double>(0, TwoPi(f) / m.sample_rate_hz));
    EXPECT_NEAR(std::abs(meas) / std::abs(ref), 1.0, 0.005) << f << " Hz";
    EXPECT_NEAR(std::arg(meas / ref) * 180 / kPi, 0.0, 0.5) << f << " Hz";
  }
}

TEST(ThesisRig, ContactLostBelowPullOffAndRegainedAtZeroForce) {
  ModalPlantParams m = RigParams(false);
  auto plant = ModalPlant::Create(m);
  ASSERT_TRUE(plant.ok());
  ModalPlant& pl = **plant;
  pl.Reset(0);
  pl.SetSteadyState(0.0, true);
  PlantInput in;
  PlantOutput out;
  // Retract slowly: deflection follows 0.3 V/V until it falls below -0.42 V, then zero.
  bool lost = false;
  double last_in_contact = 0;
  for (int k = 0; k < 60000; ++k) {
    in.vz_V = -2.0 * k / 60000.0;
    pl.Step(in, &out);
    if (out.in_contact) last_in_contact = out.psd_V;
    if (!out.in_contact && !lost) {
      lost = true;
      EXPECT_NEAR(in.vz_V, -0.42 / 0.3, 0.01);
    }
  }
  ASSERT_TRUE(lost);
  EXPECT_NEAR(last_in_contact, -0.42, 0.01);
  EXPECT_EQ(out.psd_V, 0.0);
  // Approach again: contact returns at zero deflection (Vz = 0).
  bool regained = false;
  for (int k = 0; k < 120000 && !regained; ++k) {
    in.vz_V = -2.0 + 4.0 * k / 120000.0;
    pl.Step(in, &out);
    if (out.in_contact) {
      regained = true;
      EXPECT_NEAR(in.vz_V, 0.0, 0.01);
    }
  }
  EXPECT_TRUE(regained);
}

TEST(ThesisRig, NoiseHasTheProfileRms) {
  ModalPlantParams m = RigParams(true);
  auto plant = ModalPlant::Create(m);
  ASSERT_TRUE(plant.ok());
  (*plant)->SetSteadyState(0.0, true);
  PlantInput in;
  PlantOutput out;
  double s2 = 0;
  const int n = 600000;  // 10 s; the 10 kHz band gives ~2e5 independent samples
  for (int k = 0; k < n; ++k) {
    (*plant)->Step(in, &out);
    const double n_m = out.psd_V / (*plant)->psd_V_per_m();  // measured deflection noise
    s2 += n_m * n_m;
  }
  const double rms_A = std::sqrt(s2 / n) * 1e10;
  EXPECT_NEAR(rms_A, 0.33, 0.33 * 0.01);
}

TEST(ModalPlant, CreepFastToFinalRatio) {
  ModalPlantParams m = RigParams(false);
  m.creep = LtiCreepParams();  // the thesis 3rd-order fit
  auto plant = ModalPlant::Create(m);
  ASSERT_TRUE(plant.ok()) << plant.message();
  PlantInput in;
  PlantOutput out;
  in.vz_V = 1.0;
  double at_10ms = 0;
  for (int k = 0; k < 600; ++k) (*plant)->Step(in, &out);
  at_10ms = out.z_m;
  // Fast gain = prod(wp/wz) = 0.775 (thesis 4.9); 10 ms is past the fast dynamics and short of
  // the 1.59 Hz creep pole (1 % of its time constant).
  const double fast = (3.98 / 4.48) * (79.57 / 84.79) * (1.59 / 1.71);
  EXPECT_NEAR(at_10ms / 131e-9, fast, 0.01);
  for (int k = 0; k < 60000 * 60; ++k) (*plant)->Step(in, &out);  // one minute
  EXPECT_GT(out.z_m / 131e-9, 0.95);
}

TEST(ModalPlant, BadProfilesAreRefusedNamingTheField) {
  auto doc = Json::parse(EmbeddedProfiles().at("thesis-rig"), nullptr, true, true);
  {
    Json j = doc;
    j["modal"]["k_zp_nm_per_V"] = -3;
    auto p = ParseProfile(j, "p");
    ASSERT_FALSE(p.ok());
    EXPECT_NE(p.message().find("p.modal.k_zp_nm_per_V"), std::string::npos) << p.message();
  }
  {
    Json j = doc;
    j["modal"]["transfer_function"]["poles"][0].erase("f_hz");
    auto p = ParseProfile(j, "p");
    ASSERT_FALSE(p.ok());
    EXPECT_NE(p.message().find("poles[0].f_hz"), std::string::npos) << p.message();
  }
  {
    Json j = doc;
    j["modal"]["noise_rms"] = 1;
    auto p = ParseProfile(j, "p");
    ASSERT_FALSE(p.ok());
    EXPECT_NE(p.message().find("noise_rms"), std::string::npos) << p.message();
  }
  {
    Json j = doc;
    j["kind"] = "magic";
    EXPECT_FALSE(ParseProfile(j, "p").ok());
  }
  EXPECT_FALSE(LoadProfile("no-such-profile").ok());
}

// The drift section may state the rate as apparent deflection (thesis 4.9: 1.4 A/s), converted
// with the PSD sensitivity DC gain / k_zp (thesis-rig: 0.3 V / 131 nm), not both forms at once;
// in contact at constant Vz the PSD then ramps by that rate.
TEST(ModalPlant, DriftInAngstromPerSecondIsThePsdRate) {
  auto doc = Json::parse(EmbeddedProfiles().at("thesis-rig"), nullptr, true, true);
  Json j = doc;
  j["modal"]["noise_rms_A"] = 0.0;
  j["modal"]["drift"] = {{"rate_A_per_s", 1.4}};
  auto p = ParseProfile(j, "p");
  ASSERT_TRUE(p.ok()) << p.message();
  const double rate = 1.4e-10 * 0.3 / 131e-9;  // V/s
  EXPECT_NEAR(p->modal.drift.rate_V_per_s, rate, 1e-12);
  auto plant = ModalPlant::Create(p->modal);
  ASSERT_TRUE(plant.ok()) << plant.message();
  (*plant)->SetSteadyState(0.5, true);
  PlantInput in;
  PlantOutput out;
  in.vz_V = 0.5;
  (*plant)->Step(in, &out);
  const double y0 = out.psd_V;
  for (int k = 1; k < 60000; ++k) (*plant)->Step(in, &out);  // one second later
  EXPECT_NEAR(out.psd_V - y0, rate * (60000 - 1) / 60000.0, 1e-3 * rate);
  j["modal"]["drift"] = {{"rate_A_per_s", 1.4}, {"rate_V_per_s", 1e-3}};
  auto both = ParseProfile(j, "p");
  ASSERT_FALSE(both.ok());
  EXPECT_NE(both.message().find("rate_A_per_s"), std::string::npos) << both.message();
}
