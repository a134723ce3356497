// Nonlinear voltage sensitivity (thesis 4.8, Fig. 4-21): a linear calibration from low-voltage
// data errs by about 24 % at 400 V, a 2nd-order polynomial by about 7 % at most (40-400 V); the
// sensitivity grows with amplitude; parameter errors name the field.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>

#include "afm/physics/sensitivity.hpp"

using namespace afm;
using namespace afm::physics;

TEST(Sensitivity, ThesisCalibrationErrors) {
  auto e = RunSensitivityExperiment(SensitivityParams());
  ASSERT_TRUE(e.ok()) << e.message();
  std::cout << "linear-fit error at 400 V " << e->linear_error_full_range << ", quadratic max rel error (40-400 V) "
            << e->quadratic_max_rel_error << ", Z(400 V) " << e->displacement_m.back() * 1e6 << " um\n";
  EXPECT_NEAR(e->linear_error_full_range, 0.24, 0.005);     // thesis: 24 %
  EXPECT_NEAR(e->quadratic_max_rel_error, 0.07, 0.01);      // thesis: 7 % max
  EXPECT_NEAR(e->displacement_m.back(), 4.25e-6, 0.02e-6);  // thesis: ~4.25 um vertical range
  // The defaults are the calibrated coefficients.
  auto k = CalibrateToThesis(SensitivityParams(), 0.24, 0.07);
  ASSERT_TRUE(k.ok()) << k.message();
  std::cout << "calibrated k3 " << k->k3 << ", k5 " << k->k5 << "\n";
  EXPECT_NEAR(SensitivityParams().k3, k->k3, 5e-4);
  EXPECT_NEAR(SensitivityParams().k5, k->k5, 5e-4);
  // A cubic alone cannot reproduce both thesis numbers.
  SensitivityParams cubic;
  cubic.k5 = 0;
  EXPECT_FALSE(CalibrateToThesis(cubic, 0.24, 0.04).ok());
}

TEST(Sensitivity, GrowsWithAmplitudeAndEvenTermBreaksSymmetry) {
  auto s = NonlinearSensitivity::Create(SensitivityParams());
  ASSERT_TRUE(s.ok());
  double prev = 0;
  for (double a = 20; a <= 400; a += 20) {
    const double sens = s->Evaluate(a) / a;
    EXPECT_GT(sens, prev) << a;
    prev = sens;
    EXPECT_NEAR(s->Evaluate(-a), -s->Evaluate(a), 1e-18);  // k2 = 0: odd curve
  }
  EXPECT_NEAR(s->Slope(1e-6), 8.04e-9, 1e-15);
  EXPECT_NEAR(s->EvaluateNormalized(1.0), 1.0, 1e-4);
  // Slope matches the derivative of Evaluate.
  for (double v : {-350.0, -100.0, 0.0, 120.0, 390.0}) {
    const double h = 1e-3;
    EXPECT_NEAR(s->Slope(v), (s->Evaluate(v + h) - s->Evaluate(v - h)) / (2 * h), 1e-15) << v;
  }
  SensitivityParams p;
  p.k2 = 0.1;
  auto a = NonlinearSensitivity::Create(p);
  ASSERT_TRUE(a.ok());
  EXPECT_GT(a->Evaluate(200.0), -a->Evaluate(-200.0));  // more sensitive for positive V
  // The amplitude experiment (half peak-to-peak) cannot see the even term.
  auto e0 = RunSensitivityExperiment(SensitivityParams()), e1 = RunSensitivityExperiment(p);
  ASSERT_TRUE(e0.ok() && e1.ok());
  EXPECT_NEAR(e0->linear_error_full_range, e1->linear_error_full_range, 1e-12);
}

TEST(Sensitivity, ValidateNamesTheField) {
  SensitivityParams p;
  p.low_field_m_per_V = -1;
  EXPECT_NE(p.Validate().message().find("low_field_nm_per_v"), std::string::npos);
  p = SensitivityParams();
  p.k2 = 0.9;
  p.k3 = 0.0;  // slope 1 - 1.8 at x = -1: non-monotone
  EXPECT_NE(p.Validate().message().find("k2"), std::string::npos) << p.Validate().message();
  auto j = SensitivityParams::FromJson(Json{{"k3", 20.0}}, "sens");
  ASSERT_FALSE(j.ok());
  EXPECT_NE(j.message().find("sens.k3"), std::string::npos) << j.message();
  auto u = SensitivityParams::FromJson(Json{{"k4", 0.1}}, "sens");
  ASSERT_FALSE(u.ok());
  EXPECT_NE(u.message().find("sens.k4"), std::string::npos) << u.message();
  auto ok = SensitivityParams::FromJson(SensitivityParams().ToJson(), "sens");
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_NEAR(ok->low_field_m_per_V, 8.04e-9, 1e-20);
}
