// The report's parameter uncertainty (doctor/uncertainty.hpp; issue 14 part 3): on concealed-effect
// suite cases of known truth the fitted parameter lies within 4 standard deviations of the truth
// (the linearised covariance is the right size for the noise), and the standard deviation is a
// small positive fraction of the value (the recording determines it).
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "doctor_suite_common.hpp"

namespace {
// The report's {"name", "value", "std", "unit"} entry of `name`, or null.
afm::Json Entry(const afm::doctor::Report& rep, const std::string& name) {
  const afm::Json& u = rep.best_model.value("uncertainty", afm::Json::object());
  for (const auto& p : u.value("parameters", afm::Json::array()))
    if (p.value("name", std::string()) == name) return p;
  return afm::Json();
}

void ExpectTruthWithin(const std::string& name, const std::string& param, double truth, double k = 4) {
  afm::doctor::SuiteCase c;
  afm::doctor::Report rep;
  afm::doctor::SuiteResult res;
  if (!RunQuickSuiteCase(name, 1, &c, &rep, &res)) return;
  const afm::Json e = Entry(rep, param);
  ASSERT_FALSE(e.is_null()) << name << ": no uncertainty of " << param << " in " << rep.best_model.dump();
  const double v = e["value"].get<double>(), sd = e["std"].get<double>();
  std::printf("%-18s %-20s %.6g +- %.3g %s (truth %.6g: %.2f sigma)\n", name.c_str(), param.c_str(), v, sd,
              e["unit"].get<std::string>().c_str(), truth, std::fabs(v - truth) / sd);
  EXPECT_GT(sd, 0) << name;
  EXPECT_LT(sd, 0.05 * std::fabs(v)) << name;
  EXPECT_LE(std::fabs(v - truth), k * sd) << name << ": " << v << " +- " << sd << " against " << truth;
}
}  // namespace

TEST(DoctorUncertainty, AnExtraModesFrequencyIsWithinItsUncertainty) {
  auto made = afm::doctor::MakeSuiteCase("weak_extra_mode", {true, 1});
  ASSERT_TRUE(made.ok());
  ExpectTruthWithin("weak_extra_mode", "mode_pole[0].f_hz", made->truth_parameters["unmodeled_mode"]["f_hz"].get<double>());
}

TEST(DoctorUncertainty, ADelayIsWithinItsUncertainty) {
  auto made = afm::doctor::MakeSuiteCase("small_delay", {true, 1});
  ASSERT_TRUE(made.ok());
  ExpectTruthWithin("small_delay", "extra_delay_s", made->truth_parameters["actuator_lag"]["delay_s"].get<double>());
}

TEST(DoctorUncertainty, ALagsCornerIsWithinItsUncertainty) {
  auto made = afm::doctor::MakeSuiteCase("amplifier_lag", {true, 1});
  ASSERT_TRUE(made.ok());
  ExpectTruthWithin("amplifier_lag", "lag_hz", made->truth_parameters["actuator_lag"]["corner_hz"].get<double>());
}

// A model without effects has no parameters to report.
TEST(DoctorUncertainty, ANullRecordingReportsNoEffectParameters) {
  afm::doctor::SuiteCase c;
  afm::doctor::Report rep;
  afm::doctor::SuiteResult res;
  if (!RunQuickSuiteCase("null_noise", 1, &c, &rep, &res)) return;
  EXPECT_FALSE(rep.mismatch);
  EXPECT_FALSE(rep.best_model.contains("uncertainty")) << rep.best_model.dump();
}
