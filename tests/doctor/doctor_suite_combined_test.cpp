// A pole-zero flip, and two effects at once (both must be named ahead of any other).
#include "doctor_suite_common.hpp"

TEST(DoctorSuite, PoleZeroFlip) { ExpectSuiteCasePasses("pole_zero_flip"); }
TEST(DoctorSuite, DriftAndModeBothNamedFirst) { ExpectSuiteCasePasses("drift_and_mode"); }
// Both named first, and the split between them right to within the single-effect tolerances
// (creep fraction +-35 %, loop width x0.5..2), not just the two-effect ones: the joint refit of
// creep and hysteresis must undo the creep's taking up of the loop in its single-effect fit
// (before it: creep 0.173 against a true 0.12, loop width 1.23 % against 2.81 %).
TEST(DoctorSuite, CreepAndHysteresisBothNamedFirstAndSplitRight) {
  afm::doctor::SuiteCase c;
  afm::doctor::Report rep;
  afm::doctor::SuiteResult r;
  if (!RunQuickSuiteCase("creep_and_hysteresis", 1, &c, &rep, &r)) return;
  std::printf("creep_and_hysteresis: nominal %.3f %% -> best %.3f %%, %.2f s; %s\n", r.fit_nominal, r.fit_best, r.seconds,
              r.param_check.c_str());
  EXPECT_TRUE(r.pass()) << r.param_check;
  const double tf = c.truth_parameters["creep"]["creep_fraction"].get<double>();
  const double tl = c.truth_parameters["hysteresis"]["loop_width_fraction"].get<double>();
  double gf = -1, gl = -1;
  for (const auto& f : rep.missing_physics) {
    if (!f.selected) continue;
    if (f.effect == "creep") gf = f.parameters.at("creep_fraction").get<double>();
    if (f.effect == "hysteresis") gl = f.parameters.at("loop_width_fraction").get<double>();
  }
  EXPECT_NEAR(gf, tf, 0.35 * tf);
  EXPECT_GT(gl, 0.5 * tl);
  EXPECT_LT(gl, 2.0 * tl);
}
