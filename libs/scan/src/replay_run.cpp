// RunReplay(): a replay job's sequence (replay.hpp).
#include <cmath>

#include "afm/scan/replay.hpp"
#include "run_parts.hpp"

namespace afm::scan::detail {

Result<SequenceResult> RunReplay(SimSetup& s, const SequenceOptions& o) {
  if (s.replay == nullptr) return Status::FailedPrecondition("replay: the job's plant is not a replay");
  const RasterRecording& R = *s.replay;
  physics::Plant& plant = *s.plant;  // possibly paced by the service
  const double T = plant.sample_period_s();
  SequenceResult r;
  r.psd_V_per_m = plant.psd_V_per_m();
  r.k_zp_m_per_V = R.k_zp_m_per_V;
  r.k_xy_m_per_V = s.k_xy_m_per_V;
  r.k_xy_source = s.k_xy_source;
  r.k_cantilever_N_per_m = s.k_cantilever_N_per_m;
  r.setpoint_defl_V = s.setpoint_defl_V;
  plant.Reset(s.job.seed);
  s.controller->Reset();
  InProcessFeedback local(s.controller.get());
  FeedbackLink& link = o.feedback != nullptr ? *o.feedback : local;
  r.setpoint_V = R.size() ? R.setpoint_V[0] : 0.0;
  r.vz_ref_V = R.vz_ref_V;
  r.z_ref_m = R.z_ref_m;
  RasterStart rs;
  rs.vz_ref_V = R.vz_ref_V;
  rs.z_ref_m = R.z_ref_m;
  rs.k_zp_m_per_V = R.k_zp_m_per_V;
  rs.sample_period_s = T;
  rs.cal.k_xy_m_per_V = s.k_xy_m_per_V;
  rs.cal.sample_period_s = T;
  rs.cal.setpoint_V = r.setpoint_V;
  CountingSink count(o.observer->BeginRaster(rs));
  frames::SensorFrame f{};
  frames::ActuatorFrame a{};
  physics::PlantInput in{};
  physics::PlantOutput out{};
  int32_t prev_line = -2;
  uint8_t prev_dir = 255;
  int32_t sip = 0;
  uint64_t k = 0;
  for (; k < R.size(); ++k) {
    if (StopRequested(o)) break;
    plant.Step(in, &out);
    f.seq = k;
    f.time_s = R.t_s[k];
    f.psd_V = out.psd_V;
    f.lateral_psd_V = out.lateral_psd_V;
    f.x_m = out.x_m;
    f.y_m = out.y_m;
    f.z_m = out.z_m;
    f.vz_applied_V = R.vz_V[k];
    f.vz_height_V = R.vz_height_V[k];
    f.setpoint_V = R.setpoint_V[k];
    f.x_frac = R.x_frac[k];
    f.line = static_cast<int32_t>(R.line[k]);
    f.direction = static_cast<uint8_t>(R.direction[k]);
    const bool pass = f.direction == frames::kDirTrace || f.direction == frames::kDirRetrace;
    if (pass && (f.line != prev_line || f.direction != prev_dir)) sip = 0;
    f.sample_in_pass = pass ? sip++ : -1;
    prev_line = f.line;
    prev_dir = f.direction;
    f.flags = (pass && f.sample_in_pass == 0 ? frames::kSensorLineStart : 0u) | (k == 0 ? frames::kSensorRunStart : 0u) |
              (out.in_contact ? frames::kSensorInContact : 0u);
    (void)loop::ExchangeSample(link, f, &a);  // a held answer is counted by its kActNoAnswer flag
    count.OnSample(f, a, out);
  }
  o.observer->EndRaster(k == R.size() && !link.lost());
  r.raster_samples = k;
  r.samples = k;
  r.scan_time_s = static_cast<double>(k) * T;
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = T;
  if (auto probe = RasterTrajectory::Create(s.job.scan, cal); probe.ok()) r.planned_scan_time_s = PlannedScanTime(s.job.scan, *probe, T);
  r.saturated_samples = count.saturated;
  r.invalid_samples = count.invalid;
  r.no_answer_samples = count.no_answer;
  SetStopReason(link, "", o.stop, &r);
  return r;
}

}  // namespace afm::scan::detail
