// The plant run "approach" (scan/approach_run.hpp) in one process: the curve afm-plant writes for
// TUNE_APPROACH, read back and analysed as afm-tuner does.
#include <gtest/gtest.h>

#include <filesystem>

#include "afm/core/path_policy.hpp"
#include "afm/scan/approach_run.hpp"
#include "afm/tune/curve_file.hpp"
#include "afm/tune/force_curve.hpp"

using namespace afm;

namespace {
std::string TempDir(const std::string& name) {
  const std::string d = std::filesystem::temp_directory_path().string() + "/afm-approach-run-" + name + "-" + std::to_string(::getpid());
  std::filesystem::remove_all(d);
  return d;
}
}  // namespace

// thesis-rig (modal, DC gain 0.3 V/V, pull-off -0.42 V: the profile's truth, known to the test).
TEST(ApproachRun, ThesisRigCurveGivesTheDcGainAndPullOff) {
  auto job = scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  ASSERT_TRUE(job.ok()) << job.message();
  auto s = scan::Configure(*job);
  ASSERT_TRUE(s.ok()) << s.message();
  const std::string dir = TempDir("rig");
  auto r = scan::RunApproachCurve(*s, dir);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_TRUE(r->triggered);
  auto d = tune::ReadForceCurveFile(r->csv);
  ASSERT_TRUE(d.ok()) << d.message();
  EXPECT_EQ(d->z_kind, tune::ZKind::kControl);
  auto a = tune::AnalyzeForceCurve(*d);
  ASSERT_TRUE(a.ok()) << a.message();
  EXPECT_NEAR(a->slope, 0.3, 0.006);
  EXPECT_NEAR(a->pull_off_y, -0.42, 0.02);
  EXPECT_TRUE(a->released);
  // The retract ends below the start of the approach: out of contact.
  EXPECT_LT(d->retract_z.back(), d->approach_z.front());
  std::filesystem::remove_all(dir);
}

TEST(ApproachRun, RefusesRequestsNamingTheField) {
  PathPolicy files;
  files.write_root = std::filesystem::temp_directory_path().string();
  EXPECT_NE(scan::ReadApproachRun("../x", "{}", files).message().find("job_id"), std::string::npos);
  EXPECT_NE(scan::ReadApproachRun("a", "{\"job\": {}}", files).message().find("record_dir"), std::string::npos);
  EXPECT_NE(scan::ReadApproachRun("a", "{\"job\": {}, \"record_dir\": \"rel\"}", files).message().find("record_dir"), std::string::npos);
  EXPECT_FALSE(scan::ReadApproachRun("a", "[", files).ok());
}
