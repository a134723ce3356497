// End-to-end jobs on thesis-rig (small rasters, a few seconds): flat sample -> flat image, step
// height on the image against the true sample, engage at the set-point, determinism.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <iostream>
#include <sstream>

#include "afm/recording/recording.hpp"
#include "afm/scan/io.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;
using namespace afm::scan;

namespace {
Json SmallJob(const std::string& sample, uint64_t seed) {
  // "steps_100": 100 nm vertical steps, 10 um pitch: the deflection excursion at a falling edge
  // (100 nm x 2.29e6 V/m = 0.23 V) stays above the pull-off (-0.42 V), so contact is kept.
  const Json s = sample == "steps_100" ? Json{{"type", "steps"}, {"height_nm", 100}, {"pitch_um", 10}} : Json{{"builtin", sample}};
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

// options.record: the raster with every channel as afm-recording/1, readable by the doctor: one
// row per raster sample, the input the applied Vz, the output the PSD, time strictly increasing
// at the sample rate; the image is unchanged by recording.
TEST(Sim, RecordOptionWritesTheRasterAsAnAfmRecording) {
  Json j = SmallJob("si_steps_530", 5);
  j["scan"]["lines"] = 2;
  j["options"] = {{"record", true}};
  auto job = Job::FromJson(j, "job");
  ASSERT_TRUE(job.ok()) << job.message();
  EXPECT_TRUE(job->record);
  auto s = Configure(*job);
  ASSERT_TRUE(s.ok());
  const std::string dir = ::testing::TempDir() + "/sim_record";
  auto r = RunSim(*s, dir + "/recording/recording.json");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->summary["recording"], "recording/recording.json");
  auto rec = recording::LoadRecording(dir + "/recording/recording.json");
  ASSERT_TRUE(rec.ok()) << rec.message();
  EXPECT_EQ(rec->input_name, "vz_V");
  EXPECT_EQ(rec->output_name, "psd_V");
  EXPECT_DOUBLE_EQ(rec->sample_rate_hz, 60000.0);
  EXPECT_EQ(static_cast<long long>(rec->size()), std::llround(r->scan_time_s * 60000.0));  // every raster sample
  EXPECT_EQ(rec->nominal_form, "profile thesis-rig");
  const std::string head = Slurp(dir + "/recording/recording.csv").substr(0, 300);
  for (const char* c : {"t_s,vz_V,psd_V,vz_command_V", "x_m", "line", "direction", "force_N_truth", "in_contact_truth"})
    EXPECT_NE(head.find(c), std::string::npos) << c;
  j["options"] = Json::object();
  const SimResult plain = RunJob(j);
  EXPECT_EQ(plain.images[kTrace][kHeightVz].z, r->images[kTrace][kHeightVz].z);
  // A non-boolean value is refused naming the field.
  j["options"] = {{"record", "yes"}};
  auto bad = Job::FromJson(j, "job");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("job.options.record"), std::string::npos) << bad.message();
}
