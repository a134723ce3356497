// Item "tune", second part: the instrument's own gain procedure (scan::RunGainProcedure, thesis
// 6.5 steps 2-5) on thesis-rig in one process, scored against the profile's truth, which only this
// scoring reads (the procedure sees the measured signals).
#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <sstream>

#include "afm/control/loop_analysis.hpp"
#include "afm/scan/auto_tune.hpp"
#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::AutoTune() {
  JobSpec js;
  js.sample = SampleSteps(530, -2.5);
  js.size_um = 10;
  js.lines = o.quick ? 2 : 8;
  js.pixels = 256;
  js.seed = o.seed;
  js.speed_um_s = 10;
  js.setpoint_psd_V = 0.02;
  js.controller = {{"name", "i"}, {"params", {{"ki", 300}}}};  // holds contact during the FRF experiment
  // Start 300 nm above the surface: thesis-rig's modal contact holds down to -0.42 V of
  // deflection (183 nm at 0.3 V/V and 131 nm/V), so a closer start begins inside adhesion.
  js.start_gap_nm = 300;
  auto job = Job::FromJson(js.ToJson(), "autotune");
  if (!job.ok()) return job.status();
  // Both forms of 6.5 step 3: the closed-loop injection FRF (the default) and the thesis's
  // open-loop FRF at the set-point (open_loop_frf.hpp); each scored on the same criteria.
  for (const bool open_loop : {false, true}) {
    const std::string sfx = open_loop ? "_open_loop" : "";
    const std::string dir =
        (std::filesystem::temp_directory_path() / ("afm-reproduce-autotune" + sfx + "-" + std::to_string(::getpid()))).string();
    const double t0 = Now();
    GainProcedureOptions go;
    go.open_loop_frf = open_loop;
    auto g = RunGainProcedure(*job, Json::object(), go, dir);
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
    if (!g.ok()) return g.status().WithPrefix(open_loop ? "auto tune (open-loop FRF)" : "auto tune");
    if (v) std::fprintf(stderr, "auto tune procedure%s: %.1f s\n", sfx.c_str(), Now() - t0);
    AFM_RETURN_IF_ERROR(ScoreAutoTune(js, *g, open_loop));
  }
  return Status::Ok();
}

