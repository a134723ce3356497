// Thesis 6.5 step 3 in one process (scan/open_loop_frf.hpp): on thesis-rig (truth 380 Hz pole,
// 430 Hz zero, DC gain 0.3 V/V, profiles/thesis-rig.json - known to the test only) the open-loop
// FRF finds the first resonance within 2 % and the zero within 5 %; the perturbation is sized
// from the approach; averages are added (rounds) until the random error passes; the stop reasons.
// The instrument's run gives the same numbers: Instrument.TuneFrfOpenLoopMeasuresThePlantAsInProcess.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "afm/control/loop_analysis.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/scan/open_loop_frf.hpp"
#include "afm/signal/lti.hpp"

using namespace afm;

namespace {
std::string Dir(const std::string& name) {
  return std::filesystem::temp_directory_path().string() + "/afm-open-loop-" + name + "-" + std::to_string(::getpid());
}
Result<scan::Job> SmallSteps() { return scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json"); }
bool Has(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
}  // namespace

TEST(OpenLoopFrf, FindsTheFirstResonanceAndZeroOfThePlantInOpenLoop) {
  auto job = SmallSteps();
  ASSERT_TRUE(job.ok()) << job.message();
  const std::string d = Dir("ok");
  auto r = scan::RunOpenLoopFrf(*job, Json::object(), {}, d);
  std::filesystem::remove_all(d);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_NEAR(r->modes.f_r1_hz, 380, 0.02 * 380);
  EXPECT_NEAR(r->modes.f_z1_hz, 430, 0.05 * 430);
  // Open loop: |G| at low frequency is the plant's DC gain (a closed loop's would be shaped by C).
  EXPECT_NEAR(r->modes.median_V_per_V, 0.3, 0.05 * 0.3);
  // Sized from the approach: 0.5 x (set-point - pull-off) / (4 DC gain) V RMS.
  const double a = r->injection["amplitude_V"].get<double>();
  EXPECT_NEAR(a, 0.5 * r->margin_V / (4 * std::fabs(r->approach.slope)), 1e-12);
  EXPECT_NEAR(r->margin_V, 0.1 + 0.42, 0.05);
  ASSERT_FALSE(r->rounds.empty());
  EXPECT_TRUE(r->rounds.back().passed);
  EXPECT_GT(r->rounds.back().lowest_deflection_V, 0.9 * r->approach.pull_off_y);  // contact kept
  EXPECT_LT(r->instrument_s, 60);
  const Json j = r->ToJson();
  EXPECT_EQ(j["schema"], "afm-open-loop-frf/1");
  EXPECT_EQ(j["frf"]["f_hz"].size(), r->frf.f_hz.size());
}

// Averages added: a 1 mV perturbation (median coherence ~0.92) and a 3 % random-error bound need
// more rounds, each twice as long (measured: 0.5 s 2 averages, eps 0.091; 1 s 6, 0.078; 2 s 13,
// 0.057; 4 s 28, 0.040; 8 s 57, 0.028), and the estimate's random error falls with them.
TEST(OpenLoopFrf, AddsAveragesUntilTheRandomErrorPasses) {
  auto job = SmallSteps();
  ASSERT_TRUE(job.ok());
  scan::OpenLoopFrfOptions o;
  o.first_duration_s = 0.5;
  o.max_random_error = 0.03;
  o.max_rounds = 6;
  const std::string d = Dir("rounds");
  auto r = scan::RunOpenLoopFrf(*job, Json{{"amplitude_V", 0.001}}, o, d);
  std::filesystem::remove_all(d);
  ASSERT_TRUE(r.ok()) << r.message();
  ASSERT_GE(r->rounds.size(), 2u);
  for (size_t k = 0; k < r->rounds.size(); ++k) {
    EXPECT_DOUBLE_EQ(r->rounds[k].duration_s, 0.5 * std::ldexp(1.0, static_cast<int>(k)));
    EXPECT_EQ(r->rounds[k].passed, k + 1 == r->rounds.size());
  }
  EXPECT_LT(r->rounds.back().random_error_median, r->rounds.front().random_error_median);
  EXPECT_LE(r->rounds.back().random_error_median, 0.03);
}

TEST(OpenLoopFrf, StopReasonsLeaveTheProbeRetracted) {
  auto job = SmallSteps();
  ASSERT_TRUE(job.ok());
  // A perturbation too small to be seen: no round passes.
  scan::OpenLoopFrfOptions o;
  o.first_duration_s = 0.25;
  o.max_rounds = 2;
  std::string d = Dir("snr");
  auto low = scan::RunOpenLoopFrf(*job, Json{{"amplitude_V", 1e-7}}, o, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(low.ok());
  EXPECT_EQ(low.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_TRUE(Has(low.message(), "SNR too low: after 2 rounds")) << low.message();
  // A perturbation given too large: the deflection reaches the pull-off.
  d = Dir("lost");
  auto lost = scan::RunOpenLoopFrf(*job, Json{{"amplitude_V", 1.5}, {"duration_s", 0.5}}, o, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(lost.ok());
  EXPECT_TRUE(Has(lost.message(), "contact lost during the experiment")) << lost.message();
}

TEST(OpenLoopFrf, TheExperimentJobHoldsVzAndOptionsAreCheckedNamingTheField) {
  Json doc = SmallSteps()->doc;
  doc["options"]["feedforward"] = true;
  doc["auto_tune"] = true;
  const Json x = scan::OpenLoopExperimentJob(doc);
  EXPECT_EQ(x["controller"], (Json{{"name", "i"}, {"params", {{"ki", 0.0}}}}));
  EXPECT_FALSE(x["options"].contains("feedforward"));
  EXPECT_FALSE(x.contains("auto_tune"));
  EXPECT_TRUE(scan::Job::FromJson(x).ok());
  for (const auto& [field, value] : std::vector<std::pair<std::string, Json>>{{"deflection_fraction", 0},
                                                                              {"min_coherence", 2},
                                                                              {"max_random_error", -1},
                                                                              {"max_rounds", 9},
                                                                              {"first_duration_s", 1e9},
                                                                              {"typo", 1}}) {
    auto o = scan::OpenLoopFrfOptions::FromJson(Json{{field, value}}, "request.open_loop_options");
    ASSERT_FALSE(o.ok()) << field;
    EXPECT_TRUE(Has(o.message(), "request.open_loop_options." + field)) << o.message();
  }
  // No margin between set-point and pull-off: refused before any experiment.
  tune::ForceCurveAnalysis a;
  a.slope = 0.3;
  a.adhesion = true;
  a.pull_off_y = -0.02;
  auto inj = scan::OpenLoopInjection(a, -0.05, Json::object(), 0, {});
  ASSERT_FALSE(inj.ok());
  EXPECT_TRUE(Has(inj.message(), "no margin")) << inj.message();
}

// The gain procedure on the open-loop FRF (6.5 steps 2-5 as the thesis runs them): the chosen
// gain meets |Su| DCgain < delta above w0 on the true plant (thesis-rig's transfer function, read
// here only) and 10 % more does not; the job's auto_tune with "frf": "open_loop" scans with it.
TEST(OpenLoopFrf, TheGainProcedureOnTheOpenLoopFrfMeetsTheSuBound) {
  auto job = SmallSteps();
  ASSERT_TRUE(job.ok());
  scan::GainProcedureOptions o;
  o.open_loop_frf = true;
  const std::string d = Dir("gain");
  auto g = scan::RunGainProcedure(*job, Json::object(), o, d);
  std::filesystem::remove_all(d);
  ASSERT_TRUE(g.ok()) << g.message();
  EXPECT_TRUE(g->open_loop_frf);
  EXPECT_EQ(g->ToJson()["frf"]["experiment"], "open_loop");
  EXPECT_NEAR(g->modes.f_r1_hz, 380, 0.02 * 380);
  EXPECT_NEAR(g->modes.f_z1_hz, 430, 0.05 * 430);
  auto doc = ReadJsonFile(std::string(AFM_SOURCE_DIR) + "/profiles/thesis-rig.json");
  ASSERT_TRUE(doc.ok());
  auto tf = signal::ModalTf::FromJson((*doc)["modal"]["transfer_function"], "tf");
  ASSERT_TRUE(tf.ok());
  auto su_above = [&](double k) {
    control::ControllerLti c = control::UnitIntegral(1.0 / 60000.0);
    c.C *= k;
    c.D *= k;
    auto r = control::AnalyzeLoop(c, *tf);
    EXPECT_TRUE(r.ok());
    double m = 0;
    for (size_t i = 0; i < r->f_hz.size(); ++i)
      if (r->f_hz[i] > 380) m = std::max(m, std::abs(r->Su[i]) * 0.3);
    return m;
  };
  const double ki = g->selection.ki_per_s;
  EXPECT_LT(su_above(ki), 0.4) << ki;
  EXPECT_GE(su_above(1.1 * ki), 0.4) << ki;
  EXPECT_LT(g->instrument_s, 60);
  // The job's auto_tune on it.
  Json jd = job->doc;
  jd["auto_tune"] = Json{{"frf", "open_loop"}};
  auto aj = scan::Job::FromJson(jd);
  ASSERT_TRUE(aj.ok()) << aj.message();
  EXPECT_EQ(scan::AutoTuneGainRequest(*aj)["frf"], "open_loop");
  auto tuned = scan::AutoTuneInProcess(*aj, d + "-job");
  std::filesystem::remove_all(d + "-job");
  ASSERT_TRUE(tuned.ok()) << tuned.message();
  EXPECT_EQ(tuned->controller["params"]["ki"].get<double>(), ki);
}
