// The air procedure (scan/air_run.hpp, tune/air.hpp; thesis 6.5 step 1) in one process: on
// thesis-rig-air and on the physical appendix-a it finds the scanner's first bending resonance
// within 2 % of the plant's (the truth is read here only, from the profiles), the probe never
// touches; and each stop reason: contact detected, SNR too low, resonance not found.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "afm/physics/profile.hpp"
#include "afm/physics/scanner.hpp"
#include "afm/scan/air_run.hpp"
#include "afm/scan/sim.hpp"

using namespace afm;

namespace {

std::string Dir(const std::string& name) {
  return std::filesystem::temp_directory_path().string() + "/afm-air-" + name + "-" + std::to_string(::getpid());
}

Json JobJson(const std::string& profile, double start_gap_nm) {
  return Json{{"schema", "afm-job/1"},
              {"profile", profile},
              {"sample", {{"builtin", "flat"}}},
              {"scan", {{"size_um", 2}, {"lines", 2}, {"pixels", 32}, {"speed_um_s", 2}, {"angle_deg", 0}}},
              {"setpoint", {{"psd_V", 0.1}}},
              {"engage", {{"start_gap_nm", start_gap_nm}, {"speed_um_s", 2}, {"settle_s", 0.05}}},
              {"controller", {{"name", "i"}, {"params", {{"ki", 300}}}}},
              {"seed", 1}};
}

scan::Job MakeJob(const Json& j) {
  auto job = scan::Job::FromJson(j);
  EXPECT_TRUE(job.ok()) << job.message();
  return *job;
}

// The run alone, for the truth columns and the plant's state after it.
struct TruthRun {
  bool touched = false, in_contact_after = true;
};
TruthRun RunForTruth(const scan::Job& job, const Json& injection) {
  auto s = scan::Configure(job);
  EXPECT_TRUE(s.ok()) << s.message();
  auto spec = scan::InjectionSpec::FromJson(scan::AirProcedureInjection(injection), "injection");
  EXPECT_TRUE(spec.ok()) << spec.message();
  auto r = scan::RunAirExperiment(*s, *spec, nullptr, nullptr);
  EXPECT_TRUE(r.ok()) << r.message();
  TruthRun t;
  for (uint8_t c : r->rec.contact) t.touched = t.touched || c != 0;
  physics::PlantInput in;
  in.vz_V = r->vz_hold_V - job.retract_m / s->plant->k_zp_m_per_V();
  physics::PlantOutput o;
  s->plant->Step(in, &o);
  t.in_contact_after = o.in_contact;
  return t;
}

// The truth, for the checks only: the air path's mode (modal) or the scanner's first bending mode
// with a Vz -> theta_y gain (physical).
double TrueFirstBending(const physics::Profile& p) {
  if (p.kind == "modal") return p.modal.air.bending_f_hz;
  const int m = p.physical.scanner.DominantMode(physics::ScannerModeKind::kBending, physics::kOutThetaY, physics::kVz);
  return m >= 0 ? p.physical.scanner.modes[m].f_hz : NAN;
}

// The procedure on a profile, 200 nm above a flat sample: w_r1 within 2 %, the tip untouched.
scan::AirProcedureResult FindsWithin2Percent(const std::string& profile) {
  const scan::Job job = MakeJob(JobJson(profile, 200));
  const std::string d = Dir(profile);
  auto r = scan::RunAirProcedure(job, Json::object(), d);
  std::filesystem::remove_all(d);
  EXPECT_TRUE(r.ok()) << r.message();
  if (!r.ok()) return {};
  auto prof = physics::LoadProfile(profile);
  EXPECT_TRUE(prof.ok());
  const double truth = TrueFirstBending(*prof);
  EXPECT_NEAR(r->air.f_r1_hz, truth, 0.02 * truth);
  EXPECT_GT(r->air.coherence_at_peak, 0.8);
  std::printf("[air %s] f_r1 %.2f Hz (truth %.0f), peak %.3g V/V, zeta %.4f, coherence %.3f, %.1f s\n", profile.c_str(), r->air.f_r1_hz,
              truth, r->air.peak_V_per_V, r->air.zeta, r->air.coherence_at_peak, r->instrument_s);
  const TruthRun t = RunForTruth(job, Json::object());
  EXPECT_FALSE(t.touched);
  EXPECT_FALSE(t.in_contact_after);
  return *r;
}

}  // namespace

