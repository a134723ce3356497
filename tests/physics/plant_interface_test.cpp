// Plant facts through physics::Plant (no cast asks a plant what it is): the calibration constants
// each plant states, the steady-state preset (the linear modal plant starts at rest at any Vz with
// no transient; the physical plant refuses and stays at rest at Vz = 0), and a replay plant
// states the facts of the instrument it was recorded on.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>

#include "afm/physics/plant.hpp"
#include "afm/physics/profile.hpp"
#include "afm/scan/replay.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

std::unique_ptr<Plant> Make(const std::string& profile) {
  auto prof = LoadProfile(profile);
  EXPECT_TRUE(prof.ok()) << prof.message();
  auto p = CreatePlant(*prof);
  EXPECT_TRUE(p.ok()) << p.message();
  return std::move(*p);
}

TEST(PlantInterface, ModalPlantStatesTheProfilesCalibration) {
  auto plant = Make("thesis-rig");
  const PlantCalibration c = plant->calibration();
  EXPECT_DOUBLE_EQ(c.k_xy_m_per_V, 2e-6);           // 2 um per control volt
  EXPECT_DOUBLE_EQ(c.k_cantilever_N_per_m, 0.038);  // Appendix A cantilever
}

// Preset(vz0, in contact) = at rest there: holding vz0 the PSD stays at the DC gain (0.3 V/V)
// times vz0 above the Vz = 0 level from the first sample on (noise 0.33 A RMS ~ 0.08 mV).
TEST(PlantInterface, ModalPresetStartsAtRestWithoutTransient) {
  auto plant = Make("thesis-rig");
  PlantInput in;
  PlantOutput out;
  plant->Reset(3);
  ASSERT_TRUE(plant->Preset(0.0, true).ok());
  plant->Step(in, &out);
  const double psd0 = out.psd_V;
  plant->Reset(3);
  ASSERT_TRUE(plant->Preset(0.5, true).ok());
  in.vz_V = 0.5;
  double worst = 0;
  for (int k = 0; k < 600; ++k) {  // 10 ms: a transient of the 380 Hz mode would show
    plant->Step(in, &out);
    EXPECT_TRUE(out.in_contact);
    worst = std::max(worst, std::fabs(out.psd_V - psd0 - 0.3 * 0.5));
  }
  EXPECT_LT(worst, 1e-3);
}

TEST(PlantInterface, PhysicalPlantMeasuresKxyAndRefusesPreset) {
  auto plant = Make("appendix-a");
  const PlantCalibration c = plant->calibration();
  EXPECT_TRUE(std::isnan(c.k_xy_m_per_V));            // lateral path is dynamic: measured
  EXPECT_NEAR(c.k_cantilever_N_per_m, 0.038, 0.002);  // Appendix A cantilever, plate modulus
  plant->Reset(1);
  const Status st = plant->Preset(1.0, true);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("preset"), std::string::npos) << st.message();
}

TEST(PlantInterface, ReplayPlantStatesItsInstrumentsFacts) {
  scan::RasterRecording rec;
  rec.sample_period_s = 1.0 / 60000.0;
  scan::ReplayPlant replay(rec, Make("thesis-rig"));
  const PlantCalibration c = replay.calibration();
  EXPECT_DOUBLE_EQ(c.k_xy_m_per_V, 2e-6);
  EXPECT_DOUBLE_EQ(c.k_cantilever_N_per_m, 0.038);
  EXPECT_FALSE(replay.Preset(0.5, true).ok());  // a recording starts where it was recorded
}

}  // namespace
