// The modal plant's out-of-contact path (physics/air_path.hpp): the time-domain plant out of
// contact against the path's analytic response, in contact thesis-rig-air equals thesis-rig sample
// for sample, and the profile section's refusals name the field.
#include "afm/physics/air_path.hpp"

#include <gtest/gtest.h>

#include <cmath>

#include "afm/core/units.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

std::unique_ptr<Plant> Make(const std::string& name, double gap0_m, bool noise) {
  auto prof = LoadProfile(name);
  EXPECT_TRUE(prof.ok()) << prof.message();
  prof->modal.gap0_m = gap0_m;
  if (!noise) prof->modal.noise_rms_m = 0;
  auto p = CreatePlant(*prof, nullptr);
  EXPECT_TRUE(p.ok()) << p.message();
  return std::move(*p);
}

// |psd| response to a sine of Vz out of contact (steady state, lock-in over whole periods).
std::complex<double> SineResponse(Plant& p, double vz0, double amp, double f_hz) {
  (void)p.Preset(vz0, false);
  const double T = p.sample_period_s();
  const int per = static_cast<int>(std::llround(1.0 / (f_hz * T)));
  const double f = 1.0 / (per * T);  // a whole number of samples per period
  PlantInput in;
  PlantOutput o;
  std::complex<double> acc = 0;
  const int settle = static_cast<int>(std::ceil(3.0 / T)), n = 40 * per;
  for (int k = 0; k < settle + n; ++k) {
    // ZOH: u[k] held over [kT, (k+1)T); sample at (k+1)T.
    in.vz_V = vz0 + amp * std::sin(2 * kPi * f * k * T);
    p.Step(in, &o);
    if (k >= settle) acc += o.psd_V * std::exp(std::complex<double>(0, -2 * kPi * f * (k + 1) * T));
  }
  return acc * 2.0 / static_cast<double>(n) / amp;
}

}  // namespace

TEST(AirPath, OutOfContactTheTimeDomainPlantFollowsTheAnalyticPath) {
  auto p = Make("thesis-rig-air", 0.0, false);
  auto prof = LoadProfile("thesis-rig-air");
  ASSERT_TRUE(prof.ok());
  const AirPathParams& a = prof->modal.air;
  const double sm = prof->modal.psd_V_per_m(), kzp = prof->modal.k_zp_m_per_V;
  for (double f : {100.0, 375.0, 2000.0, 7500.0}) {  // whole numbers of samples per period
    const std::complex<double> got = SineResponse(*p, -2.0, 0.05, f);
    // ZOH of a sine: the held input is the sine times sinc(f T), half a sample late.
    const double x = kPi * f / 60000.0;
    const std::complex<double> want = AirPathResponse(a, sm, kzp, f) * (std::sin(x) / x) * std::exp(std::complex<double>(0, -x));
    EXPECT_NEAR(std::abs(got), std::abs(want), 0.01 * std::abs(want)) << f << " Hz";
  }
  // The numbers of the header: static tilt -2.7e-4 V/V, the 380 Hz peak 25 x that.
  EXPECT_NEAR(std::abs(AirPathResponse(a, sm, kzp, 1.0)), 2.74e-4, 0.02e-4);
  EXPECT_NEAR(std::abs(AirPathResponse(a, sm, kzp, 380.0)) / std::abs(AirPathResponse(a, sm, kzp, 1.0)), 25, 1.5);
}

TEST(AirPath, InContactThesisRigAirIsThesisRig) {
  auto a = Make("thesis-rig-air", 0.0, true), b = Make("thesis-rig", 0.0, true);
  a->Reset(5);
  b->Reset(5);
  PlantInput in;
  PlantOutput oa, ob;
  for (int k = 0; k < 60000; ++k) {
    in.vz_V = 0.3 * std::sin(2 * kPi * 37.0 * k / 60000.0) + 0.1;
    a->Step(in, &oa);
    b->Step(in, &ob);
    ASSERT_TRUE(oa.in_contact);
    ASSERT_EQ(oa.psd_V, ob.psd_V) << k;
  }
}

TEST(AirPath, WithoutTheSectionThePsdOutOfContactIsAsBefore) {
  auto p = Make("thesis-rig", 0.0, false);
  (void)p->Preset(-2.0, false);
  PlantInput in;
  PlantOutput o;
  for (int k = 0; k < 6000; ++k) {
    in.vz_V = -2.0 + 0.5 * std::sin(2 * kPi * 20.0 * k / 60000.0);  // far from G(s)'s 380 Hz mode: s stays < 0
    p->Step(in, &o);
    ASSERT_FALSE(o.in_contact);
    ASSERT_EQ(o.psd_V, 0.0);
  }
}

TEST(AirPath, RefusesBadFieldsNamingThem) {
  auto doc = Json::parse(EmbeddedProfiles().at("thesis-rig-air"), nullptr, true, true);
  Json bad = doc;
  bad["modal"]["air"]["bending_zeta"] = 3.0;
  auto p = ParseProfile(bad, "test");
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.message().find("modal.air.bending_zeta"), std::string::npos) << p.message();
  bad = doc;
  bad["modal"]["air"]["frequency"] = 380;
  p = ParseProfile(bad, "test");
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.message().find("air.frequency"), std::string::npos) << p.message();
}
