// Threshold tests of the thesis reproduction (issue 4, "Reproduce the thesis"), on the quick
// variant of the same library calls `afm reproduce` makes (few short lines; the creep experiment in full).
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

// Creep identified on thesis-rig-creep as `afm reproduce` does (60 s drift hold, 180 s step
// record): the drift is the profile's 1.4 A/s (0.3 V / 131 nm x 1.4 A/s = 0.321 mV/s) within 1 %,
// and the 3rd-order model is an approximation of the plant's 6th-order creep (the test may know
// the truth): its fast fraction is above the plant's 0.75, since a 3-min record cannot see the
// creep slower than it (relaxation times up to 500 s), but within the thesis's 10-30 % creep range.
TEST(Reproduction, CreepIdentificationEstimatesTheDriftAndApproximatesTheCreep) {
  auto prof = afm::physics::LoadProfile("thesis-rig-creep");
  ASSERT_TRUE(prof.ok()) << prof.message();
  auto id = IdentifyCreep(*prof);
  ASSERT_TRUE(id.ok()) << id.message();
  const double drift = 1.4e-10 * 0.3 / 131e-9;
  EXPECT_NEAR(id->drift_V_per_s, drift, 0.01 * drift);
  EXPECT_EQ(id->model.order(), 3);
  EXPECT_GT(id->model.FastGain(), 0.75);
  EXPECT_LT(id->model.FastGain(), 0.9);
  EXPECT_NEAR(id->dc_gain_V_per_V, 0.3, 0.3 * 0.05);
  // The plant's own creep is not of the fitted form (issue 13): 6 poles; its drift is 1.4 A/s.
  EXPECT_EQ(prof->modal.creep.order(), 6);
  EXPECT_NEAR(prof->modal.drift.rate_V_per_s, drift, 1e-9);
}

TEST(Reproduction, RaocAtLeast20TimesSmallerMaxErrorThanIAt30) { EXPECT_GE(RowOrDie("raoc_vs_i_30").ours, 20.0); }

TEST(Reproduction, RaocBetterThanIAt70) { EXPECT_GT(RowOrDie("raoc_vs_i_70").ours, 1.0); }

// Issue 13: on the calibrated creep twin the identified 3rd-order filter reduces creep by 2 to 8
// times (thesis 3.54 and 3.44), not the 29x / 49x of a plant of the identifier's own form.
TEST(Reproduction, CreepCompensationReducesCreepBetween2And8Fold) {
  for (const char* id : {"creep_530", "creep_1590"}) {
    const ReproRow& r = RowOrDie(id);
    EXPECT_EQ(r.threshold, ">= 2 and <= 8") << id;
    EXPECT_TRUE(r.pass) << id << " " << r.ours;
    EXPECT_GE(r.ours, 2.0) << id;
    EXPECT_LE(r.ours, 8.0) << id;
  }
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
  // The same criteria with the thesis's open-loop FRF at the set-point (6.5 step 3).
  EXPECT_LE(RowOrDie("auto_tune_thesis_rig_open_loop").ours, 1.0);
  EXPECT_NEAR(RowOrDie("auto_tune_thesis_rig_open_loop_ki").ours, 1000, 100);
}

// Issue 13: the same procedure on the physical appendix-a (Maugis-Dugdale contact, the scanner's
// 4.6 kHz extension as the first in-contact mode) meets every criterion of row auto_tune_physical
// against truths the procedure never reads (the profile's mode, the converter-free FRF, the
// plant's calibration, the force curve of its contact law).
TEST(Reproduction, AutoTuneOnAppendixAMeetsEveryCriterion) {
  EXPECT_LE(RowOrDie("auto_tune_physical").ours, 1.0);
  EXPECT_GT(RowOrDie("auto_tune_physical_ki").ours, 0.0);
  EXPECT_GE(RowOrDie("auto_tune_physical_height_ratio").ours, 1.5);
}

// The tuning example: in the thesis's convention (2 x our integral gain, docs/tuning.md) the gain
// is the thesis's 4600 1/s within 15 % and v_min its 9.2 um/s within 20 %.
TEST(Reproduction, TuningExampleGainInTheThesisConvention) {
  EXPECT_NEAR(RowOrDie("tuning_example_ki").ours, 4600, 0.15 * 4600);
  EXPECT_NEAR(RowOrDie("tuning_example_v_min").ours, 9.2, 0.2 * 9.2);
}

// Thesis Ch. 3 (issue 13's z_calibration_full_range): the cantilever's map within 1 % at full
// range, the conventional linear calibration 20-25 % off (tests/scan/zcal_procedure_test.cpp
// checks the whole range).
TEST(Reproduction, FullRangeZCalibrationBeatsTheConventionalOne) {
  EXPECT_LT(RowOrDie("z_calibration_full_range").ours, 1.0);
  const double conv = RowOrDie("z_calibration_conventional_full_range").ours;
  EXPECT_GE(conv, 20.0);
  EXPECT_LE(conv, 25.0);
  // The check with a 1500 nm step standard: the map reads it within 1 %, k_zp does not (thesis 5:
  // 1590 nm steps read 1495 nm, 6 %).
  EXPECT_LT(RowOrDie("z_calibration_step_standard_map").ours, 1.0);
  EXPECT_GT(RowOrDie("z_calibration_step_standard_conventional").ours, 3.0);
}

TEST(Reproduction, JsonHasEveryRequiredRowWithItsFields) {
  const auto j = RowsToJson(Quick());
  std::set<std::string> ids;
  for (const auto& row : j) {
    for (const char* k : {"id", "quantity", "unit", "thesis", "ours", "threshold", "pass"}) EXPECT_TRUE(row.contains(k)) << k;
    ids.insert(row["id"].get<std::string>());
  }
  for (const char* id : {"raoc_vs_i_30", "raoc_vs_i_70", "creep_530", "creep_1590", "pid_vs_i", "feedforward", "variable_speed",
                         "tuning_example", "auto_tune_thesis_rig", "auto_tune_thesis_rig_open_loop"})
    EXPECT_TRUE(ids.count(id)) << id;
}

}  // namespace
