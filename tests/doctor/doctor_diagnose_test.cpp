// The library call end to end: report fields of the issue's schema, plots, extreme sample
// rates, and the speed requirement (a 120,000-sample recording, all candidates, < 30 s).
#include <gtest/gtest.h>

#include <filesystem>

#include "afm/doctor/suite.hpp"

namespace fs = std::filesystem;

TEST(DoctorDiagnose, ReportHasTheIssueSchemaAndPlotsAreWritten) {
  afm::doctor::SuiteOptions so;
  so.quick = true;
  auto c = afm::doctor::MakeSuiteCase("creep_under_multisine", so);
  ASSERT_TRUE(c.ok()) << c.message();
  auto r = afm::doctor::Diagnose(c->rec);
  ASSERT_TRUE(r.ok()) << r.message();
  const afm::Json j = r->ToJson();
  for (const char* k : {"mismatch", "fit_nominal_percent", "fit_best_percent", "validation", "located", "missing_physics"})
    EXPECT_TRUE(j.contains(k)) << k;
  for (const char* k : {"time_windows_s", "band_hz", "depends_on", "summary"}) EXPECT_TRUE(j["located"].contains(k)) << k;
  ASSERT_FALSE(j["missing_physics"].empty());
  for (const char* k : {"effect", "explanation", "parameters", "fit_percent", "improvement_points"})
    EXPECT_TRUE(j["missing_physics"][0].contains(k)) << k;
  EXPECT_EQ(j["missing_physics"][0]["effect"], "creep");
  // Held out: one contiguous block of at least a quarter of the record.
  EXPECT_GE(r->val_end - r->val_begin, c->rec.size() / 4);
  EXPECT_EQ(r->val_end, c->rec.size());
  EXPECT_EQ(r->fit_end, r->val_begin);
  const std::string dir = (fs::temp_directory_path() / "afm_doctor_plots").string();
  ASSERT_TRUE(afm::doctor::WritePlots(*r, dir).ok());
  for (const char* f : {"overview.svg", "residual.svg", "spectrum.svg", "residual_vs_input.svg", "signals.csv"})
    EXPECT_GT(fs::file_size(dir + "/" + f), 1000u) << f;
}

TEST(DoctorDiagnose, OneMegahertzRecordingWorks) {
  // Thesis-rig null recording sampled at 1 MHz (the top of the required range).
  afm::recording::Recording rec;
  auto c = afm::doctor::MakeSuiteCase("null_noise", {});
  ASSERT_TRUE(c.ok());
  rec = c->rec;
  rec.sample_rate_hz = 1e6;  // same samples reinterpreted: a slower plant relative to fs
  rec.u.resize(40000);
  rec.y.resize(40000);
  auto r = afm::doctor::Diagnose(rec);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_GT(r->seconds, 0.0);
  EXPECT_TRUE(r->mismatch);  // the plant was sampled at 60 kHz: time is off by 16x, which shows
}

// Its cost is a benchmark row (bench/doctor_bench.cpp), not a timed test.
TEST(DoctorDiagnose, HundredTwentyThousandSamplesNameTheMissingMode) {
  afm::doctor::SuiteOptions so;
  so.quick = false;  // 120,000 samples at 60 kHz, 10th-order thesis-rig nominal
  auto c = afm::doctor::MakeSuiteCase("weak_extra_mode", so);
  ASSERT_TRUE(c.ok());
  ASSERT_EQ(c->rec.size(), 120000u);
  afm::doctor::Options o;
  o.keep_signals = false;
  auto r = afm::doctor::Diagnose(c->rec, o);
  ASSERT_TRUE(r.ok()) << r.message();
  std::printf("120000 samples, all candidates: %.2f s\n", r->seconds);
  ASSERT_FALSE(r->missing_physics.empty());
  EXPECT_EQ(r->missing_physics[0].effect, "unmodeled_mode");
}
