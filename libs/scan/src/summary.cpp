// AssembleResult(): images, step metrics and the afm-sim-summary/1 JSON (sim.hpp).
#include <algorithm>
#include <cmath>

#include "afm/scan/recorder.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {

SimResult AssembleResult(const Job& job, const SequenceResult& q, const ImageAssembler& img) {
  SimResult r;
  const RasterParams& sp = job.scan;
  r.engage = q.engage;
  r.vz_ref_V = q.vz_ref_V;
  r.engage.curve = Curve();
  r.retract = q.retract;
  r.setpoint_V = q.setpoint_V;
  r.e_rms0_V = q.e_rms0_V;
  r.n_epp_V = q.n_epp_V;
  r.scan_time_s = q.scan_time_s;
  r.planned_scan_time_s = q.planned_scan_time_s;
  r.pass_speeds_m_s = q.pass_speeds_m_s;
  r.samples = q.samples;
  for (int d = 0; d < 2; ++d) {
    for (int c = 0; c < kChannels; ++c) r.images[d][c] = img.Take(static_cast<Dir>(d), static_cast<Channel>(c));
    r.stats[d] = img.stats(static_cast<Dir>(d));
    r.steps[d] = MeasureSteps(r.images[d][kHeightVz], r.images[d][kTruth], d == kRetrace);
  }
  r.contact_losses = img.contact_losses();
  r.contact_lost_s = img.contact_lost_s();
  r.max_force_N = img.max_force_N();

  // Summary (deterministic: only simulated quantities).
  const double spm = q.psd_V_per_m;
  Json sum;
  sum["schema"] = "afm-sim-summary/1";
  sum["job_schema"] = kJobSchema;
  sum["seed"] = job.seed;
  sum["profile"] = job.profile_name;
  sum["controller"] = job.EffectiveControllerSpec();
  sum["psd_V_per_m"] = spm;
  sum["k_zp_m_per_V"] = q.k_zp_m_per_V;
  sum["k_xy_m_per_V"] = q.k_xy_m_per_V;
  sum["k_xy_source"] = q.k_xy_source;
  sum["setpoint"] = {
      {"psd_V", r.setpoint_V}, {"deflection_V", q.setpoint_defl_V}, {"force_nN", q.setpoint_defl_V / spm * q.k_cantilever_N_per_m * 1e9}};
  sum["engage"] = {{"reached", r.engage.reached},
                   {"baseline_V", r.engage.baseline_V},
                   {"baseline_rms_V", r.engage.baseline_rms_V},
                   {"vz_contact_V", r.engage.vz_contact_V},
                   {"vz_setpoint_V", r.engage.vz_end_V},
                   {"pull_in", r.engage.pull_in},
                   {"pull_in_deflection_V", r.engage.pull_in_defl_V},
                   {"dc_gain_V_per_V", r.engage.dc_gain_V_per_V},
                   {"time_s", r.engage.time_s},
                   {"settle_e_rms_V", r.e_rms0_V},
                   {"settle_noise_pp_V", r.n_epp_V}};
  const char* dn[2] = {"trace", "retrace"};
  Json dirs;
  for (int d = 0; d < 2; ++d) {
    const PassStats& ps = r.stats[d];
    Json dj;
    dj["samples"] = ps.samples;
    dj["max_setpoint_error_V"] = ps.max_abs_error_V;
    dj["rms_setpoint_error_V"] = ps.rms_error_V();
    dj["max_setpoint_error_A"] = ps.max_abs_error_V / spm * 1e10;
    dj["rms_setpoint_error_A"] = ps.rms_error_V() / spm * 1e10;
    dj["steps"] = r.steps[d].ToJson();
    dirs[dn[d]] = dj;
  }
  sum["scan"] = dirs;
  const double mx = std::max(r.stats[0].max_abs_error_V, r.stats[1].max_abs_error_V);
  const uint64_t n = r.stats[0].samples + r.stats[1].samples;
  sum["max_setpoint_error_V"] = mx;
  sum["rms_setpoint_error_V"] = n ? std::sqrt((r.stats[0].sum_sq_error_V2 + r.stats[1].sum_sq_error_V2) / n) : 0.0;
  sum["contact_losses"] = r.contact_losses;
  sum["contact_lost_s"] = r.contact_lost_s;
  sum["max_contact_force_nN"] = r.max_force_N * 1e9;
  sum["scan_time_s"] = r.scan_time_s;
  sum["constant_speed_scan_time_s"] = r.planned_scan_time_s;
  sum["scan_time_overhead"] = r.planned_scan_time_s > 0 ? r.scan_time_s / r.planned_scan_time_s - 1.0 : 0.0;
  sum["trace_speed_um_s"] = sp.trace_speed() * 1e6;
  if (sp.variable.enabled && !r.pass_speeds_m_s.empty()) {
    double s1 = 0, lo = 1e300, hi = 0;
    for (double v : r.pass_speeds_m_s) {
      s1 += v;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    sum["variable_speed"] = {{"mean_speed_um_s", s1 / r.pass_speeds_m_s.size() * 1e6},
                             {"min_speed_um_s", lo * 1e6},
                             {"max_speed_um_s", hi * 1e6},
                             {"passes", r.pass_speeds_m_s.size()}};
  }
  sum["retract"] = {{"released", r.retract.released},
                    {"pull_off_deflection_V", r.retract.pull_off_defl_V},
                    {"pull_off_force_nN", r.retract.pull_off_defl_V / spm * q.k_cantilever_N_per_m * 1e9}};
  sum["samples"] = r.samples;
  sum["controller_saturated_samples"] = q.saturated_samples;
  sum["controller_invalid_samples"] = q.invalid_samples;
  sum["controller_no_answer_samples"] = q.no_answer_samples;
  if (q.stopped) sum["stopped"] = q.stop_reason;
  if (q.plan_wait_samples > 0) sum["plan_wait_samples"] = q.plan_wait_samples;
  if (job.record) sum["recording"] = kRecordingRelPath;  // relative to the job folder
  if (!job.replay_recording.empty()) sum["replay"] = job.replay_recording;
  r.summary = sum;
  return r;
}

}  // namespace afm::scan
