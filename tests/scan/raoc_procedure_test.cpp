// The RAOC procedure (scan/raoc_procedure.hpp, thesis 6.9.1) in one process on thesis-rig: from
// the gain procedure's measurements only, the first pole-zero pair with its dampings, a design
// whose frozen loop keeps a 6 dB gain margin on the measured FRF, the speed and set-point of 6.9.1.
// The truth (profiles/thesis-rig.json: bending pair 380 Hz / 430 Hz, zeta 0.02 both; DC gain =
// optical sensitivity x Z calibration) is known to the test only.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>

#include "afm/scan/raoc_procedure.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;

namespace {
constexpr double kPi = 3.14159265358979323846;

// One gain-procedure run shared by the tests (12 s of instrument time).
const scan::GainProcedureResult& Measured() {
  static const scan::GainProcedureResult m = [] {
    auto job = scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
    EXPECT_TRUE(job.ok()) << job.message();
    const std::string d = std::filesystem::temp_directory_path().string() + "/afm-raoc-proc-" + std::to_string(::getpid());
    auto r = scan::RunGainProcedure(*job, Json::object(), {}, d);
    std::filesystem::remove_all(d);
    EXPECT_TRUE(r.ok()) << r.message();
    return r.ok() ? *r : scan::GainProcedureResult{};
  }();
  return m;
}
}  // namespace

TEST(RaocProcedure, FindsTheFirstPairWithItsDampingsAndARobustDesignFromMeasurementsOnly) {
  auto r = scan::RaocFromMeasurements(Measured(), {});
  ASSERT_TRUE(r.ok()) << r.message();
  const auto& ch = r->fit.ch;
  std::printf(
      "fitted: DC gain %.4f V/V, f_r1 %.1f Hz (zeta %.4f), f_z1 %.1f Hz (zeta %.4f), delay %.1f us, rms %.3f; frozen GM %.2f dB; "
      "v %.1f um/s, dy %.4f V, set-point %.4f V\n",
      ch.dc_gain_V_per_V, ch.f_r1_hz, ch.zeta_r1, ch.f_z1_hz, ch.zeta_z1, r->fit.delay_s * 1e6, r->fit.fit_rms_rel,
      r->frozen.gain_margin_db, r->speed_m_s * 1e6, r->dy_psd_V, r->setpoint_V);
  EXPECT_NEAR(ch.f_r1_hz, 380.0, 0.02 * 380.0);
  EXPECT_NEAR(ch.f_z1_hz, 430.0, 0.05 * 430.0);
  // Dampings of 0.02 within a factor 1.5 (a 2 % damped peak is 15 Hz wide: 16 bins of 0.92 Hz).
  EXPECT_GT(ch.zeta_r1, 0.02 / 1.5);
  EXPECT_LT(ch.zeta_r1, 0.02 * 1.5);
  EXPECT_GT(ch.zeta_z1, 0.02 / 1.5);
  EXPECT_LT(ch.zeta_z1, 0.02 * 1.5);
  auto job = scan::Job::Load(std::string(AFM_TEST_DATA_DIR) + "/jobs/small-steps.json");
  ASSERT_TRUE(job.ok());
  auto setup = scan::Configure(*job);
  ASSERT_TRUE(setup.ok()) << setup.message();
  const double dc_truth = setup->plant->psd_V_per_m() * setup->plant->k_zp_m_per_V();
  EXPECT_NEAR(ch.dc_gain_V_per_V, dc_truth, 0.05 * dc_truth);
  EXPECT_LT(r->fit.fit_rms_rel, 0.2);
  // The projection bounds hold the true pair (a0 = w_r1^2) and the frozen loop is robust.
  const Json& a0 = r->design.at("a0");
  const double a0_true = std::pow(2 * kPi * 380.0, 2);
  EXPECT_LT(a0.at("min").get<double>(), a0_true);
  EXPECT_GT(a0.at("max").get<double>(), a0_true);
  EXPECT_GE(r->frozen.gain_margin_db, 6.0);
  // 6.9.1: v = 4 R_p f_r1; (6.97) the smallest set-point above the pull-off.
  EXPECT_DOUBLE_EQ(r->speed_m_s, 4.0 * job->tip.radius_m * ch.f_r1_hz);
  EXPECT_GT(r->dy_psd_V, 0);
  EXPECT_DOUBLE_EQ(r->setpoint_V, Measured().inputs.pull_off_V + r->dy_psd_V);
  const Json j = r->ToJson();
  EXPECT_EQ(j.at("schema"), "afm-raoc/1");
  EXPECT_EQ(j.at("controller").at("name"), "raoc");
}

// Stop reason: a design whose frozen loop misses the required margin is not handed out.
TEST(RaocProcedure, StopsWhenTheDesignMissesTheGainMargin) {
  scan::RaocProcedureOptions o;
  o.min_gain_margin_db = 40;
  auto r = scan::RaocFromMeasurements(Measured(), o);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.message().find("RAOC design not robust"), std::string::npos) << r.message();
}

// Stop reason: an FRF without the pair (too few bins in the fit band) stops the fit.
TEST(RaocProcedure, StopsWhenThePairCannotBeFitted) {
  scan::GainProcedureResult m = Measured();
  m.frf.f_hz.resize(4);
  m.frf.mag.resize(4);
  m.frf.phase_deg.resize(4);
  m.frf.coherence.resize(4);
  auto r = scan::RaocFromMeasurements(m, {});
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("pole-zero fit"), std::string::npos) << r.message();
}

TEST(RaocProcedure, RefusesAnOutOfRangeMarginNamingTheField) {
  scan::RaocProcedureOptions o;
  o.min_gain_margin_db = -3;
  auto r = scan::RaocFromMeasurements(Measured(), o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("raoc.min_gain_margin_db"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("[0, 40] dB"), std::string::npos) << r.message();
}
