#include "afm/loop/loop.hpp"

#include <cmath>

namespace afm::loop {

control::Measurement ToMeasurement(const frames::SensorFrame& f) noexcept {
  control::Measurement m;
  m.psd_V = f.psd_V;
  m.setpoint_V = f.setpoint_V;
  m.phase = static_cast<control::ScanPhase>(f.direction <= 3 ? f.direction : 0);
  m.line = f.line;
  m.sample_in_pass = f.sample_in_pass;
  m.x_frac = f.x_frac;
  return m;
}

bool InProcessLink::Send(const frames::SensorFrame& f) noexcept {
  if (c_ == nullptr) return false;
  if (f.flags & frames::kSensorRunStart) c_->Preset(f.vz_applied_V, f.setpoint_V, f.setpoint_V);
  pending_.seq = f.seq;
  pending_.vz_V = c_->Update(ToMeasurement(f));
  pending_.vz_height_V = c_->height_output();
  pending_.flags = c_->status() & 0xffffu;
  pending_.reserved = 0;
  have_ = true;
  return true;
}

bool InProcessLink::Receive(frames::ActuatorFrame* a) noexcept {
  if (!have_) return false;
  *a = pending_;
  have_ = false;
  return true;
}

bool ExchangeSample(SampleLink& link, const frames::SensorFrame& f, frames::ActuatorFrame* a) noexcept {
  uint32_t why = frames::kActNoAnswer;
  if (link.Send(f) && link.Receive(a) && a->seq == f.seq) {
    if (a->vz_V >= frames::kDacMin_V && a->vz_V <= frames::kDacMax_V) return true;  // false for NaN
    why |= frames::kActRefusedAnswer;
  }
  a->seq = f.seq;
  a->vz_V = f.vz_applied_V;
  a->vz_height_V = f.vz_height_V;
  a->flags = why;
  a->reserved = 0;
  return false;
}

RunStats RunLoop(physics::Plant& plant, SampleLink& link, Trajectory& traj, LoopState* st, SampleSink* sink,
                 uint64_t max_samples) noexcept {
  RunStats stats;
  const double dt = plant.sample_period_s();
  const uint64_t seq0 = st->seq;
  const double t0 = st->time_s;
  PlanSample plan;
  frames::SensorFrame f{};
  frames::ActuatorFrame a{};
  physics::PlantInput in;
  while (max_samples == 0 || stats.samples < max_samples) {
    if (!traj.Next(&plan)) break;
    in.vx_V = plan.vx_V;
    in.vy_V = plan.vy_V;
    in.vz_V = st->vz_V;
    st->vz_applied_V = st->vz_V;
    if (!std::isfinite(st->vz_height_V)) st->vz_height_V = st->vz_V;
    st->vz_height_applied_V = st->vz_height_V;
    plant.Step(in, &st->last);
    const physics::PlantOutput& o = st->last;
    f.seq = st->seq;
    // Time from the sample count (no accumulated rounding): t_{k+1}.
    f.time_s = t0 + static_cast<double>(st->seq - seq0 + 1) * dt;
    f.psd_V = o.psd_V;
    f.lateral_psd_V = o.lateral_psd_V;
    f.x_m = o.x_m;
    f.y_m = o.y_m;
    f.z_m = o.z_m;
    f.vz_applied_V = st->vz_V;
    f.vz_height_V = st->vz_height_V;
    f.setpoint_V = plan.setpoint_V;
    f.x_frac = plan.x_frac;
    f.line = plan.line;
    f.sample_in_pass = plan.sample_in_pass;
    f.direction = plan.direction;
    f.flags = plan.flags | (o.in_contact ? frames::kSensorInContact : 0u);
    if (!ExchangeSample(link, f, &a)) ++stats.no_answer;
    st->vz_V = a.vz_V;
    st->vz_height_V = std::isfinite(a.vz_height_V) ? a.vz_height_V : a.vz_V;
    traj.Observe(f, a);
    if (sink) sink->OnSample(f, a, o);
    ++st->seq;
    ++stats.samples;
  }
  st->time_s = t0 + static_cast<double>(st->seq - seq0) * dt;
  return stats;
}

}  // namespace afm::loop
