// The gain procedure (scan/auto_tune.hpp) in one process: its stop reasons. The numbers of a
// successful run are scored by reproduction row auto_tune_thesis_rig and compared with the
// instrument's by the system test TuneGainChoosesTheIGainFromMeasurementsOnly.
#include <gtest/gtest.h>

#include <filesystem>

#include "afm/scan/auto_tune.hpp"

using namespace afm;

namespace {
std::string Dir(const std::string& name) {
  return std::filesystem::temp_directory_path().string() + "/afm-auto-tune-" + name + "-" + std::to_string(::getpid());
}
}  // namespace

// A perturbation of 1.5 V RMS swings thesis-rig's deflection (0.3 V/V) past its -0.42 V pull-off.
TEST(GainProcedure, StopsWhenContactIsLostDuringTheExperiment) {
  auto job = scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string d = Dir("lost");
  auto r = scan::RunGainProcedure(*job, Json{{"amplitude_V", 1.5}, {"duration_s", 1.0}}, {}, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.message().find("contact lost during the experiment"), std::string::npos) << r.message();
}

TEST(GainProcedure, StopsWhenTheSnrIsTooLow) {
  auto job = scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string d = Dir("snr");
  auto r = scan::RunGainProcedure(*job, Json{{"amplitude_V", 1e-6}, {"duration_s", 0.5}}, {}, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("SNR too low"), std::string::npos) << r.message();
}

// Step 1 first (thesis 6.5: "in air: excite bending, find resonance w_r1"): on thesis-rig-air the
// air procedure's resonance is the bisection's w_r1 and its experiment counts in the instrument
// time; thesis-rig's PSD does not see the bending out of contact and the procedure stops there.
TEST(GainProcedure, StepOneInAirGivesTheBisectionsResonance) {
  Json doc = *ReadJsonFile(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  doc["profile"] = "thesis-rig-air";
  auto job = scan::Job::FromJson(doc);
  ASSERT_TRUE(job.ok()) << job.message();
  scan::GainProcedureOptions o;
  o.air = true;
  const std::string d = Dir("air");
  auto with = scan::RunGainProcedure(*job, Json::object(), o, d);
  auto without = scan::RunGainProcedure(*job, Json::object(), {}, d + "-no");
  std::filesystem::remove_all(d);
  std::filesystem::remove_all(d + "-no");
  ASSERT_TRUE(with.ok()) << with.message();
  ASSERT_TRUE(without.ok()) << without.message();
  const Json j = with->ToJson();
  ASSERT_TRUE(j.contains("air"));
  const double air_f = j["air"]["f_r1_hz"].get<double>();
  EXPECT_NEAR(air_f, 380, 0.02 * 380);
  EXPECT_EQ(with->inputs.f_r1_hz, air_f);
  EXPECT_EQ(j["inputs"]["f_r1_from"], "air");
  EXPECT_EQ(without->ToJson()["inputs"]["f_r1_from"], "frf");
  EXPECT_FALSE(without->ToJson().contains("air"));
  EXPECT_GT(with->instrument_s, without->instrument_s + 8.0);  // the 8 s air experiment
  EXPECT_LT(with->instrument_s, 60.0);
  auto rig = scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  ASSERT_TRUE(rig.ok());
  auto stop = scan::RunGainProcedure(*rig, Json::object(), o, d + "-rig");
  std::filesystem::remove_all(d + "-rig");
  ASSERT_FALSE(stop.ok());
  EXPECT_EQ(stop.message().rfind("air: ", 0), 0u) << stop.message();
}

// A physical instrument (appendix-a: Appendix A scanner, cantilever and Maugis-Dugdale contact):
// at the scan centre the PSD sees no bending in Z, and the first in-contact resonance is the
// scanner's 4.6 kHz extension mode (profiles/appendix-a.json). The procedure finds it, and the DC
// gain is the plant's optical sensitivity times its Z calibration (a stiff contact); the truth is
// read here from the plant's calibration, which the procedure never sees.
TEST(GainProcedure, PhysicalInstrumentFirstModeIsTheExtension) {
  Json j = {{"schema", "afm-job/1"},
            {"profile", "appendix-a"},
            {"sample", {{"builtin", "flat"}}},
            {"scan", {{"size_um", 2}, {"lines", 2}, {"pixels", 32}, {"speed_um_s", 2}, {"angle_deg", 0}}},
            {"setpoint", {{"psd_V", 0.1}}},
            {"engage", {{"start_gap_nm", 100}, {"speed_um_s", 2}, {"settle_s", 0.05}}},
            {"controller", {{"name", "i"}, {"params", {{"ki", 300}}}}},
            {"seed", 1}};
  auto job = scan::Job::FromJson(j);
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string d = Dir("physical");
  auto r = scan::RunGainProcedure(*job, Json::object(), {}, d);
  std::filesystem::remove_all(d);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_NEAR(r->modes.f_r1_hz, 4600, 0.02 * 4600);
  auto setup = scan::Configure(*job);
  ASSERT_TRUE(setup.ok());
  const double dc_truth = setup->plant->psd_V_per_m() * setup->plant->k_zp_m_per_V();
  EXPECT_NEAR(r->approach.slope, dc_truth, 0.05 * dc_truth);
  EXPECT_TRUE(r->approach.adhesion);
  EXPECT_GT(r->selection.ki_per_s, 0);
  EXPECT_LE(r->selection.w3db_hz, r->modes.f_r1_hz);
}
