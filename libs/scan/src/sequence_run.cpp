// RunSequence() and RunSim() (sim.hpp): engage, settle, raster, retract on the configured job.
#include <algorithm>
#include <cmath>

#include "afm/scan/raster_consumer.hpp"
#include "run_parts.hpp"

namespace afm::scan {

using detail::CountingSink;
using detail::EngageAndSettle;
using detail::InProcessFeedback;
using detail::PlannedScanTime;
using detail::SetStopReason;
using detail::StoppableTrajectory;
using detail::StopRequested;

Result<SequenceResult> RunSequence(SimSetup& s, const SequenceOptions& o) {
  if (o.observer == nullptr) return Status::InvalidArgument("RunSequence: no observer");
  if (!s.job.replay_recording.empty()) return detail::RunReplay(s, o);
  SequenceResult r;
  physics::Plant& plant = *s.plant;
  const RasterParams& sp = s.job.scan;
  const double T = plant.sample_period_s();
  InProcessFeedback local(s.controller.get());
  FeedbackLink& link = o.feedback != nullptr ? *o.feedback : local;
  loop::LoopState st;
  double vx0 = 0, vy0 = 0;
  CountingSink settle_count(nullptr);
  if (o.start_line < 0 || o.start_line >= sp.lines)
    return Status::InvalidArgument("start_line: " + std::to_string(o.start_line) + " outside [0, " + std::to_string(sp.lines) + ")");
  r.start_line = o.start_line;
  AFM_RETURN_IF_ERROR(EngageAndSettle(s, link, o.stop, &r, &st, &vx0, &vy0, &settle_count, o.start_line));
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = T;

  // Raster.
  cal.setpoint_V = r.setpoint_V;
  cal.e_rms0_V = r.e_rms0_V;
  cal.n_epp_V = r.n_epp_V;
  cal.dc_gain_V_per_V = r.engage.dc_gain_V_per_V > 0 ? r.engage.dc_gain_V_per_V : 1.0;
  auto traj = RasterTrajectory::Create(sp, cal);
  if (!traj.ok()) return traj.status();
  AFM_RETURN_IF_ERROR(traj->StartAt(o.start_line));
  r.vz_ref_V = st.vz_height_applied_V;
  r.z_ref_m = st.last.z_m;
  RasterStart rs;
  rs.vz_ref_V = r.vz_ref_V;
  rs.z_ref_m = r.z_ref_m;
  rs.k_zp_m_per_V = r.k_zp_m_per_V;
  rs.sample_period_s = T;
  rs.cal = cal;
  CountingSink raster_count(o.observer->BeginRaster(rs));
  const uint64_t seq0 = st.seq;
  std::string plan_lost;
  if (o.plans != nullptr) {
    PlanTrajectory remote(o.plans, vx0, vy0, r.setpoint_V, 2 * static_cast<size_t>(sp.lines) + 2);
    if (!StopRequested(o)) {
      StoppableTrajectory traj_s(&remote, o.stop, &link);
      loop::RunLoop(plant, link, traj_s, &st, &raster_count);
    }
    r.pass_speeds_m_s = remote.pass_speeds();
    r.plan_wait_samples = remote.wait_samples();
    if (remote.lost()) plan_lost = o.plans->lost_reason();
  } else {
    if (!StopRequested(o)) {
      StoppableTrajectory traj_s(&*traj, o.stop, &link);
      loop::RunLoop(plant, link, traj_s, &st, &raster_count);
    }
    r.pass_speeds_m_s = traj->pass_speeds();
  }
  o.observer->EndRaster(!StopRequested(o) && !link.lost() && plan_lost.empty());
  r.raster_samples = st.seq - seq0;
  r.scan_time_s = static_cast<double>(st.seq - seq0) * T;
  r.planned_scan_time_s = PlannedScanTime(sp, *traj, T);
  r.saturated_samples = settle_count.saturated + raster_count.saturated;
  r.invalid_samples = settle_count.invalid + raster_count.invalid;
  r.no_answer_samples = settle_count.no_answer + raster_count.no_answer;
  SetStopReason(link, plan_lost, o.stop, &r);

  auto ret = Retract(plant, &st, vx0, vy0, s.job.retract_m, s.job.retract_speed_m_s, r.engage.baseline_V);
  if (ret.ok()) r.retract = *ret;
  r.samples = st.seq;
  return r;
}

Result<SimResult> RunSim(SimSetup& s, const std::string& record_sidecar) {
  RasterConsumer raster(s.job, record_sidecar);
  SequenceOptions o;
  o.observer = &raster;
  auto q = RunSequence(s, o);
  if (!q.ok()) return q.status();
  AFM_RETURN_IF_ERROR(raster.status());
  AFM_RETURN_IF_ERROR(raster.Close());
  SimResult r = AssembleResult(s.job, *q, raster.image());
  r.engage.curve = std::move(q->engage.curve);
  return r;
}

}  // namespace afm::scan
