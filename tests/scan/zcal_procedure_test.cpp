// The full-range vertical calibration (scan/zcal_procedure.hpp, thesis Ch. 3) on thesis-rig-zcal,
// scored against the plant's z, which only this test reads: the new map within 1 % of the full
// range everywhere on [-10, 10] V (measured 0.28 %), the conventional calibration (the
// instrument's k_zp, the low-field sensitivity) 20-25 % off at full range (measured 24.3 %)
// (thesis 3.3 / 4.8: 20-25 % for PZT-5H), the cantilever's resonance and Q from the sweep.
#include <gtest/gtest.h>

#include <cmath>

#include "afm/physics/modal_plant.hpp"
#include "afm/physics/profile.hpp"
#include "afm/scan/zcal_procedure.hpp"

using namespace afm;

namespace {
// The plant's static z at Vz (truth: the scorer's, never the procedure's).
double TrueZ(const physics::Profile& prof, double vz) {
  physics::ModalPlantParams mp = prof.modal;
  mp.gap0_m += 5e-6;
  auto p = physics::ModalPlant::Create(mp, nullptr);
  (*p)->Reset(1);
  (void)(*p)->Preset(vz, false);
  physics::PlantInput in;
  in.vz_V = vz;
  physics::PlantOutput out;
  (*p)->Step(in, &out);
  return out.z_m;
}
}  // namespace

TEST(ZCalibration, FullRangeMapWithinOnePercentWhereTheSmallRangeLineErrsByAQuarter) {
  auto prof = physics::LoadProfile("thesis-rig-zcal");
  ASSERT_TRUE(prof.ok()) << prof.message();
  auto r = scan::RunZCalibration(*prof);
  ASSERT_TRUE(r.ok()) << r.message();
  const double full = TrueZ(*prof, 10.0);
  double worst = 0;
  for (double v = -10; v <= 10; v += 0.25) worst = std::max(worst, std::fabs(r->Map(v) - TrueZ(*prof, v)) / full);
  const double conv = std::fabs(r->k_conventional_m_per_V * 10.0 - full) / full;
  std::printf(
      "[zcal] f_c %.2f Hz, Q %.3f, S_a %.4g V/(m/s^2); full range %.1f nm; map worst %.3f %%; conventional %.2f %% (k %.2f nm/V); %.1f s\n",
      r->f_c_hz, r->q, r->accel_sensitivity_V_per_m_s2, full * 1e9, 100 * worst, 100 * conv, r->k_conventional_m_per_V * 1e9,
      r->instrument_s);
  EXPECT_LT(worst, 0.01);
  EXPECT_GE(conv, 0.20);
  EXPECT_LE(conv, 0.25);
  EXPECT_NEAR(r->f_c_hz, prof->modal.zcal.f_c_hz, 0.01 * prof->modal.zcal.f_c_hz);
  EXPECT_NEAR(r->q, prof->modal.zcal.q, 0.05 * prof->modal.zcal.q);
}

TEST(ZCalibration, RefusesAProfileWithoutTheCantileverAndBadOptions) {
  auto rig = physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(rig.ok());
  auto r = scan::RunZCalibration(*rig);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("no calibration cantilever"), std::string::npos) << r.message();
  auto prof = physics::LoadProfile("thesis-rig-zcal");
  scan::ZCalOptions o;
  o.poly_degree = 4;
  EXPECT_NE(scan::RunZCalibration(*prof, o).message().find("zcal.poly_degree"), std::string::npos);
  o = {};
  o.amplitudes_V = {1, 2, 30};
  EXPECT_NE(scan::RunZCalibration(*prof, o).message().find("zcal.amplitudes_V"), std::string::npos);
  o = {};
  o.drive_hz = 20000;
  EXPECT_NE(scan::RunZCalibration(*prof, o).message().find("zcal.drive_hz"), std::string::npos);
}
