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