TEST(AirProcedure, FindsTheFirstBendingResonanceOnThesisRigAir) {
  const scan::AirProcedureResult r = FindsWithin2Percent("thesis-rig-air");
  auto prof = physics::LoadProfile("thesis-rig-air");
  ASSERT_TRUE(prof.ok());
  const physics::ModalPlantParams& m = prof->modal;
  const double peak = std::abs(physics::AirPathResponse(m.air, m.psd_V_per_m(), m.k_zp_m_per_V, m.air.bending_f_hz));
  EXPECT_NEAR(r.air.peak_V_per_V, peak, 0.15 * peak) << "analytic peak " << peak;
}

// The physical plant sees the bending through its own parts (physical_plant.hpp): the eccentric
// scanner's theta_y at the holder and the cantilever modes driven by the base motion.
TEST(AirProcedure, FindsTheFirstBendingResonanceOnThePhysicalPlant) { (void)FindsWithin2Percent("appendix-a"); }

// 20 nm of start gap and 0.3 V RMS (40 nm of z per sigma): the tip touches and, held by the
// pull-off, stays; the procedure stops and the plant ends out of contact.
TEST(AirProcedure, StopsWhenTheTipTouches) {
  const scan::Job job = MakeJob(JobJson("thesis-rig-air", 20));
  const Json inj = {{"amplitude_V", 0.3}, {"duration_s", 1.0}};
  const std::string d = Dir("touch");
  auto r = scan::RunAirProcedure(job, inj, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_EQ(r.message().rfind("contact detected", 0), 0u) << r.message();
  const TruthRun t = RunForTruth(job, inj);
  EXPECT_TRUE(t.touched);  // the procedure's reason is true
  EXPECT_FALSE(t.in_contact_after);
}

TEST(AirProcedure, StopsWhenTheSnrIsTooLow) {
  const std::string d = Dir("snr");
  // thesis-rig has no air path: the PSD out of contact is its noise only.
  auto r = scan::RunAirProcedure(MakeJob(JobJson("thesis-rig", 200)), Json{{"duration_s", 1.0}}, d);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message().rfind("SNR too low", 0), 0u) << r.message();
  // A perturbation of 1 uV on thesis-rig-air.
  auto q = scan::RunAirProcedure(MakeJob(JobJson("thesis-rig-air", 200)), Json{{"amplitude_V", 1e-6}, {"duration_s", 1.0}}, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(q.ok());
  EXPECT_EQ(q.message().rfind("SNR too low", 0), 0u) << q.message();
}

// A scanner whose first bending mode is damped to zeta 0.7: the response is coherent (the lever's
// base-acceleration term) but no peak stands out.
TEST(AirProcedure, StopsWhenNoResonanceStandsOut) {
  const std::string d = Dir("none");
  std::filesystem::create_directories(d);
  auto doc = Json::parse(physics::EmbeddedProfiles().at("thesis-rig-air"), nullptr, true, true);
  doc["name"] = "thesis-rig-air-damped";
  doc["modal"]["air"]["bending_zeta"] = 0.7;
  const std::string path = d + "/damped.json";
  std::ofstream(path) << doc.dump();
  auto r = scan::RunAirProcedure(MakeJob(JobJson(path, 1000)), Json{{"amplitude_V", 0.5}, {"duration_s", 2.0}}, d);
  std::filesystem::remove_all(d);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.message().rfind("resonance not found", 0), 0u) << r.message();
}
