// The effect model (effect.hpp): one field table drives validation and JSON (same ranges, the
// field named), the registry knows the built-in effects, and the physical plant's voltage
// nonlinearity branch runs through the effect modules and shows a hysteresis loop.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "afm/core/units.hpp"
#include "afm/physics/effect.hpp"
#include "afm/physics/hysteresis.hpp"
#include "afm/physics/physical_plant.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sensitivity.hpp"

using namespace afm;
using namespace afm::physics;

TEST(EffectFields, ValidateAndJsonShareTheRange) {
  SensitivityParams p;
  p.k2 = 2.0;
  const Status v = p.Validate();
  ASSERT_FALSE(v.ok());
  EXPECT_NE(v.message().find("k2 = 2 out of range [-1, 1]"), std::string::npos) << v.message();
  auto j = SensitivityParams::FromJson(Json{{"k2", 2.0}}, "sens");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("sens.k2"), std::string::npos) << j.message();
  EXPECT_NE(j.message().find("[-1, 1]"), std::string::npos) << j.message();
  // The table's defaults are the struct's; the documentation lists every field once.
  const Json doc = FieldsDoc(SensitivityParams::Fields());
  ASSERT_EQ(doc.size(), 5u);
  EXPECT_EQ(doc[0]["name"], "low_field_nm_per_v");
  EXPECT_NEAR(doc[0]["default"].get<double>(), 8.04, 1e-12);
  // JSON round trip through the table.
  auto back = SensitivityParams::FromJson(SensitivityParams().ToJson(), "sens");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_DOUBLE_EQ(back->k3, SensitivityParams().k3);
}

TEST(EffectRegistry, KnowsTheBuiltinEffects) {
  const auto& r = EffectRegistry::Get();
  for (const char* n : {"creep", "hysteresis", "sensitivity"}) {
    const EffectKind* k = r.Find(n);
    ASSERT_NE(k, nullptr) << n;
    EXPECT_EQ(k->site, EffectSite::kVoltage);
    EXPECT_FALSE(k->explains.empty());
  }
  EXPECT_TRUE(r.Find("creep")->lti);
  EXPECT_EQ(r.Find("no_such_effect"), nullptr);
}

// The creep module as an effect gives the plants' convention (output at the end of the hold).
TEST(EffectRegistry, CreepEffectIsTheCreepModule) {
  const EffectKind* k = EffectRegistry::Get().Find("creep");
  ASSERT_NE(k, nullptr);
  auto cfg = k->parse(Json{{"poles_hz", {1.59}}, {"zeros_hz", {1.71}}}, "creep");
  ASSERT_TRUE(cfg.ok()) << cfg.message();
  auto e = k->create(*cfg, 1e-3);
  ASSERT_TRUE(e.ok()) << e.message();
  auto c = LtiCreep::Create(LtiCreepParams{{1.59}, {1.71}}, 1e-3);
  ASSERT_TRUE(c.ok());
  for (int i = 0; i < 100; ++i) EXPECT_EQ((*e)->Step({1.0, false}), c->Advance(1.0));
}

namespace {

// z (m) over the last of two periods of a 10 Hz sine of `amp_V` control volts on Vz, out of
// contact, with the profile's physical section plus `extra` sections.
Loop ZLoop(const Json& extra, double amp_V) {
  auto prof = LoadProfile("appendix-a");
  EXPECT_TRUE(prof.ok()) << prof.message();
  Json ph = prof->doc["physical"];
  for (auto it = extra.begin(); it != extra.end(); ++it) ph[it.key()] = it.value();
  ph["gap0_nm"] = 1e5;  // far out of contact over the whole stroke
  ph["quantize"] = false;
  auto p = PhysicalPlantParams::FromJson(ph, "physical");
  EXPECT_TRUE(p.ok()) << p.message();
  auto plant = PhysicalPlant::Create(*p);
  EXPECT_TRUE(plant.ok()) << plant.message();
  const double fs = p->sample_rate_hz, f = 10.0;
  const int n = static_cast<int>(fs / f);
  Loop l;
  PlantInput in;
  PlantOutput out;
  for (int k = 0; k < 2 * n; ++k) {
    in.vz_V = amp_V * std::sin(TwoPi(f) * (k + 1) / fs - kPi / 2);  // from the minimum
    (*plant)->Step(in, &out);
    EXPECT_FALSE(out.in_contact);
    if (k >= n) {
      l.v.push_back(in.vz_V);
      l.out.push_back(out.z_m);
    }
  }
  return l;
}

}  // namespace

// Thesis 2.3.5 / 4.8: the Preisach reference hysteresis on the Vz electrode opens a loop of a few
// % of the stroke at 100 V (hysteresis.hpp: 3.6 %); the linear plant's loop is only the phase lag
// of its amplifier and scanner at 10 Hz.
TEST(PhysicalPlantEffects, HysteresisOnVzShowsALoop) {
  const Loop lin = ZLoop(Json::object(), 5.0);
  const Loop hys = ZLoop(Json{{"hysteresis", Json::object()}}, 5.0);
  auto ml = ComputeLoopMetrics(lin.v, lin.out);
  auto mh = ComputeLoopMetrics(hys.v, hys.out);
  ASSERT_TRUE(ml.ok()) << ml.message();
  ASSERT_TRUE(mh.ok()) << mh.message();
  EXPECT_LT(ml->relative_width, 0.01);
  EXPECT_GT(mh->relative_width, 0.02);
  EXPECT_LT(mh->relative_width, 0.08);
  // Normalised to unit small-signal gain: the stroke stays near the linear plant's.
  EXPECT_NEAR(mh->average_slope / ml->average_slope, 1.0, 0.25);
}

TEST(PhysicalPlantEffects, SensitivityStiffensTheStrokeAndSectionsAreChecked) {
  const Loop lin = ZLoop(Json::object(), 5.0);
  // v_ref 100 V (the 5 V control amplitude is 100 V at the electrode): k3 = 0.2 adds 20 % there.
  const Loop sen = ZLoop(Json{{"sensitivity", {{"v_ref_v", 100.0}, {"k3", 0.2}, {"k5", 0.0}}}}, 5.0);
  auto ml = ComputeLoopMetrics(lin.v, lin.out), ms = ComputeLoopMetrics(sen.v, sen.out);
  ASSERT_TRUE(ml.ok() && ms.ok());
  EXPECT_NEAR(ms->average_slope / ml->average_slope, 1.2, 0.05);
  auto prof = LoadProfile("appendix-a");
  ASSERT_TRUE(prof.ok());
  Json ph = prof->doc["physical"];
  ph["sensitivity"] = {{"k3", 20.0}};
  auto bad = PhysicalPlantParams::FromJson(ph, "physical");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("physical.sensitivity.k3"), std::string::npos) << bad.message();
  EXPECT_NE(bad.message().find("[-1, 10]"), std::string::npos) << bad.message();
}
