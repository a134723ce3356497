// The bending_psd effect (bending_psd.hpp): out of contact a Vz step rings in the PSD at the
// scanner's bending mode with the configured strength and damping; without the section there is
// no ring; the profile section is refused naming the field and range; the physical plant takes
// it through its effect list.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "afm/core/units.hpp"
#include "afm/physics/bending_psd.hpp"
#include "afm/physics/profile.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

// The thesis-rig modal profile, out of contact (gap0 1 um), no noise, plus `extra` sections.
Result<Profile> RigOutOfContact(const Json& extra) {
  auto base = LoadProfile("thesis-rig");
  if (!base.ok()) return base.status();
  Json doc = base->doc;
  doc["modal"]["gap0_nm"] = 1000.0;
  doc["modal"]["noise_rms_A"] = 0.0;
  for (auto it = extra.begin(); it != extra.end(); ++it) doc["modal"][it.key()] = it.value();
  return ParseProfile(doc, "test");
}

std::vector<double> StepResponse(const Profile& p, double vz_V, int n) {
  auto plant = CreatePlant(p);
  EXPECT_TRUE(plant.ok()) << plant.message();
  std::vector<double> y;
  PlantInput in;
  PlantOutput out;
  in.vz_V = vz_V;
  for (int k = 0; k < n; ++k) {
    (*plant)->Step(in, &out);
    EXPECT_FALSE(out.in_contact);
    y.push_back(out.psd_V);
  }
  return y;
}

}  // namespace

TEST(BendingPsd, VzStepRingsAtTheModeOutOfContact) {
  const double f = 380.0, zeta = 0.02, k = 0.01;
  auto p = RigOutOfContact(Json{{"bending_psd", {{"f_hz", f}, {"zeta", zeta}, {"strength_V_per_V", k}}}});
  ASSERT_TRUE(p.ok()) << p.message();
  const double fs = p->modal.sample_rate_hz, V0 = 1.0;
  const std::vector<double> y = StepResponse(*p, V0, static_cast<int>(0.5 * fs));
  const double off = p->modal.tf.offset;
  // Settled at the static tilt.
  EXPECT_NEAR(y.back() - off, k * V0, 1e-6 * k);
  // Peaks of the ring (local maxima of y - final): their spacing is the damped period, their
  // decay the damping (log decrement), the first one the overshoot of a 2nd-order step.
  std::vector<std::pair<double, double>> peaks;  // (t, excess)
  for (size_t i = 1; i + 1 < y.size(); ++i) {
    const double e = y[i] - off - k * V0;
    if (e > 0 && y[i] > y[i - 1] && y[i] >= y[i + 1]) peaks.push_back({(i + 1) / fs, e});
  }
  ASSERT_GE(peaks.size(), 6u);
  const double wd = TwoPi(f) * std::sqrt(1 - zeta * zeta);
  const double td = (peaks[5].first - peaks[0].first) / 5.0;
  EXPECT_NEAR(1.0 / td, wd / TwoPi(1.0), 0.01 * f);
  const double delta = std::log(peaks[0].second / peaks[5].second) / 5.0;
  const double zeta_est = delta / std::sqrt(TwoPi(1.0) * TwoPi(1.0) + delta * delta);
  EXPECT_NEAR(zeta_est, zeta, 0.05 * zeta);
  EXPECT_NEAR(peaks[0].second, k * V0 * std::exp(-zeta * kPi / std::sqrt(1 - zeta * zeta)), 0.02 * k);
}

TEST(BendingPsd, OffMeansNoRing) {
  auto p = RigOutOfContact(Json::object());
  ASSERT_TRUE(p.ok()) << p.message();
  const std::vector<double> y = StepResponse(*p, 1.0, 6000);
  for (double v : y) EXPECT_EQ(v, p->modal.tf.offset);  // the free cantilever: offset only
}

TEST(BendingPsd, ProfileRefusesNamingFieldAndRange) {
  auto p = RigOutOfContact(Json{{"bending_psd", {{"zeta", 2.0}}}});
  ASSERT_FALSE(p.ok());
  EXPECT_NE(p.message().find("modal.bending_psd.zeta"), std::string::npos) << p.message();
  EXPECT_NE(p.message().find("[0.0001, 1]"), std::string::npos) << p.message();
  auto u = RigOutOfContact(Json{{"bending_psd", {{"frequency", 380}}}});
  ASSERT_FALSE(u.ok());
  EXPECT_NE(u.message().find("bending_psd.frequency"), std::string::npos) << u.message();
  BendingPsdParams b;
  b.f_hz = 0.5;
  EXPECT_NE(b.Validate().message().find("f_hz = 0.5 out of range [1, 100000] Hz"), std::string::npos) << b.Validate().message();
}

TEST(BendingPsd, PhysicalPlantTakesItThroughItsEffectList) {
  auto base = LoadProfile("appendix-a");
  ASSERT_TRUE(base.ok());
  Json ph = base->doc["physical"];
  ph["gap0_nm"] = 1e4;
  ph["quantize"] = false;
  auto run = [&](const Json& phys) {
    auto pp = PhysicalPlantParams::FromJson(phys, "physical");
    EXPECT_TRUE(pp.ok()) << pp.message();
    auto plant = PhysicalPlant::Create(*pp);
    EXPECT_TRUE(plant.ok()) << plant.message();
    std::vector<double> y;
    PlantInput in;
    PlantOutput out;
    in.vz_V = 0.5;
    for (int k = 0; k < 3000; ++k) {
      (*plant)->Step(in, &out);
      y.push_back(out.psd_V);
    }
    return y;
  };
  const std::vector<double> off = run(ph);
  ph["bending_psd"] = {{"f_hz", 380.0}, {"zeta", 0.02}, {"strength_V_per_V", 0.01}};
  const std::vector<double> on = run(ph);
  // The difference is the effect alone: settles towards 0.005 V with a 380 Hz ring.
  double mx = 0;
  for (size_t i = 0; i < on.size(); ++i) mx = std::max(mx, on[i] - off[i]);
  EXPECT_GT(mx, 1.5 * 0.005);  // overshoot of a lightly damped step
  EXPECT_LT(mx, 2.0 * 0.005);
}
