// Reproduction item 3 (thesis 6.5): vendor PID vs the I tuned by 6.5.
#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "reproduce_parts.hpp"

namespace afm::scan::repro {

Status ReproContext::Pid() {
  const Json vendor_pid = {{"name", "pid"}, {"params", {{"vendor", {{"P", 150}, {"I", 150}, {"D", 50}}}}}};
  JobSpec js;
  js.sample = SampleSteps(530, -2.5);
  js.size_um = 10;
  js.lines = o.quick ? 2 : 8;
  js.pixels = 256;
  js.seed = o.seed;
  // Vendor: 4 Hz line rate (80 um/s), large set-point.
  js.speed_um_s = 2 * 10 * 4.0;
  js.setpoint_psd_V = 1.0;
  js.controller = vendor_pid;
  auto rv = RunJob(js, v, "vendor PID 4 Hz");
  if (!rv.ok()) return rv.status();
  // Thesis 6.5 steps 2 and 5 for the tuned I: the pull-off deflection y_po from an approach at
  // the small set-point and a retract past pull-off, then the scan-speed range (6.25, 6.26).
  js.setpoint_psd_V = 0.02;
  js.controller = {{"name", "i"}, {"params", {{"ki", pid.ki_bisection}}}};
  JobSpec probe = js;
  probe.lines = 1;
  probe.size_um = 0.5;
  probe.pixels = 16;
  probe.speed_um_s = 1.0;
  auto rp = RunJob(probe, v, "tuned I: pull-off probe");
  if (!rp.ok()) return rp.status();
  auto tprof = physics::LoadProfile("thesis-rig");
  if (!tprof.ok()) return tprof.status();
  const double y_po = rp->r.retract.pull_off_defl_V;
  const double margin_V = js.setpoint_psd_V - y_po;
  auto range =
      control::ScanSpeedRangeI(margin_V, tprof->tip_half_angle_rad, pid.ki_bisection, rp->k_zp, tprof->tip_radius_m, pid.w3db_bisection_hz);
  if (!range.ok()) return range.status();
  // Speed: the thesis's 2 Hz (40 um/s) or half of v_max, whichever is slower (a factor 2 between
  // the steady ramp error and the pull-off margin, for the I loop's transient at the edges).
  const double v_thesis_um_s = 2 * 10 * 2.0;
  const double v_tuned_um_s = std::min(v_thesis_um_s, 0.5 * range->v_max_m_s * 1e6);
  js.speed_um_s = v_tuned_um_s;
  const double line_hz = v_tuned_um_s / (2 * 10);
  auto rt = RunJob(js, v, "tuned I " + FormatFixed(line_hz, 2) + " Hz");
  if (!rt.ok()) return rt.status();
  // The same tuned I at the thesis's 2 Hz, outside our speed range (information row).
  js.speed_um_s = v_thesis_um_s;
  auto r2 = RunJob(js, v, "tuned I 2 Hz");
  if (!r2.ok()) return r2.status();
  // And the vendor PID at the tuned I's speed (information row: how much is speed alone).
  JobSpec jv = js;
  jv.speed_um_s = v_tuned_um_s;
  jv.setpoint_psd_V = 1.0;
  jv.controller = vendor_pid;
  auto rvs = RunJob(jv, v, "vendor PID at the tuned I's speed");
  if (!rvs.ok()) return rvs.status();
  const double hv = HeightErrRms(*rv, kTrace), ht = HeightErrRms(*rt, kTrace), h2 = HeightErrRms(*r2, kTrace);
  const double hvs = HeightErrRms(*rvs, kTrace);
  const double fv = rv->r.max_force_N, ft = rt->r.max_force_N;
  const double ratio = std::min(hv / ht, fv / ft);
  const double t_vendor = rv->r.scan_time_s, t_tuned = rt->r.scan_time_s;
  std::ostringstream n;
  n << "RMS height error " << FormatFixed(hv * 1e9, 1) << " nm (vendor PID, 4 Hz) vs " << FormatFixed(ht * 1e9, 1) << " nm (tuned I, "
    << FormatFixed(line_hz, 2) << " Hz), maximum contact force " << FormatFixed(fv * 1e9, 1) << " vs " << FormatFixed(ft * 1e9, 1)
    << " nN. The thesis gives no numbers (\"more faithfully with far less force\"). Vendor gains mapped as in "
       "docs/controllers.md (2^-14 per sample at 60 kHz: ki 549.3 1/s, kp 9.2e-3, kd 5.1e-8 s, 500 Hz roll-off, eq. 6.20); "
       "its 1.7 uN set-point would be 45 um of deflection on the 0.038 N/m cantilever, so we use 1 V (437 nm, 16.6 nN), "
       "the tuned I 0.02 V (8.7 nm, 0.33 nN). The tuned I follows 6.5 throughout: ki "
    << FormatFixed(pid.ki_bisection, 0) << " 1/s (bisection on the measured FRF), pull-off y_po " << FormatFixed(y_po, 3)
    << " V measured on approach and retract (thesis -0.42 V), speed range " << FormatFixed(range->v_min_m_s * 1e6, 1) << " - "
    << FormatFixed(range->v_max_m_s * 1e6, 1) << " um/s (6.25 with a_p = 20 deg, 6.26 with R_p = 20 nm and the Su bandwidth "
    << FormatFixed(pid.w3db_bisection_hz, 0) << " Hz; thesis 9.2 - 307 um/s with ki 4600 1/s), scanned at half v_max, "
    << FormatFixed(v_tuned_um_s, 1)
    << " um/s. The thesis ran its I at 2 Hz (40 um/s), inside its range; ours is 5 times "
       "narrower because thesis-rig's assumed 2 % damped 380 Hz mode limits ki to about 1000 1/s, and at 40 um/s our tuned I "
       "loses contact after the falling edges (row pid_vs_i_2hz_height_ratio). The price is scan time: "
    << FormatFixed(t_tuned, 2) << " s against the vendor's " << FormatFixed(t_vendor, 2) << " s for the same lines.";
  rep.rows.push_back(Row("pid_vs_i", "vendor PID / tuned I: min of (RMS image height error ratio, maximum force ratio)", "ratio", NAN,
                         ratio, "> 1", n.str()));
  rep.rows.push_back(Row("pid_vs_i_height_ratio", "RMS image height error, vendor PID / tuned I", "ratio", NAN, hv / ht, "", ""));
  rep.rows.push_back(Row("pid_vs_i_force_ratio", "maximum contact force, vendor PID / tuned I", "ratio", NAN, fv / ft, "", ""));
  rep.rows.push_back(Row("pid_vs_i_height_nm", "RMS image height error, vendor PID (tuned I in the note)", "nm", NAN, hv * 1e9, "",
                         "tuned I " + FormatFixed(ht * 1e9, 2) + " nm"));
  rep.rows.push_back(Row("pid_vs_i_force_nN", "maximum contact force, vendor PID (tuned I in the note)", "nN", NAN, fv * 1e9, "",
                         "tuned I " + FormatFixed(ft * 1e9, 2) + " nN"));
  rep.rows.push_back(Row("pid_vs_i_step_height_pct", "step height error in the image (plateau means), vendor PID", "%", NAN,
                         100 * std::fabs(rv->r.steps[kTrace].height_rel_error), "",
                         "tuned I " + FormatFixed(100 * std::fabs(rt->r.steps[kTrace].height_rel_error), 3) + " %"));
  rep.rows.push_back(Row("pid_vs_i_contact_losses", "contact losses, vendor PID (tuned I in the note)", "count", NAN,
                         static_cast<double>(rv->r.contact_losses), "",
                         "tuned I " + std::to_string(rt->r.contact_losses) + " (" + FormatFixed(rt->r.contact_lost_s * 1e3, 1) + " ms)"));
  rep.rows.push_back(
      Row("pid_vs_i_pull_off_V", "pull-off deflection y_po (6.5 step 2), relative to the free baseline", "V", -0.42, y_po, "", ""));
  rep.rows.push_back(Row("pid_vs_i_v_max", "tuned I: upper scan speed (6.25, steepest slope at 20 deg)", "um/s", 307,
                         range->v_max_m_s * 1e6, "", "ki " + FormatFixed(pid.ki_bisection, 0) + " 1/s (thesis 4600)"));
  rep.rows.push_back(Row("pid_vs_i_v_min", "tuned I: lower scan speed (6.26, 4 R_p f)", "um/s", 9.2, range->v_min_m_s * 1e6, "",
                         "f = Su -3 dB bandwidth " + FormatFixed(pid.w3db_bisection_hz, 0) + " Hz (thesis 115 Hz)"));
  rep.rows.push_back(Row("pid_vs_i_2hz_height_ratio",
                         "RMS image height error, vendor PID / tuned I at the thesis's 2 Hz (outside our range)", "ratio", NAN, hv / h2, "",
                         "tuned I at 40 um/s: " + FormatFixed(h2 * 1e9, 1) + " nm, " + std::to_string(r2->r.contact_losses) +
                             " contact losses (" + FormatFixed(r2->r.contact_lost_s * 1e3, 0) +
                             " ms): its ramp error v cot(a_p)/(ki k_zp) "
                             "exceeds the margin to pull-off"));
  rep.rows.push_back(Row("pid_vs_i_same_speed_height_ratio", "RMS image height error, vendor PID / tuned I, both at the tuned I's speed",
                         "ratio", NAN, hvs / ht, "",
                         "vendor PID at " + FormatFixed(v_tuned_um_s, 1) + " um/s: " + FormatFixed(hvs * 1e9, 1) + " nm, maximum force " +
                             FormatFixed(rvs->r.max_force_N * 1e9, 1) + " nN"));
  rep.details["pid_vs_i"] = {{"vendor", rv->r.summary}, {"tuned_i", rt->r.summary}};
  Figure f;
  f.title =
      "Vendor PID (4 Hz, 1 V set-point) vs tuned I (6.5: " + FormatFixed(line_hz, 2) + " Hz, 0.02 V): height image - truth, middle line";
  Panel p;
  p.xlabel = "x (um)";
  p.ylabel = "nm";
  const int row = rv->r.images[kTrace][kHeightVz].ny / 2;
  p.series = {MkSeries("vendor PID", RowX(rv->r.images[kTrace][kHeightVz]), HeightErrRow(*rv, kTrace, row), "#d62728"),
              MkSeries("tuned I", RowX(rt->r.images[kTrace][kHeightVz]), HeightErrRow(*rt, kTrace, row), "#1f77b4")};
  f.panels = {p};
  rep.figures.push_back({"pid_vs_i.svg", f});
  return Status::Ok();
}

}  // namespace afm::scan::repro