Status ReproContext::ScoreAutoTune(const JobSpec& js, const GainProcedureResult& g, bool open_loop) {
  const std::string sfx = open_loop ? "_open_loop" : "";
  const tune::GainSelection& s = g.selection;
  // Truth (profiles/thesis-rig.json), for the score only.
  const double f_r1 = 380, f_z1 = 430, dc = 0.3, y_po = -prof.modal.pulloff_V;
  const double e_fr = std::fabs(g.modes.f_r1_hz / f_r1 - 1) / 0.02, e_fz = std::fabs(g.modes.f_z1_hz / f_z1 - 1) / 0.05;
  const double e_dc = std::fabs(g.approach.slope / dc - 1) / 0.05, e_po = std::fabs(g.approach.pull_off_y / y_po - 1) / 0.10;
  auto su_above = [&](double k) -> double {
    control::ControllerLti c = control::UnitIntegral(1.0 / prof.modal.sample_rate_hz);
    c.C *= k;
    c.D *= k;
    // The loop the scan runs: afm sim's lockstep (the command from the sample at t_k acts from
    // t_k on, d = 0; loop_analysis.hpp), which the procedure's sampled FRF measures.
    control::LoopOptions lo;
    lo.dt_s = 1.0 / prof.modal.sample_rate_hz;
    lo.computation_delay_samples = 0;
    auto r = control::AnalyzeLoop(c, prof.modal.tf, lo);
    return r.ok() ? SuCriterion(*r, std::min(f_r1, f_z1), dc) : NAN;
  };
  const double su = su_above(s.ki_per_s), su11 = su_above(1.1 * s.ki_per_s);
  // A scan with the tuned parameters (half v_max, as item 3) against the vendor PID at that speed.
  const double v_um_s = 0.5 * s.v_max_m_s * 1e6;
  JobSpec jt = js;
  jt.controller = {{"name", "i"}, {"params", {{"ki", s.ki_per_s}}}};
  jt.speed_um_s = v_um_s;
  jt.setpoint_psd_V = s.setpoint_V;
  auto rt = RunJob(jt, v, "auto-tuned I");
  if (!rt.ok()) return rt.status();
  JobSpec jv = jt;
  jv.controller = {{"name", "pid"}, {"params", {{"vendor", {{"P", 150}, {"I", 150}, {"D", 50}}}}}};
  jv.setpoint_psd_V = 1.0;
  auto rv = RunJob(jv, v, "vendor PID at the auto-tuned speed");
  if (!rv.ok()) return rv.status();
  const double ht = HeightErrRms(*rt, kTrace), hv = HeightErrRms(*rv, kTrace);
  const double losses = static_cast<double>(rt->r.contact_losses);
  const double worst =
      std::max({e_fr, e_fz, e_dc, e_po, su / 0.4, 0.4 / su11, losses > 0 ? 2.0 : 0.0, 1.5 / (hv / ht), g.instrument_s / 60.0});
  std::ostringstream n;
  if (open_loop)
    n << "scan::RunGainProcedure with the open-loop FRF on thesis-rig (approach, open-loop rounds at the set-point sized from it: "
      << FormatFixed(g.instrument_s, 1) << " s of experiments, modes, bisection) from the measured signals: f_r1 ";
  else
    n << "scan::RunGainProcedure on thesis-rig (approach, 12 s injection experiment, modes, bisection) from the measured signals: f_r1 ";
  n << "" << FormatFixed(g.modes.f_r1_hz, 1) << " Hz (truth 380), f_z1 " << FormatFixed(g.modes.f_z1_hz, 1) << " Hz (430), DC gain "
    << FormatFixed(g.approach.slope, 4) << " V/V (0.3), pull-off " << FormatFixed(g.approach.pull_off_y, 4) << " V (-0.42); ki "
    << FormatFixed(s.ki_per_s, 0) << " 1/s: max |Su| DCgain above w0 on the true plant " << FormatFixed(su, 3)
    << " (x1.1: " << FormatFixed(su11, 3) << "; bound 0.4); speeds " << FormatFixed(s.v_min_m_s * 1e6, 2) << " - "
    << FormatFixed(s.v_max_m_s * 1e6, 1) << " um/s at the 0.02 V set-point; scanned at half v_max (" << FormatFixed(v_um_s, 1)
    << " um/s): " << rt->r.contact_losses << " contact losses, RMS height error " << FormatFixed(ht * 1e9, 1)
    << " nm against the vendor PID's " << FormatFixed(hv * 1e9, 1) << " nm at the same speed; the procedure's experiments took "
    << FormatFixed(g.instrument_s, 1)
    << " s of instrument time (bound 60 s). ours = the worst criterion in units of its bound (<= 1: all met). Mode oscillation is "
       "not scored.";
  rep.rows.push_back(
      Row("auto_tune_thesis_rig" + sfx,
          std::string(open_loop ? "instrument's 6.5 procedure with the open-loop FRF (step 3 at the set-point)"
                                : "instrument's 6.5 procedure") +
              " on thesis-rig: worst of its criteria in units of their bounds (resonance 2 %, zero "
              "5 %, DC gain 5 %, pull-off 10 %, Su bound met and broken at 1.1 x, no contact loss, 1.5 x the vendor PID, 60 s)",
          "bounds", NAN, worst, "<= 1", n.str()));
  rep.rows.push_back(Row("auto_tune_thesis_rig" + sfx + "_ki",
                         std::string(open_loop ? "instrument's 6.5 procedure with the open-loop FRF" : "instrument's 6.5 procedure") +
                             " on thesis-rig: I gain",
                         "1/s", NAN, s.ki_per_s, "", ""));
  rep.rows.push_back(Row("auto_tune_thesis_rig" + sfx + "_height_ratio",
                         "RMS image height error, vendor PID / auto-tuned I at the auto-tuned speed", "ratio", NAN, hv / ht, "", ""));
  rep.details["auto_tune_thesis_rig" + sfx] = {{"procedure", g.ToJson()}, {"su_above_w0", su}, {"su_above_w0_1_1", su11}};
  rep.identification.push_back({std::string("instrument's 6.5 procedure (thesis-rig") + (open_loop ? ", open-loop FRF)" : ")"), n.str()});
  return Status::Ok();
}

}  // namespace afm::scan::repro
