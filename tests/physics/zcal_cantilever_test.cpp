// The full-range calibration cantilever (physics/zcal_cantilever.hpp, thesis Ch. 3): the
// accelerometer law (3.2), gravity and the flip, the noise of the design example (3.13), and the
// modal plant's channel.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "afm/core/units.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/zcal_cantilever.hpp"
#include "afm/signal/spectra.hpp"

using namespace afm;
using physics::ZCalCantilever;
using physics::ZCalCantileverParams;

namespace {
constexpr double kFs = 60000.0;

// Amplitude of the f_hz component of v over whole periods (least squares on sin and cos).
double Amplitude(const std::vector<double>& v, double f_hz, size_t from) {
  double ss = 0, sc = 0, n = 0;
  for (size_t k = from; k < v.size(); ++k) {
    const double ph = TwoPi(f_hz) * static_cast<double>(k) / kFs;
    ss += v[k] * std::sin(ph);
    sc += v[k] * std::cos(ph);
    n += 1;
  }
  return 2.0 * std::hypot(ss, sc) / n;
}
}  // namespace

// (3.1)-(3.2): for z_p = A sin(w t) the deflection's amplitude is A (w/w_c)^2 / |1 - (w/w_c)^2 +
// j (w/w_c) / Q|, which tends to A (w/w_c)^2 for w << w_c; at the thesis's 200 Hz with
// f_c = 785 Hz and Q = 5, 0.0694 A.
TEST(ZCalCantilever, FollowsTheAccelerometerLaw) {
  ZCalCantileverParams p;
  p.noise_m_per_sqrt_hz = 0;
  for (double f : {20.0, 200.0}) {
    auto c = ZCalCantilever::Create(p, 1.0 / kFs);
    ASSERT_TRUE(c.ok()) << c.message();
    const double A = 1e-6;
    std::vector<double> v;
    for (int k = 0; k < static_cast<int>(kFs); ++k) v.push_back(c->Step(A * std::sin(TwoPi(f) * k / kFs)));
    const double r = f / p.f_c_hz;
    const double expect = A * r * r / std::hypot(1 - r * r, r / p.q);
    EXPECT_NEAR(Amplitude(v, f, v.size() / 2) / p.sensitivity_V_per_m, expect, 0.01 * expect) << f << " Hz";
    if (f == 200.0) EXPECT_NEAR(expect / A, 0.0694, 0.0005);
  }
}

// Gravity deflects the tip by -s g / w_c^2 (403 nm at 785 Hz): the flip (s -> -s) changes the
// output by 2 S g / w_c^2, from which S / w_c^2 (the acceleration sensitivity, 3.14) follows.
TEST(ZCalCantilever, GravityAndTheFlipGiveTheAccelerationSensitivity) {
  ZCalCantileverParams p;
  p.noise_m_per_sqrt_hz = 0;
  p.offset_V = 0.003;
  auto up = ZCalCantilever::Create(p, 1.0 / kFs);
  p.orientation = -1;
  auto down = ZCalCantilever::Create(p, 1.0 / kFs);
  ASSERT_TRUE(up.ok() && down.ok());
  up->SetSteadyState(2e-7);
  down->SetSteadyState(2e-7);
  const double vu = up->Step(2e-7), vd = down->Step(2e-7);
  const double w2 = std::pow(TwoPi(p.f_c_hz), 2);
  EXPECT_NEAR(up->deflection_m(), -ZCalCantileverParams::kGravity_m_s2 / w2, 1e-12);
  EXPECT_NEAR((vd - vu) / (2 * ZCalCantileverParams::kGravity_m_s2), p.sensitivity_V_per_m / w2, 1e-6 * p.sensitivity_V_per_m / w2);
}

// The design example's noise (3.13): 2.9 nm RMS of deflection in 100-400 Hz.
TEST(ZCalCantilever, NoiseOfTheDesignExample) {
  ZCalCantileverParams p;
  auto c = ZCalCantilever::Create(p, 1.0 / kFs);
  ASSERT_TRUE(c.ok());
  c->Reset(7);
  std::vector<double> v(static_cast<size_t>(20 * kFs));
  for (double& x : v) x = c->Step(0.0);
  const signal::Spectrum s = signal::WelchPsd(v.data(), v.size(), kFs, {});
  double band = 0;
  for (size_t i = 0; i < s.f_hz.size(); ++i)
    if (s.f_hz[i] >= 100 && s.f_hz[i] < 400) band += s.psd[i] * s.resolution_hz;
  EXPECT_NEAR(std::sqrt(band) / p.sensitivity_V_per_m, 2.9e-9, 0.1 * 2.9e-9);
}

TEST(ZCalCantilever, RefusesParametersOutOfRangeNamingTheField) {
  auto bad = [](const Json& j) {
    auto p = ZCalCantileverParams::FromJson(j, "plant.zcal");
    return p.ok() ? std::string() : p.message();
  };
  EXPECT_NE(bad(Json{{"orientation", 0.5}}).find("orientation"), std::string::npos);
  EXPECT_NE(bad(Json{{"q", 0}}).find("plant.zcal.q"), std::string::npos);
  EXPECT_NE(bad(Json{{"f_c_hz", NAN}}).find("f_c_hz"), std::string::npos);
  EXPECT_NE(bad(Json{{"extra", 1}}).find("extra"), std::string::npos);
  EXPECT_EQ(bad(Json::object()), "");
  ZCalCantileverParams p;
  p.f_c_hz = 40000;  // above the 30 kHz Nyquist frequency of 60 kHz
  EXPECT_FALSE(ZCalCantilever::Create(p, 1.0 / kFs).ok());
}

// The modal plant's channel: the cantilever's base moves with the scanner's z (z_m), so out of
// contact the bridge sees the scanner's 200 Hz motion as the accelerometer law says.
TEST(ZCalCantilever, ModalPlantChannelSeesTheScannersMotion) {
  auto prof = physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(prof.ok());
  physics::ModalPlantParams mp = prof->modal;
  mp.has_zcal = true;
  mp.zcal.noise_m_per_sqrt_hz = 0;
  mp.gap0_m = 5e-6;  // far from the sample
  auto plant = physics::ModalPlant::Create(mp, nullptr);
  ASSERT_TRUE(plant.ok()) << plant.message();
  (*plant)->Reset(1);
  physics::PlantInput in;
  physics::PlantOutput out;
  std::vector<double> v, z;
  for (int k = 0; k < static_cast<int>(kFs); ++k) {
    in.vz_V = 5.0 * std::sin(TwoPi(200.0) * k / kFs);
    (*plant)->Step(in, &out);
    ASSERT_FALSE(out.in_contact);
    v.push_back(out.zcal_V);
    z.push_back(out.z_m);
  }
  const double r = 200.0 / mp.zcal.f_c_hz;
  const double expect = Amplitude(z, 200, v.size() / 2) * r * r / std::hypot(1 - r * r, r / mp.zcal.q);
  EXPECT_NEAR(Amplitude(v, 200, v.size() / 2) / mp.zcal.sensitivity_V_per_m, expect, 0.01 * expect);
  // A profile without the section has no channel.
  auto plain = physics::ModalPlant::Create(prof->modal, nullptr);
  ASSERT_TRUE(plain.ok());
  (*plain)->Reset(1);
  (*plain)->Step(in, &out);
  EXPECT_EQ(out.zcal_V, 0.0);
}
