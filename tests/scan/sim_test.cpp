// End-to-end jobs on thesis-rig (small rasters, a few seconds): flat sample -> flat image, step
// height on the image against the true sample, engage at the set-point, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <fstream>
#include <sstream>

#include "afm/scan/io.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
Json SmallJob(const std::string& sample, uint64_t seed) {
  // "steps_100": 100 nm vertical steps, 10 um pitch: the deflection excursion at a falling edge
  // (100 nm x 2.29e6 V/m = 0.23 V) stays above the pull-off (-0.42 V), so contact is kept.
  const Json s = sample == "steps_100" ? Json{{"type", "steps"}, {"height_nm", 100}, {"pitch_um", 10}}
                                       : Json{{"builtin", sample}};
  Json j = {{"schema", "afm-job/1"},
            {"profile", "thesis-rig"},
            {"sample", s},
            {"scan", {{"size_um", 20}, {"lines", 6}, {"pixels", 64}, {"speed_um_s", 20}}},
            {"setpoint", {{"psd_V", 0.1}}},
            {"engage", {{"start_gap_nm", 100}, {"speed_um_s", 5}, {"settle_s", 0.02}}},
            {"controller", {{"name", "i"}, {"params", {{"ki", 700}}}}},
            {"seed", seed}};
  return j;
}
SimResult RunJob(const Json& j, SimSetup* keep = nullptr) {
  auto job = Job::FromJson(j, "job");
  EXPECT_TRUE(job.ok()) << job.message();
  auto s = Configure(*job);
  EXPECT_TRUE(s.ok()) << s.message();
  auto r = RunSim(*s);
  EXPECT_TRUE(r.ok()) << r.message();
  if (keep) *keep = std::move(*s);
  return std::move(*r);
}
std::string Slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}
}  // namespace

TEST(Sim, EngageStopsAtTheSetpoint) {
  const SimResult r = RunJob(SmallJob("flat", 1));
  EXPECT_TRUE(r.engage.reached);
  // Stopped on the first sample at or above the set-point: within one ramp step of the PSD
  // (5 um/s / 131 nm/V x 0.3 V/V / 60 kHz = 1.9e-4 V) plus noise.
  EXPECT_GE(r.engage.psd_end_V, r.setpoint_V);
  EXPECT_LT(r.engage.psd_end_V - r.setpoint_V, 2e-3);
  // Contact after the start gap: 100 nm / 131 nm/V = 0.763 V of travel; identified DC gain 0.3 V/V.
  EXPECT_NEAR(r.engage.vz_contact_V - r.engage.curve.vz_V.front(), 100.0 / 131.0, 0.02);
  EXPECT_NEAR(r.engage.dc_gain_V_per_V, 0.3, 0.015);
  EXPECT_FALSE(r.engage.pull_in);  // the modal plant has no attractive force
  EXPECT_EQ(r.contact_losses, 0u);
}

TEST(Sim, FlatSampleGivesAFlatImage) {
  const SimResult r = RunJob(SmallJob("flat", 2));
  for (int d = 0; d < 2; ++d) {
    const Image lv = PlaneLevel(r.images[d][kHeightVz]);
    double mx = 0;
    for (double z : lv.z) mx = std::max(mx, std::fabs(z));
    // Noise 0.33 A RMS (thesis-rig): the levelled image stays within 0.2 nm.
    EXPECT_LT(mx, 0.2e-9) << "direction " << d;
  }
  EXPECT_LT(r.stats[kTrace].max_abs_error_V, 2e-3);
}

TEST(Sim, StepHeightOnTheImageMatchesTheSample) {
  // 100 nm steps, 10 um pitch over 20 um: two periods per line.
  const SimResult r = RunJob(SmallJob("steps_100", 3));
  for (int d = 0; d < 2; ++d) {
    const StepMetrics& m = r.steps[d];
    EXPECT_GE(m.edges, 6 * 3);
    EXPECT_NEAR(m.height_true_m, 100e-9, 1e-9);
    EXPECT_NEAR(m.height_rel_error, 0.0, 0.03) << "direction " << d;
  }
  EXPECT_EQ(r.contact_losses, 0u);
  // The height from the true z equals the control-voltage image (no creep on thesis-rig).
  const Image& a = r.images[kTrace][kHeightVz];
  const Image& b = r.images[kTrace][kHeightZ];
  for (size_t k = 0; k < a.z.size(); ++k) ASSERT_NEAR(a.z[k], b.z[k], 1e-12);
}

TEST(Sim, SameSeedGivesBitIdenticalFiles) {
  const std::string d1 = ::testing::TempDir() + "/sim_det_a", d2 = ::testing::TempDir() + "/sim_det_b",
                    d3 = ::testing::TempDir() + "/sim_det_c";
  for (const auto& [dir, seed] : {std::pair{d1, 5}, std::pair{d2, 5}, std::pair{d3, 6}}) {
    SimSetup s;
    const SimResult r = RunJob(SmallJob("si_steps_530", seed), &s);
    std::string cmd = "mkdir -p " + dir;
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    ASSERT_TRUE(WriteOutputs(s, r, dir).ok());
  }
  for (const char* f : {"/trace_height.gsf", "/retrace_error.gsf", "/trace_height.png", "/summary.json"}) {
    const std::string a = Slurp(d1 + f), b = Slurp(d2 + f), c = Slurp(d3 + f);
    ASSERT_FALSE(a.empty()) << f;
    EXPECT_EQ(a, b) << f;
  }
  EXPECT_NE(Slurp(d1 + "/trace_error.gsf"), Slurp(d3 + "/trace_error.gsf"));  // noise differs
  // The seed and the job's parameters are in the .gsf header.
  const std::string h = Slurp(d1 + "/trace_height.gsf");
  EXPECT_NE(h.find("Seed = 5\n"), std::string::npos);
  EXPECT_NE(h.find("job/scan/lines = 6\n"), std::string::npos);
  EXPECT_NE(h.find("job/controller/params/ki = 700\n"), std::string::npos);
}
