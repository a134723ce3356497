// Threshold tests of the thesis reproduction (issue 4, "Reproduce the thesis"), on the quick
// variant of the same library calls `afm reproduce` makes (few short lines, 30 s creep record).
#include <gtest/gtest.h>

#include <cmath>
#include <set>

#include "afm/physics/profile.hpp"
#include "afm/scan/reproduce.hpp"

namespace {

using namespace afm::scan;

// One quick reproduction shared by the tests (the experiments dominate the run time).
const Reproduction& Quick() {
  static const Reproduction r = [] {
    ReproduceOptions o;
    o.quick = true;
    auto res = Reproduce(o);
    EXPECT_TRUE(res.ok()) << res.message();
    return res.ok() ? std::move(*res) : Reproduction{};
  }();
  return r;
}

const ReproRow& RowOrDie(const std::string& id) {
  const ReproRow* r = Quick().Find(id);
  if (r == nullptr) {
    ADD_FAILURE() << "row " << id << " missing";
    static ReproRow none;
    none.ours = NAN;
    return none;
  }
  return *r;
}

// The identification recovers the plant's characteristics (the test may know the truth; the
// experiments never read it): thesis-rig's 380 Hz / 430 Hz pair and 0.3 V/V DC gain, the 6 dB
// I gain of the model analysis (719.8 1/s with no computation delay, docs/controllers.md).
TEST(Reproduction, PlantIdentificationRecoversTheFirstModeAndTheIGain) {
  auto prof = afm::physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(prof.ok());
  PlantIdOptions o;
  o.record_samples = 1 << 20;
  auto id = IdentifyPlant(*prof, o);
  ASSERT_TRUE(id.ok()) << id.message();
  EXPECT_NEAR(id->ch.dc_gain_V_per_V, 0.3, 0.3 * 0.03);
  EXPECT_NEAR(id->ch.f_r1_hz, 380.0, 380.0 * 0.02);
  EXPECT_NEAR(id->ch.f_z1_hz, 430.0, 430.0 * 0.02);
  EXPECT_NEAR(id->ch.zeta_r1, 0.02, 0.01);
  EXPECT_NEAR(id->ki_6db, 719.8, 719.8 * 0.05);
  EXPECT_GT(id->ki_bisection, id->ki_6db);  // 6.5's bisection allows less than 6 dB (thesis-rig: 3.2 dB)
}

// Creep identified on thesis-rig-creep from a 30 s step: the fast fraction of the thesis's
// 3rd-order model is 0.7752 (22.5 % creep); a 30 s record sees most of it.
TEST(Reproduction, CreepIdentificationRecoversTheFastFraction) {
  auto prof = afm::physics::LoadProfile("thesis-rig-creep");
  ASSERT_TRUE(prof.ok()) << prof.message();
  CreepIdOptions o;
  o.record_s = 30.0;
  auto id = IdentifyCreep(*prof, o);
  ASSERT_TRUE(id.ok()) << id.message();
  EXPECT_NEAR(id->model.FastGain(), 0.7752, 0.03);
  EXPECT_NEAR(id->dc_gain_V_per_V, 0.3, 0.3 * 0.05);
}

TEST(Reproduction, RaocAtLeast20TimesSmallerMaxErrorThanIAt30) { EXPECT_GE(RowOrDie("raoc_vs_i_30").ours, 20.0); }

TEST(Reproduction, RaocBetterThanIAt70) { EXPECT_GT(RowOrDie("raoc_vs_i_70").ours, 1.0); }

TEST(Reproduction, CreepCompensationReducesCreepAtLeast3Fold) {
  EXPECT_GE(RowOrDie("creep_530").ours, 3.0);
  EXPECT_GE(RowOrDie("creep_1590").ours, 3.0);
}

// Item 3: the I tuned by the whole 6.5 procedure (bisection gain, measured pull-off, scanned
// within its speed range) is better than the vendor-default PID on image height error and on
// maximum contact force. Also pinned: the measured pull-off (thesis -0.42 V), and that the same I
// at the thesis's 2 Hz, above our v_max, is worse on height (it loses contact).
TEST(Reproduction, TunedIBeatsVendorPidOnHeightErrorAndForce) {
  EXPECT_TRUE(RowOrDie("pid_vs_i").pass);
  EXPECT_GT(RowOrDie("pid_vs_i_height_ratio").ours, 1.0);
  EXPECT_GT(RowOrDie("pid_vs_i_force_ratio").ours, 2.0);
  EXPECT_EQ(RowOrDie("pid_vs_i_contact_losses").ours, 0.0);  // the vendor's large set-point keeps contact
  EXPECT_NEAR(RowOrDie("pid_vs_i_pull_off_V").ours, -0.42, 0.05);
  EXPECT_LT(RowOrDie("pid_vs_i_v_max").ours, 40.0);
  EXPECT_LT(RowOrDie("pid_vs_i_2hz_height_ratio").ours, 1.0);
}

TEST(Reproduction, FeedforwardHalvesTheRetraceError) { EXPECT_GE(RowOrDie("feedforward").ours, 2.0); }

TEST(Reproduction, VariableSpeedOverheadUnder2Percent) {
  const ReproRow& r = RowOrDie("variable_speed");
  EXPECT_LT(r.ours, 2.0);
  EXPECT_GT(r.ours, 0.0);  // the holds cost something
}

// Issue 13 (thesis 6.7): at the same mean speed the image (retrace, at the speed its trace's error
// sets) has at least 1.5 x lower maximum error than constant speed; adapting every pass from the
// pass before, on lines alike, settles at one speed and cannot do better than constant speed there.
TEST(Reproduction, VariableSpeedImageBeatsConstantSpeedAtTheSameMean) {
  EXPECT_GE(RowOrDie("variable_speed_error").ours, 1.5);
  EXPECT_NEAR(RowOrDie("variable_speed_error_per_pass").ours, 1.0, 0.05);
}

// Issue 13: the instrument's own 6.5 procedure on thesis-rig meets every criterion of row
// auto_tune_thesis_rig (resonance 2 %, zero 5 %, DC gain 5 %, pull-off 10 %, the |Su| bound met
// and broken at 1.1 x on the true plant, no contact loss, 1.5 x the vendor PID's height error).
TEST(Reproduction, AutoTuneOnThesisRigMeetsEveryCriterion) {
  EXPECT_LE(RowOrDie("auto_tune_thesis_rig").ours, 1.0);
  EXPECT_NEAR(RowOrDie("auto_tune_thesis_rig_ki").ours, 1000, 100);  // the identification's bisection gives 1001 1/s
}

// The tuning example: in the thesis's convention (2 x our integral gain, docs/tuning.md) the gain
// is the thesis's 4600 1/s within 15 % and v_min its 9.2 um/s within 20 %.
TEST(Reproduction, TuningExampleGainInTheThesisConvention) {
  EXPECT_NEAR(RowOrDie("tuning_example_ki").ours, 4600, 0.15 * 4600);
  EXPECT_NEAR(RowOrDie("tuning_example_v_min").ours, 9.2, 0.2 * 9.2);
}

TEST(Reproduction, JsonHasEveryRequiredRowWithItsFields) {
  const auto j = RowsToJson(Quick());
  std::set<std::string> ids;
  for (const auto& row : j) {
    for (const char* k : {"id", "quantity", "unit", "thesis", "ours", "threshold", "pass"}) EXPECT_TRUE(row.contains(k)) << k;
    ids.insert(row["id"].get<std::string>());
  }
  for (const char* id : {"raoc_vs_i_30", "raoc_vs_i_70", "creep_530", "creep_1590", "pid_vs_i", "feedforward", "variable_speed",
                         "tuning_example", "auto_tune_thesis_rig"})
    EXPECT_TRUE(ids.count(id)) << id;
}

}  // namespace
