// Force spectroscopy on thesis-rig: in-contact slope = DC gain (0.3 V/V, 1 m/m on a hard
// sample) and pull-off at the profile's pull-off deflection (-0.42 V -> -6.97 nN at 0.038 N/m).
#include <gtest/gtest.h>

#include "afm/physics/profile.hpp"
#include "afm/scan/sequence.hpp"

using namespace afm;

TEST(Spectroscopy, SlopeAndPullOffOnThesisRig) {
  auto prof = physics::LoadProfile("thesis-rig");
  ASSERT_TRUE(prof.ok());
  prof->modal.gap0_m = 100e-9;
  auto plant = physics::CreatePlant(*prof);
  ASSERT_TRUE(plant.ok()) << plant.message();
  (*plant)->Reset(1);
  scan::SpectroscopyParams p;
  p.speed_m_s = 2e-6;
  p.trigger_defl_V = 0.2;
  p.retract_m = 400e-9;
  p.grid_x = 2;
  p.size_x_m = 1e-6;
  loop::LoopState st;
  auto r = scan::Spectroscopy(**plant, &st, p, 2e-6, 0.038);
  ASSERT_TRUE(r.ok()) << r.message();
  ASSERT_EQ(r->size(), 2u);
  for (const auto& c : *r) {
    EXPECT_TRUE(c.triggered);
    EXPECT_NEAR(c.slope_V_per_V, 0.3, 0.003);
    EXPECT_NEAR(c.slope_m_per_m, 1.0, 0.01);
    EXPECT_NEAR(c.pull_off_force_N, -0.42 / 2.29e6 * 0.038, 0.02 * 6.97e-9);
    EXPECT_FALSE(c.pull_in);  // no attractive force in the modal plant
  }
  EXPECT_NEAR((*r)[1].x_m - (*r)[0].x_m, 0.5e-6, 1e-12);
}
