// Configure(): the job's sample, tip dilation, plant, lateral calibration, set-point, trajectory
// check, controller and start position (sim.hpp), or the refusal naming the field.
#include <algorithm>
#include <cmath>

#include "afm/scan/replay.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {
namespace {

// Lateral calibration of a plant without a known k_xy: hold Vx = 1 V for 50 ms and read x.
double CalibrateKxy(physics::Plant& plant) {
  physics::PlantInput in;
  physics::PlantOutput out;
  in.vx_V = 1.0;
  const int n = static_cast<int>(0.05 / plant.sample_period_s());
  plant.Reset(0);
  for (int k = 0; k < n; ++k) plant.Step(in, &out);
  plant.Reset(0);
  return out.x_m;
}

}  // namespace

Result<SimSetup> Configure(const Job& job) {
  SimSetup s;
  s.job = job;
  auto sample = physics::Sample::Create(job.sample);
  if (!sample.ok()) return sample.status().WithPrefix("job.sample");
  s.sample = std::make_unique<physics::Sample>(std::move(*sample));
  const RasterParams& sp = job.scan;
  // Start position (x_frac 0, line 0) in scanner coordinates, for the start gap.
  const double a = sp.angle_deg * 3.14159265358979323846 / 180.0;
  const double u0 = -0.5 * sp.size_x_m, w0 = (0.5 / sp.lines - 0.5) * sp.size_y_m;
  const double x0 = sp.center_x_m + u0 * std::cos(a) - w0 * std::sin(a);
  const double y0 = sp.center_y_m + u0 * std::sin(a) + w0 * std::cos(a);
  const physics::Topography* topo = s.sample.get();
  if (job.tip_dilation != "none") {
    physics::DilationGrid g;
    const double margin = 0.05 * sp.size_x_m + 4 * job.tip.radius_m;
    g.x_min_m = sp.center_x_m - 0.5 * sp.size_x_m - margin;
    g.x_max_m = sp.center_x_m + 0.5 * sp.size_x_m + margin;
    g.dx_m = std::min(5e-9, sp.size_x_m / sp.pixels / 4);
    g.y_m.clear();
    for (int l = 0; l < sp.lines; ++l) g.y_m.push_back(sp.center_y_m + ((l + 0.5) / sp.lines - 0.5) * sp.size_y_m);
    if (sp.lines == 1 || sp.size_y_m == 0) g.y_m = {sp.center_y_m};
    g.mode = job.tip_dilation == "full" ? physics::FootprintMode::kFull2d : physics::FootprintMode::kProfile;
    auto d = physics::DilatedSurface::Compute(*s.sample, job.tip, g);
    if (!d.ok()) return d.status().WithPrefix("job.options.tip_dilation");
    s.dilated = std::make_unique<physics::DilatedSurface>(std::move(*d));
    topo = s.dilated.get();
  }
  physics::Profile prof = job.profile;
  // The surface's mid level touches at Vz = 0 (the scan uses the Z range symmetrically); the
  // engage starts at the Vz that leaves start_gap between the tip and the surface at the start.
  const double hmid = 0.5 * (s.sample->pattern_min() + s.sample->pattern_max()) +
                      (s.sample->params().offset_m + s.sample->params().slope_x * x0 + s.sample->params().slope_y * y0);
  // Modal plants start at rest at any Vz (SetSteadyState); other plants start at Vz = 0, so there
  // the start gap is set at Vz = 0 instead.
  const bool modal = prof.kind == "modal";
  const double gap0 = modal ? hmid : job.engage.start_gap_m + topo->Height(x0, y0);
  prof.modal.gap0_m = gap0;
  prof.physical.gap0_m = gap0;
  auto plant = physics::CreatePlant(prof, topo);
  if (!plant.ok()) return plant.status().WithPrefix("job.profile");
  s.plant = std::move(*plant);
  const physics::PlantCalibration facts = s.plant->calibration();
  if (std::isfinite(facts.k_xy_m_per_V)) {
    s.k_xy_m_per_V = facts.k_xy_m_per_V;
    s.k_xy_source = "profile (modal k_xy)";
  } else {
    s.k_xy_m_per_V = CalibrateKxy(*s.plant);
    s.k_xy_source = "calibrated (x after 50 ms at Vx = 1 V)";
  }
  s.k_cantilever_N_per_m = facts.k_cantilever_N_per_m;
  if (!(std::fabs(s.k_xy_m_per_V) > 0)) return Status::FailedPrecondition("job.profile: lateral calibration failed (k_xy = 0)");
  s.setpoint_defl_V = job.setpoint.is_force ? job.setpoint.value / s.k_cantilever_N_per_m * s.plant->psd_V_per_m() : job.setpoint.value;
  if (!(s.setpoint_defl_V > 0 && s.setpoint_defl_V < 10))
    return Status::InvalidArgument("job.setpoint: the set-point is " + std::to_string(s.setpoint_defl_V) +
                                   " V of deflection signal (allowed (0, 10) V)");
  // Scan trajectory validity (and the longest pass, for the controller's buffers).
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = s.plant->sample_period_s();
  auto traj = RasterTrajectory::Create(sp, cal);
  if (!traj.ok()) return Status::Make(traj.code(), "job." + traj.message());
  const double vmin = sp.trace_speed() * (sp.variable.enabled ? sp.variable.min_factor : 1.0);
  auto c = CreateJobController(job.EffectiveControllerSpec(), s.plant->sample_period_s(), traj->PassSamples(vmin) + 16);
  if (!c.ok()) return c.status();
  s.controller = std::move(*c);
  s.plant->Reset(job.seed);
  s.vz_start_V = modal ? (gap0 - topo->Height(x0, y0) - job.engage.start_gap_m) / s.plant->k_zp_m_per_V() : 0.0;
  if (!(std::fabs(s.vz_start_V) < 10.0))
    return Status::InvalidArgument("job.engage.start_gap_nm: the start position needs Vz = " + std::to_string(s.vz_start_V) +
                                   " V, outside the +-10 V range");
  if (!job.replay_recording.empty()) {
    auto rec = LoadRasterRecording(job.replay_recording);
    if (!rec.ok()) return rec.status().WithPrefix("job.replay.recording");
    const double T = s.plant->sample_period_s();
    if (std::fabs(rec->sample_period_s - T) > 1e-9 * T)
      return Status::InvalidArgument("job.replay.recording: sample rate " + std::to_string(1.0 / rec->sample_period_s) +
                                     " Hz differs from the job's instrument (" + std::to_string(1.0 / T) + " Hz)");
    auto replay = std::make_unique<ReplayPlant>(std::move(*rec), std::move(s.plant));
    s.replay = &replay->recording();
    s.plant = std::move(replay);
  }
  return s;
}

}  // namespace afm::scan
