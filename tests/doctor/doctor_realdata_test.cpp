// The measured piezo recording (tests/data/piezo-hysteresis-150V-1Hz, see its SOURCE.md): the
// doctor must name what the data-sheet linear model leaves out and reach >= 97 % held-out fit
// (the nominal is at about 86 %). Model-doctor issue, "Prove it".
#include <gtest/gtest.h>

#include <algorithm>

#include "afm/doctor/doctor.hpp"

TEST(DoctorRealData, PiezoHysteresisIsNamedAndTheHeldOutFitReaches97Percent) {
  auto rec = afm::recording::LoadRecording(std::string(AFM_TEST_DATA_DIR) + "/piezo-hysteresis-150V-1Hz/recording.json");
  ASSERT_TRUE(rec.ok()) << rec.message();
  ASSERT_EQ(rec->size(), 50001u);
  afm::doctor::Options o;
  o.keep_signals = false;
  auto r = afm::doctor::Diagnose(*rec, o);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_NEAR(r->fit_nominal_as_given_percent, 86.0, 1.5);  // the data-sheet line
  EXPECT_TRUE(r->mismatch);
  ASSERT_FALSE(r->missing_physics.empty());
  EXPECT_EQ(r->missing_physics[0].effect, "hysteresis") << r->summary;
  EXPECT_GE(r->fit_best_percent, 97.0) << r->summary;
  EXPECT_GE(r->missing_physics[0].fit_percent, 97.0);
  // The loop: rising and falling branches differ by > 5 % of the range (a piezo at 150 V).
  EXPECT_GT(r->missing_physics[0].parameters.value("loop_width_fraction", 0.0), 0.05);
  std::printf("piezo: nominal %.2f %% (as given %.2f %%) -> best %.2f %% [%s], %.2f s\n", r->fit_nominal_percent,
              r->fit_nominal_as_given_percent, r->fit_best_percent, r->summary.c_str(), r->seconds);
}
