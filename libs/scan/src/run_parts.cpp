#include "run_parts.hpp"

#include <algorithm>
#include <cmath>

#include "afm/scan/sequence.hpp"

namespace afm::scan::detail {

bool StopRequested(const SequenceOptions& o) {
  return (o.stop != nullptr && o.stop->load()) || (o.feedback != nullptr && o.feedback->lost());
}

Status EngageAndSettle(SimSetup& s, FeedbackLink& link, const std::atomic<bool>* stop, SequenceResult* rp, loop::LoopState* stp,
                       double* vx0, double* vy0, CountingSink* count, int start_line) {
  SequenceResult& r = *rp;
  loop::LoopState& st = *stp;
  physics::Plant& plant = *s.plant;
  const double T = plant.sample_period_s();
  r.psd_V_per_m = plant.psd_V_per_m();
  r.k_zp_m_per_V = plant.k_zp_m_per_V();
  r.k_xy_m_per_V = s.k_xy_m_per_V;
  r.k_xy_source = s.k_xy_source;
  r.k_cantilever_N_per_m = s.k_cantilever_N_per_m;
  r.setpoint_defl_V = s.setpoint_defl_V;
  plant.Reset(s.job.seed);
  // Plants without a preset start at rest at Vz = 0 (Configure placed the gap for that).
  (void)plant.Preset(s.vz_start_V, false);
  s.controller->Reset();
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = T;
  auto probe = RasterTrajectory::Create(s.job.scan, cal);
  if (!probe.ok()) return probe.status();
  probe->Position(0.0, start_line, vx0, vy0);
  st.vz_V = s.vz_start_V;
  auto eng = Engage(plant, &st, *vx0, *vy0, s.setpoint_defl_V, s.job.engage);
  if (!eng.ok()) return eng.status();
  r.engage = std::move(*eng);
  r.setpoint_V = r.engage.baseline_V + s.setpoint_defl_V;
  std::vector<double> err;
  const uint64_t n_settle = std::max<uint64_t>(64, static_cast<uint64_t>(std::llround(s.job.engage.settle_s / T)));
  HoldTrajectory hold(*vx0, *vy0, r.setpoint_V, n_settle, &err);
  StoppableTrajectory hold_s(&hold, stop, &link);
  loop::RunLoop(plant, link, hold_s, &st, count);
  const size_t a = err.size() / 2;
  double s2 = 0, mn = 1e300, mx = -1e300;
  for (size_t i = a; i < err.size(); ++i) {
    s2 += err[i] * err[i];
    mn = std::min(mn, err[i]);
    mx = std::max(mx, err[i]);
  }
  r.e_rms0_V = std::sqrt(s2 / std::max<size_t>(1, err.size() - a));
  r.n_epp_V = std::max(mx - mn, 1e-6);
  return Status::Ok();
}

double PlannedScanTime(const RasterParams& sp, const RasterTrajectory& t, double T) {
  const int nt = t.PassSamples(sp.trace_speed());
  const int nr = t.PassSamples(sp.kind == "ramp" ? sp.trace_speed() * sp.flyback_factor : sp.trace_speed());
  return static_cast<double>(sp.lines) * (nt + nr) * T;
}

void SetStopReason(const FeedbackLink& link, const std::string& other_lost, const std::atomic<bool>* stop, SequenceResult* r) {
  if (link.lost()) {
    r->stopped = true;
    r->stop_reason = link.lost_reason();
  } else if (!other_lost.empty()) {
    r->stopped = true;
    r->stop_reason = other_lost;
  } else if (stop != nullptr && stop->load()) {
    r->stopped = true;
    r->stop_reason = "stop requested";
  }
}

}  // namespace afm::scan::detail
