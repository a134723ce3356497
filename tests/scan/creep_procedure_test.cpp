// The creep procedure (scan/creep_procedure.hpp, thesis 5.2.3) in one process: what it identifies
// on thesis-rig-creep against the plant's creep (read here, by the test, from the profile; the
// procedure sees the PSD only), the filter it hands to the controller, and one test per stop
// reason. The instrument's numbers are compared with these by the system test
// Instrument.TuneCreepIdentifiesTheScannersCreepFromMeasurementsOnly.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "afm/physics/creep.hpp"
#include "afm/physics/profile.hpp"
#include "afm/scan/creep_procedure.hpp"

using namespace afm;

namespace {
std::string Dir(const std::string& name) {
  return std::filesystem::temp_directory_path().string() + "/afm-creep-procedure-" + name + "-" + std::to_string(::getpid());
}

Result<scan::Job> JobOn(const std::string& profile) {
  auto doc = ReadJsonFile(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  if (!doc.ok()) return doc.status();
  (*doc)["profile"] = profile;
  return scan::Job::FromJson(*doc);
}

// Short records for CI: 5 s of drift, a 5 s baseline, drift over the record at most the expected
// creep (17.3 s here; the defaults record 173 s, the thesis 3 min).
scan::CreepProcedureOptions Short() {
  scan::CreepProcedureOptions o;
  o.drift_hold_s = 5;
  o.baseline_s = 5;
  o.drift_budget = 1;
  o.min_record_s = 5;
  o.max_record_s = 30;
  return o;
}

Result<scan::CreepProcedureResult> RunCreep(const std::string& profile, const scan::CreepProcedureOptions& o, const std::string& name) {
  auto job = JobOn(profile);
  if (!job.ok()) return job.status();
  const std::string d = Dir(name);
  auto r = scan::RunCreepProcedure(*job, o, d);
  std::filesystem::remove_all(d);
  return r;
}
}  // namespace

// thesis-rig-creep: 6th-order creep with relaxation times 0.05-500 s and 25 % creep in all, and
// the thesis's 1.4 A/s drift. Over the record the identified model's step response follows the
// plant's within 0.3 % of the step (measured: 0.07 %) (the identifier's form differs from the plant's, and creep
// slower than the record is not identifiable, so the comparison stops at the record's length);
// the drift estimate is the profile's rate within 5 % (measured 1.401 A/s); the result is a job option the job reader accepts.
TEST(CreepProcedure, IdentifiesTheScannersCreepFromThePsdOnly) {
  const scan::CreepProcedureOptions o = Short();
  auto r = RunCreep("thesis-rig-creep", o, "rig-creep");
  ASSERT_TRUE(r.ok()) << r.message();
  auto prof = physics::LoadProfile("thesis-rig-creep");
  ASSERT_TRUE(prof.ok());
  const physics::LtiCreepParams* truth = &prof->modal.creep;
  ASSERT_TRUE(truth->enabled());
  EXPECT_GE(r->chosen_order, o.min_order);
  EXPECT_LE(r->chosen_order, o.max_order);
  double worst = 0;
  for (double t = 0.05; t <= r->record_s; t *= 1.2) {
    // Both normalised to their value at the record's end (the identified DC gain is the record's end).
    const double g = r->model.StepResponse(t) / r->model.StepResponse(r->record_s);
    const double g0 = truth->StepResponse(t) / truth->StepResponse(r->record_s);
    worst = std::max(worst, std::fabs(g - g0));
  }
  EXPECT_LT(worst, 0.003) << "largest step-response difference over the record";
  // The profile's 1.4 A/s of apparent deflection.
  EXPECT_NEAR(r->drift_m_per_s, 1.4e-10, 0.05 * 1.4e-10);
  EXPECT_GE(r->measured_snr, o.min_snr);
  const Json job = scan::JobWithCreepCompensation(JobOn("thesis-rig-creep")->doc, *r, o.rolloff_hz);
  auto checked = scan::Job::FromJson(job);
  ASSERT_TRUE(checked.ok()) << checked.message();
  EXPECT_TRUE(checked->creep_compensation);
  EXPECT_LT(r->instrument_s, 60.0);
}

// thesis-rig has no creep: the step's response is flat after the scanner's dynamics, and the
// fitted creep is below the noise.
TEST(CreepProcedure, StopsWhenTheScannerShowsNoCreep) {
  auto r = RunCreep("thesis-rig", Short(), "no-creep");
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(r.message().find("SNR too low") != std::string::npos || r.message().find("creep model fit failed") != std::string::npos)
      << r.message();
}

TEST(CreepProcedure, StopsWhenTheDriftIsTooLarge) {
  scan::CreepProcedureOptions o = Short();
  o.drift_budget = 1e-4;  // the 1.4 A/s drift may move the PSD by 1e-4 of the creep only
  auto r = RunCreep("thesis-rig-creep", o, "drift");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("drift too large"), std::string::npos) << r.message();
}

TEST(CreepProcedure, StopsWhenTheStepLeavesTheZRange) {
  scan::CreepProcedureOptions o = Short();
  o.snr = 1000;
  o.creep_fraction = 0.01;
  auto r = RunCreep("thesis-rig-creep", o, "range");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("creep step out of the Z range"), std::string::npos) << r.message();
}

TEST(CreepProcedure, StopsWithoutContact) {
  auto doc = ReadJsonFile(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  ASSERT_TRUE(doc.ok());
  (*doc)["profile"] = "thesis-rig-creep";
  (*doc)["setpoint"]["psd_V"] = 9.5;  // more deflection than the Z range can press (thesis-rig: 0.3 V/V over 20 V)
  auto job = scan::Job::FromJson(*doc);
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string d = Dir("no-contact");
  auto r = scan::RunCreepProcedure(*job, Short(), d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("approach"), std::string::npos) << r.message();
}

TEST(CreepProcedure, RefusesOptionsOutOfRangeNamingTheField) {
  auto bad = [](const Json& j) {
    auto o = scan::CreepProcedureOptions::FromJson(j, "request.creep_options");
    return o.ok() ? std::string() : o.message();
  };
  EXPECT_NE(bad(Json{{"snr", 2}}).find("request.creep_options.snr"), std::string::npos);
  EXPECT_NE(bad(Json{{"min_order", 5}, {"max_order", 4}}).find("max_order"), std::string::npos);
  EXPECT_NE(bad(Json{{"min_record_s", 100}, {"max_record_s", 20}}).find("min_record_s"), std::string::npos);
  EXPECT_NE(bad(Json{{"bogus", 1}}).find("bogus"), std::string::npos);
  EXPECT_NE(bad(Json{{"drift_hold_s", NAN}}).find("drift_hold_s"), std::string::npos);
  EXPECT_EQ(bad(Json::object()), "");
}
