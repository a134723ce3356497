// A job's "auto_tune" (scan/job.hpp AutoTuneParams, scan/auto_tune.hpp TunedJob and
// AutoTuneInProcess): the field read and every hostile value refused naming it; the tuned job
// applies the selection (I gain, speed in [v_min, v_max]) and keeps the rest of the job; in one
// process the procedure's gain is RunGainProcedure's exactly, and the tuned scan keeps contact.
// The networked instrument's run of the same job: Instrument.AutoTuneJobTunesThenScansAsAfmSim.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "afm/scan/auto_tune.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;

namespace {
Json SmallSteps() {
  auto j = ReadJsonFile(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  EXPECT_TRUE(j.ok()) << j.message();
  return *j;
}
std::string Refusal(const Json& doc) {
  auto j = scan::Job::FromJson(doc);
  return j.ok() ? std::string("accepted") : j.message();
}
bool Has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
std::string Dir(const std::string& name) {
  return std::filesystem::temp_directory_path().string() + "/afm-auto-tune-job-" + name + "-" + std::to_string(::getpid());
}
}  // namespace

TEST(AutoTuneJob, ReadsTheFieldAndRefusesHostileValuesNamingThem) {
  Json d = SmallSteps();
  {
    auto j = scan::Job::FromJson(d);
    ASSERT_TRUE(j.ok());
    EXPECT_FALSE(j->auto_tune.enabled);  // absent: no tuning
  }
  d["auto_tune"] = true;
  auto on = scan::Job::FromJson(d);
  ASSERT_TRUE(on.ok()) << on.message();
  EXPECT_TRUE(on->auto_tune.enabled);
  EXPECT_EQ(on->auto_tune.delta, 0.4);
  EXPECT_TRUE(on->auto_tune.tuned_speed);
  EXPECT_EQ(on->auto_tune.speed_fraction, 0.5);
  d["auto_tune"] = Json{{"delta", 0.3}, {"speed", "job"}, {"speed_fraction", 0.25}, {"injection", {{"duration_s", 4}}}};
  auto obj = scan::Job::FromJson(d);
  ASSERT_TRUE(obj.ok()) << obj.message();
  EXPECT_TRUE(obj->auto_tune.enabled);
  EXPECT_EQ(obj->auto_tune.delta, 0.3);
  EXPECT_FALSE(obj->auto_tune.tuned_speed);
  EXPECT_EQ(obj->auto_tune.speed_fraction, 0.25);
  d["auto_tune"] = Json{{"enabled", false}};
  EXPECT_FALSE(scan::Job::FromJson(d)->auto_tune.enabled);
  // "air": 6.5 step 1 first; afm-scan's TUNE_GAIN request carries it.
  EXPECT_FALSE(obj->auto_tune.air);
  EXPECT_FALSE(scan::AutoTuneGainRequest(*obj).contains("air"));
  d["auto_tune"] = Json{{"air", true}};
  auto air = scan::Job::FromJson(d);
  ASSERT_TRUE(air.ok()) << air.message();
  EXPECT_TRUE(air->auto_tune.air);
  EXPECT_EQ(scan::AutoTuneGainRequest(*air)["air"], true);

  auto refused = [&](const Json& at, const std::string& field) {
    Json x = SmallSteps();
    x["auto_tune"] = at;
    const std::string why = Refusal(x);
    EXPECT_TRUE(Has(why, field)) << at.dump() << " -> " << why;
  };
  refused(Json{{"delta", 0}}, "job.auto_tune.delta");
  refused(Json{{"delta", 1e300}}, "job.auto_tune.delta");
  refused(Json{{"delta", "0.4"}}, "job.auto_tune.delta");
  refused(Json{{"speed", "fast"}}, "job.auto_tune.speed");
  refused(Json{{"speed_fraction", -1}}, "job.auto_tune.speed_fraction");
  refused(Json{{"speed_fraction", 2}}, "job.auto_tune.speed_fraction");
  refused(Json{{"setpoint", "smallest"}}, "job.auto_tune.setpoint");  // below the free baseline: not a job set-point
  refused(Json{{"injection", {{"duration_s", 1e9}}}}, "injection.duration_s");
  refused(Json{{"injection", {{"f_max_hz", 40000}}}}, "injection.f_max_hz");  // above Nyquist at 60 kHz
  refused(Json{{"injection", 7}}, "job.auto_tune.injection");
  refused(Json{{"typo", 1}}, "job.auto_tune.typo");
  refused(Json{{"air", 3}}, "job.auto_tune.air");
  refused(Json{{"air", "yes"}}, "job.auto_tune.air");
  refused("yes", "job.auto_tune: expected a boolean or an object");
  refused(Json::array(), "job.auto_tune");
  Json x = SmallSteps();
  x["auto_tune"] = true;
  x["interruption"] = "resume";  // every attempt tunes again: its lines would join another tuning's
  EXPECT_TRUE(Has(Refusal(x), "job.interruption")) << Refusal(x);
}

TEST(AutoTuneJob, TheTunedJobAppliesTheSelectionAndKeepsTheRest) {
  Json d = SmallSteps();
  d["auto_tune"] = true;
  d["options"]["feedforward"] = true;
  auto job = scan::Job::FromJson(d);
  ASSERT_TRUE(job.ok()) << job.message();
  const Json report{{"schema", "afm-gain/1"}, {"ki_per_s", 1234.5}, {"v_min_um_s", 3.0}, {"v_max_um_s", 20.0}};
  auto t = scan::TunedJob(*job, report);
  ASSERT_TRUE(t.ok()) << t.message();
  EXPECT_FALSE(t->auto_tune.enabled);
  EXPECT_FALSE(t->doc.contains("auto_tune"));
  EXPECT_EQ(t->controller, (Json{{"name", "i"}, {"params", {{"ki", 1234.5}}}}));
  EXPECT_DOUBLE_EQ(t->scan.trace_speed(), 10e-6);  // 0.5 v_max
  EXPECT_TRUE(t->feedforward);                     // the job's options wrap the tuned I
  EXPECT_EQ(t->EffectiveControllerSpec()["name"], "feedforward");
  EXPECT_EQ(t->EffectiveControllerSpec()["params"]["inner"], t->controller);
  EXPECT_EQ(t->setpoint.value, job->setpoint.value);
  EXPECT_EQ(t->seed, job->seed);
  EXPECT_EQ(t->auto_tune_report["schema"], "afm-auto-tune/1");
  EXPECT_EQ(t->auto_tune_report["procedure"], report);
  EXPECT_EQ(t->auto_tune_report["applied"]["speed_um_s"], 10.0);

  // The speed stays in [v_min, v_max] (6.26, 6.25), a line rate is replaced by it.
  d["auto_tune"] = Json{{"speed_fraction", 0.01}};
  d["scan"].erase("speed_um_s");
  d["scan"]["line_rate_hz"] = 1.0;
  auto slow = scan::TunedJob(*scan::Job::FromJson(d), report);
  ASSERT_TRUE(slow.ok()) << slow.message();
  EXPECT_DOUBLE_EQ(slow->scan.trace_speed(), 3e-6);
  EXPECT_FALSE(slow->doc["scan"].contains("line_rate_hz"));
  // "speed": "job" keeps the job's own.
  d["auto_tune"] = Json{{"speed", "job"}};
  auto own = scan::TunedJob(*scan::Job::FromJson(d), report);
  ASSERT_TRUE(own.ok()) << own.message();
  EXPECT_DOUBLE_EQ(own->scan.trace_speed(), 2 * 2e-6 * 1.0);

  // Reports that cannot be applied are refused with the reason.
  auto why = [&](const Json& r) {
    auto x = scan::TunedJob(*job, r);
    EXPECT_FALSE(x.ok());
    EXPECT_EQ(x.status().code(), StatusCode::kFailedPrecondition);
    return x.ok() ? std::string() : x.message();
  };
  EXPECT_TRUE(Has(why(Json{{"v_min_um_s", 3.0}, {"v_max_um_s", 20.0}}), "ki_per_s"));
  EXPECT_TRUE(Has(why(Json{{"ki_per_s", -1}, {"v_min_um_s", 3.0}, {"v_max_um_s", 20.0}}), "ki_per_s"));
  EXPECT_TRUE(Has(why(Json{{"ki_per_s", "1e3"}, {"v_min_um_s", 3.0}, {"v_max_um_s", 20.0}}), "ki_per_s"));
  EXPECT_TRUE(Has(why(Json{{"ki_per_s", 1e3}, {"v_min_um_s", 30.0}, {"v_max_um_s", 20.0}}), "no scan speed"));
  EXPECT_TRUE(Has(why(Json::array()), "ki_per_s"));
  // A speed the job schema refuses names the tuned job's field.
  auto fast = scan::TunedJob(*job, Json{{"ki_per_s", 1e3}, {"v_min_um_s", 3.0}, {"v_max_um_s", 1e300}});
  ASSERT_FALSE(fast.ok());
  EXPECT_TRUE(Has(fast.message(), "auto_tune: the tuned job: job.scan.speed_um_s")) << fast.message();
}

// On thesis-rig (truth 380 / 430 Hz, 0.3 V/V, known to the test only): the tuned gain is the one
// scan::RunGainProcedure selects, bit for bit, and the tuned scan keeps contact (6.5's aim: the
// largest gain with the |Su| margin, at a speed the loop follows).
TEST(AutoTuneJob, InOneProcessTheProcedureSelectsAndTheTunedScanKeepsContact) {
  Json d = SmallSteps();
  d["auto_tune"] = true;
  auto job = scan::Job::FromJson(d);
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string dir = Dir("inproc");
  auto tuned = scan::AutoTuneInProcess(*job, dir);
  ASSERT_TRUE(tuned.ok()) << tuned.message();
  auto base = scan::Job::FromJson(SmallSteps());
  auto g = scan::RunGainProcedure(*base, Json::object(), {}, dir + "/again");
  std::filesystem::remove_all(dir);
  ASSERT_TRUE(g.ok()) << g.message();
  EXPECT_EQ(tuned->controller["params"]["ki"].get<double>(), g->selection.ki_per_s);
  EXPECT_NEAR(tuned->auto_tune_report["procedure"]["frf"]["f_r1_hz"].get<double>(), 380, 0.02 * 380);
  EXPECT_LT(tuned->auto_tune_report["procedure"]["instrument_s"].get<double>(), 60);
  const double v = tuned->scan.trace_speed();
  EXPECT_GE(v, g->selection.v_min_m_s);
  EXPECT_LE(v, g->selection.v_max_m_s);
  auto s = scan::Configure(*tuned);
  ASSERT_TRUE(s.ok()) << s.message();
  auto r = scan::RunSim(*s);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->contact_losses, 0u);
  EXPECT_LT(std::fabs(r->steps[scan::kTrace].height_rel_error), 0.05);
}

// A stop reason of the procedure ends the job with it, the probe retracted (here: the job's own
// injection too small to measure the FRF).
TEST(AutoTuneJob, AStopReasonOfTheProcedureEndsTheJobWithIt) {
  Json d = SmallSteps();
  d["auto_tune"] = Json{{"injection", {{"amplitude_V", 1e-6}, {"duration_s", 0.5}}}};
  auto job = scan::Job::FromJson(d);
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string dir = Dir("far");
  auto tuned = scan::AutoTuneInProcess(*job, dir);
  std::filesystem::remove_all(dir);
  ASSERT_FALSE(tuned.ok());
  EXPECT_TRUE(Has(tuned.message(), "auto_tune: SNR too low")) << tuned.message();
}
