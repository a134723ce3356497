#include "afm/scan/sim.hpp"

#include "afm/scan/recorder.hpp"
#include "afm/scan/replay.hpp"

#include <algorithm>
#include <complex>
#include <cmath>
#include <limits>

#include "afm/control/registry.hpp"
#include "afm/core/plot.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/io.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::scan {
namespace {

// Closed-loop hold at a fixed position (settling before the scan), recording the error.
class HoldTrajectory final : public loop::Trajectory {
 public:
  HoldTrajectory(double vx, double vy, double sp, uint64_t n, std::vector<double>* err)
      : vx_(vx), vy_(vy), sp_(sp), n_(n), err_(err) {
    err_->reserve(n);
  }
  bool Next(loop::PlanSample* p) noexcept override {
    if (k_ >= n_) return false;
    ++k_;
    p->vx_V = vx_;
    p->vy_V = vy_;
    p->setpoint_V = sp_;
    p->x_frac = std::numeric_limits<double>::quiet_NaN();
    p->line = -1;
    p->sample_in_pass = -1;
    p->direction = frames::kDirNone;
    p->flags = k_ == 1 ? frames::kSensorRunStart : 0u;
    return true;
  }
  void Observe(const frames::SensorFrame& f, const frames::ActuatorFrame&) noexcept override {
    if (err_->size() < err_->capacity()) err_->push_back(f.psd_V - f.setpoint_V);
  }

 private:
  double vx_, vy_, sp_;
  uint64_t n_, k_ = 0;
  std::vector<double>* err_;
};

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

Series MakeSeries(const std::string& label, const std::vector<double>& x, const std::vector<double>& y,
                  const std::string& color, bool dashed = false) {
  Series s;
  s.label = label;
  s.x = x;
  s.y = y;
  s.color = color;
  s.dashed = dashed;
  return s;
}

}  // namespace

Result<SimSetup> Configure(const Job& job) {
  SimSetup s;
  s.job = job;
  auto sample = physics::Sample::Create(job.sample);
  if (!sample.ok()) return Status::Error("job.sample: " + sample.message());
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
    if (!d.ok()) return Status::Error("job.options.tip_dilation: " + d.message());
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
  if (!plant.ok()) return Status::Error("job.profile: " + plant.message());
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
  if (!(std::fabs(s.k_xy_m_per_V) > 0)) return Status::Error("job.profile: lateral calibration failed (k_xy = 0)");
  s.setpoint_defl_V = job.setpoint.is_force
                          ? job.setpoint.value / s.k_cantilever_N_per_m * s.plant->psd_V_per_m()
                          : job.setpoint.value;
  if (!(s.setpoint_defl_V > 0 && s.setpoint_defl_V < 10))
    return Status::Error("job.setpoint: the set-point is " + std::to_string(s.setpoint_defl_V) +
                         " V of deflection signal (allowed (0, 10) V)");
  // Scan trajectory validity (and the longest pass, for the controller's buffers).
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = s.plant->sample_period_s();
  auto traj = RasterTrajectory::Create(sp, cal);
  if (!traj.ok()) return Status::Error("job." + traj.message());
  const double vmin = sp.trace_speed() * (sp.variable.enabled ? sp.variable.min_factor : 1.0);
  control::ControllerContext ctx;
  ctx.sample_period_s = s.plant->sample_period_s();
  ctx.max_samples_per_pass = traj->PassSamples(vmin) + 16;
  ctx.path = "job.controller";
  auto c = control::ControllerRegistry::CreateFromSpec(job.EffectiveControllerSpec(), ctx);
  if (!c.ok()) return c.status();
  s.controller = std::move(*c);
  s.plant->Reset(job.seed);
  s.vz_start_V = modal ? (gap0 - topo->Height(x0, y0) - job.engage.start_gap_m) / s.plant->k_zp_m_per_V() : 0.0;
  if (!(std::fabs(s.vz_start_V) < 10.0))
    return Status::Error("job.engage.start_gap_nm: the start position needs Vz = " + std::to_string(s.vz_start_V) +
                         " V, outside the +-10 V range");
  if (!job.replay_recording.empty()) {
    auto rec = LoadRasterRecording(job.replay_recording);
    if (!rec.ok()) return Status::Error("job.replay.recording: " + rec.message());
    const double T = s.plant->sample_period_s();
    if (std::fabs(rec->sample_period_s - T) > 1e-9 * T)
      return Status::Error("job.replay.recording: sample rate " + std::to_string(1.0 / rec->sample_period_s) +
                           " Hz differs from the job's instrument (" + std::to_string(1.0 / T) + " Hz)");
    auto replay = std::make_unique<ReplayPlant>(std::move(*rec), std::move(s.plant));
    s.replay = &replay->recording();
    s.plant = std::move(replay);
  }
  return s;
}

namespace {

// Ends a run early when a stop is requested or the feedback link lost its controller.
class StoppableTrajectory final : public loop::Trajectory {
 public:
  StoppableTrajectory(loop::Trajectory* in, const std::atomic<bool>* stop, const FeedbackLink* link)
      : in_(in), stop_(stop), link_(link) {}
  bool Next(loop::PlanSample* p) noexcept override {
    if (stop_ != nullptr && stop_->load(std::memory_order_relaxed)) return false;
    if (link_ != nullptr && link_->lost()) return false;
    return in_->Next(p);
  }
  void Observe(const frames::SensorFrame& f, const frames::ActuatorFrame& a) noexcept override { in_->Observe(f, a); }

 private:
  loop::Trajectory* in_;
  const std::atomic<bool>* stop_;
  const FeedbackLink* link_;
};

// Counts the answers' status flags (the controller's own counters live in another process when
// the link is remote).
class CountingSink final : public loop::SampleSink {
 public:
  explicit CountingSink(loop::SampleSink* next) : next_(next) {}
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& a,
                const physics::PlantOutput& o) noexcept override {
    Count(a);
    if (next_) next_->OnSample(f, a, o);
  }
  void Count(const frames::ActuatorFrame& a) noexcept {
    if (a.flags & frames::kActNoAnswer) ++no_answer;
    if ((a.flags & (frames::kActSaturatedHigh | frames::kActSaturatedLow)) && !(a.flags & frames::kActRetracted)) ++saturated;
    if (a.flags & frames::kActInvalidInput) ++invalid;
  }
  uint64_t saturated = 0, invalid = 0, no_answer = 0;

 private:
  loop::SampleSink* next_;
};

class InProcessFeedback final : public FeedbackLink {
 public:
  explicit InProcessFeedback(control::Controller* c) : link_(c) {}
  bool Send(const frames::SensorFrame& f) noexcept override { return link_.Send(f); }
  bool Receive(frames::ActuatorFrame* a) noexcept override { return link_.Receive(a); }

 private:
  loop::InProcessLink link_;
};

bool StopRequested(const SequenceOptions& o) {
  return (o.stop != nullptr && o.stop->load()) || (o.feedback != nullptr && o.feedback->lost());
}

}  // namespace

namespace {

// Calibration facts, reset, baseline + engage, bumpless hand-over to the feedback link (first
// frame flagged kSensorRunStart) and settling at the set-point: the start of every run.
Status EngageAndSettle(SimSetup& s, FeedbackLink& link, const std::atomic<bool>* stop, SequenceResult* rp,
                       loop::LoopState* stp, double* vx0, double* vy0, CountingSink* count) {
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
  probe->Position(0.0, 0, vx0, vy0);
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

}  // namespace

namespace {

// The raster at constant speed without holds, s (the reference of the scan-time overhead).
double PlannedScanTime(const RasterParams& sp, const RasterTrajectory& t, double T) {
  const int nt = t.PassSamples(sp.trace_speed());
  const int nr = t.PassSamples(sp.kind == "ramp" ? sp.trace_speed() * sp.flyback_factor : sp.trace_speed());
  return static_cast<double>(sp.lines) * (nt + nr) * T;
}

// Why a run ended early, in order of precedence: a lost controller, a lost stream (plans,
// injection: other_lost), a stop request.
void SetStopReason(const FeedbackLink& link, const std::string& other_lost, const std::atomic<bool>* stop,
                   SequenceResult* r) {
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

// A replay job's "sequence": the recorded raster played open loop (replay.hpp).
Result<SequenceResult> RunReplay(SimSetup& s, const SequenceOptions& o) {
  if (s.replay == nullptr) return Status::Error("replay: the job's plant is not a replay");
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
    const bool answered = link.Send(f) && link.Receive(&a) && a.seq == f.seq && std::isfinite(a.vz_V);
    if (!answered) {
      a.seq = f.seq;
      a.vz_V = f.vz_applied_V;
      a.vz_height_V = f.vz_height_V;
      a.flags = frames::kActNoAnswer;
      a.reserved = 0;
    }
    count.OnSample(f, a, out);
  }
  o.observer->EndRaster();
  r.raster_samples = k;
  r.samples = k;
  r.scan_time_s = static_cast<double>(k) * T;
  RasterCalibration cal;
  cal.k_xy_m_per_V = s.k_xy_m_per_V;
  cal.sample_period_s = T;
  if (auto probe = RasterTrajectory::Create(s.job.scan, cal); probe.ok())
    r.planned_scan_time_s = PlannedScanTime(s.job.scan, *probe, T);
  r.saturated_samples = count.saturated;
  r.invalid_samples = count.invalid;
  r.no_answer_samples = count.no_answer;
  SetStopReason(link, "", o.stop, &r);
  return r;
}

}  // namespace

Result<SequenceResult> RunSequence(SimSetup& s, const SequenceOptions& o) {
  if (o.observer == nullptr) return Status::Error("RunSequence: no observer");
  if (!s.job.replay_recording.empty()) return RunReplay(s, o);
  SequenceResult r;
  physics::Plant& plant = *s.plant;
  const RasterParams& sp = s.job.scan;
  const double T = plant.sample_period_s();
  InProcessFeedback local(s.controller.get());
  FeedbackLink& link = o.feedback != nullptr ? *o.feedback : local;
  loop::LoopState st;
  double vx0 = 0, vy0 = 0;
  CountingSink settle_count(nullptr);
  AFM_RETURN_IF_ERROR(EngageAndSettle(s, link, o.stop, &r, &st, &vx0, &vy0, &settle_count));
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
  o.observer->EndRaster();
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
  // Raster samples to the image assembler and, when recording, to the recorder too.
  struct Tee final : loop::SampleSink {
    loop::SampleSink* a = nullptr;
    loop::SampleSink* b = nullptr;
    void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame& act,
                  const physics::PlantOutput& o) noexcept override {
      a->OnSample(f, act, o);
      if (b) b->OnSample(f, act, o);
    }
  };
  struct LocalObserver final : SequenceObserver {
    const Job* job = nullptr;
    std::string record;
    std::unique_ptr<ImageAssembler> img;
    std::unique_ptr<RasterRecorder> rec;
    Status rec_status = Status::Ok();
    Tee tee;
    loop::SampleSink* BeginRaster(const RasterStart& rs) override {
      img = std::make_unique<ImageAssembler>(job->scan, rs.k_zp_m_per_V, rs.vz_ref_V, rs.z_ref_m);
      img->set_sample_period(rs.sample_period_s);
      tee.a = img.get();
      if (!record.empty()) {
        auto r = RasterRecorder::Open(record, *job, rs);
        if (r.ok()) rec = std::move(*r);
        else rec_status = r.status();
      }
      tee.b = rec.get();
      return &tee;
    }
  } obs;
  obs.job = &s.job;
  obs.record = record_sidecar;
  SequenceOptions o;
  o.observer = &obs;
  auto q = RunSequence(s, o);
  if (!q.ok()) return q.status();
  if (!obs.rec_status.ok()) return obs.rec_status;
  if (obs.rec) AFM_RETURN_IF_ERROR(obs.rec->Close());
  SimResult r = AssembleResult(s.job, *q, *obs.img);
  r.engage.curve = std::move(q->engage.curve);
  return r;
}

SimResult AssembleResult(const Job& job, const SequenceResult& q, const ImageAssembler& img) {
  SimResult r;
  const RasterParams& sp = job.scan;
  r.engage = q.engage;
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
  sum["setpoint"] = {{"psd_V", r.setpoint_V},
                     {"deflection_V", q.setpoint_defl_V},
                     {"force_nN", q.setpoint_defl_V / spm * q.k_cantilever_N_per_m * 1e9}};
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
    for (double v : r.pass_speeds_m_s) { s1 += v; lo = std::min(lo, v); hi = std::max(hi, v); }
    sum["variable_speed"] = {{"mean_speed_um_s", s1 / r.pass_speeds_m_s.size() * 1e6},
                             {"min_speed_um_s", lo * 1e6}, {"max_speed_um_s", hi * 1e6},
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

Json SequenceResult::ToJson() const {
  Json j;
  j["schema"] = "afm-sequence-result/1";
  j["psd_V_per_m"] = psd_V_per_m;
  j["k_zp_m_per_V"] = k_zp_m_per_V;
  j["k_xy_m_per_V"] = k_xy_m_per_V;
  j["k_cantilever_N_per_m"] = k_cantilever_N_per_m;
  j["k_xy_source"] = k_xy_source;
  j["setpoint_defl_V"] = setpoint_defl_V;
  j["engage"] = {{"reached", engage.reached}, {"baseline_V", engage.baseline_V},
                 {"baseline_rms_V", engage.baseline_rms_V}, {"vz_contact_V", engage.vz_contact_V},
                 {"vz_end_V", engage.vz_end_V}, {"psd_end_V", engage.psd_end_V},
                 {"pull_in", engage.pull_in}, {"pull_in_defl_V", engage.pull_in_defl_V},
                 {"pull_in_vz_V", engage.pull_in_vz_V}, {"dc_gain_V_per_V", engage.dc_gain_V_per_V},
                 {"time_s", engage.time_s}};
  j["retract"] = {{"pull_off_defl_V", retract.pull_off_defl_V}, {"pull_off_vz_V", retract.pull_off_vz_V},
                  {"released", retract.released}, {"time_s", retract.time_s}};
  j["setpoint_V"] = setpoint_V;
  j["e_rms0_V"] = e_rms0_V;
  j["n_epp_V"] = n_epp_V;
  j["vz_ref_V"] = vz_ref_V;
  j["z_ref_m"] = z_ref_m;
  j["scan_time_s"] = scan_time_s;
  j["planned_scan_time_s"] = planned_scan_time_s;
  j["samples"] = samples;
  j["raster_samples"] = raster_samples;
  j["pass_speeds_m_s"] = pass_speeds_m_s;
  j["saturated_samples"] = saturated_samples;
  j["invalid_samples"] = invalid_samples;
  j["no_answer_samples"] = no_answer_samples;
  j["plan_wait_samples"] = plan_wait_samples;
  j["stopped"] = stopped;
  j["stop_reason"] = stop_reason;
  return j;
}

Result<SequenceResult> SequenceResult::FromJson(const Json& j) {
  try {
    if (!j.is_object() || j.value("schema", std::string()) != "afm-sequence-result/1")
      return Status::Error("sequence result: expected schema afm-sequence-result/1");
    SequenceResult r;
    r.psd_V_per_m = j.at("psd_V_per_m").get<double>();
    r.k_zp_m_per_V = j.at("k_zp_m_per_V").get<double>();
    r.k_xy_m_per_V = j.at("k_xy_m_per_V").get<double>();
    r.k_cantilever_N_per_m = j.at("k_cantilever_N_per_m").get<double>();
    r.k_xy_source = j.at("k_xy_source").get<std::string>();
    r.setpoint_defl_V = j.at("setpoint_defl_V").get<double>();
    const Json& e = j.at("engage");
    r.engage.reached = e.at("reached").get<bool>();
    r.engage.baseline_V = e.at("baseline_V").get<double>();
    r.engage.baseline_rms_V = e.at("baseline_rms_V").get<double>();
    r.engage.vz_contact_V = e.at("vz_contact_V").get<double>();
    r.engage.vz_end_V = e.at("vz_end_V").get<double>();
    r.engage.psd_end_V = e.at("psd_end_V").get<double>();
    r.engage.pull_in = e.at("pull_in").get<bool>();
    r.engage.pull_in_defl_V = e.at("pull_in_defl_V").get<double>();
    r.engage.pull_in_vz_V = e.at("pull_in_vz_V").get<double>();
    r.engage.dc_gain_V_per_V = e.at("dc_gain_V_per_V").get<double>();
    r.engage.time_s = e.at("time_s").get<double>();
    const Json& t = j.at("retract");
    r.retract.pull_off_defl_V = t.at("pull_off_defl_V").get<double>();
    r.retract.pull_off_vz_V = t.at("pull_off_vz_V").get<double>();
    r.retract.released = t.at("released").get<bool>();
    r.retract.time_s = t.at("time_s").get<double>();
    r.setpoint_V = j.at("setpoint_V").get<double>();
    r.e_rms0_V = j.at("e_rms0_V").get<double>();
    r.n_epp_V = j.at("n_epp_V").get<double>();
    r.vz_ref_V = j.at("vz_ref_V").get<double>();
    r.z_ref_m = j.at("z_ref_m").get<double>();
    r.scan_time_s = j.at("scan_time_s").get<double>();
    r.planned_scan_time_s = j.at("planned_scan_time_s").get<double>();
    r.samples = j.at("samples").get<uint64_t>();
    r.raster_samples = j.at("raster_samples").get<uint64_t>();
    r.pass_speeds_m_s = j.at("pass_speeds_m_s").get<std::vector<double>>();
    r.saturated_samples = j.at("saturated_samples").get<uint64_t>();
    r.invalid_samples = j.at("invalid_samples").get<uint64_t>();
    r.no_answer_samples = j.at("no_answer_samples").get<uint64_t>();
    r.plan_wait_samples = j.value("plan_wait_samples", uint64_t{0});
    r.stopped = j.at("stopped").get<bool>();
    r.stop_reason = j.at("stop_reason").get<std::string>();
    return r;
  } catch (const std::exception& ex) {
    return Status::Error(std::string("sequence result: ") + ex.what());
  }
}

Status WriteOutputs(const SimSetup& s, const SimResult& r, const std::string& dir) {
  return WriteOutputs(s.job, r, dir);
}

Status WriteOutputs(const Job& job, const SimResult& r, const std::string& dir) {
  GsfKeys keys;
  keys.push_back({"Seed", std::to_string(job.seed)});
  keys.push_back({"JobSchema", kJobSchema});
  const Json flat = job.doc.flatten();
  for (auto it = flat.begin(); it != flat.end(); ++it) {
    std::string v = it->is_string() ? it->get<std::string>() : it->dump();
    keys.push_back({"job" + it.key(), v});
  }
  const char* dn[2] = {"trace", "retrace"};
  for (int d = 0; d < 2; ++d)
    for (int c = 0; c < kChannels; ++c) {
      const std::string base = dir + "/" + dn[d] + "_" + ChannelName(static_cast<Channel>(c));
      const std::string title = std::string(dn[d]) + " " + ChannelName(static_cast<Channel>(c));
      AFM_RETURN_IF_ERROR(WriteGsf(base + ".gsf", r.images[d][c], ChannelUnit(static_cast<Channel>(c)), title, keys));
      if (c == kHeightVz || c == kError || c == kHeightZ) AFM_RETURN_IF_ERROR(WritePngPreview(base + ".png", r.images[d][c]));
    }
  AFM_RETURN_IF_ERROR(WriteJsonFile(dir + "/summary.json", r.summary));
  // Middle line profile: image (trace, retrace) against the truth.
  const Image& ht = r.images[kTrace][kHeightVz];
  const int row = ht.ny / 2;
  std::vector<double> x, tr, re, tt, et, er;
  for (int i = 0; i < ht.nx; ++i) {
    x.push_back((i + 0.5) * ht.x_real_m / ht.nx * 1e6);
    tr.push_back(ht.at(i, row) * 1e9);
    re.push_back(r.images[kRetrace][kHeightVz].at(i, row) * 1e9);
    tt.push_back(r.images[kTrace][kTruth].at(i, row) * 1e9);
    et.push_back(r.images[kTrace][kError].at(i, row));
    er.push_back(r.images[kRetrace][kError].at(i, row));
  }
  // Align the truth to the image's mean for display.
  double mi = 0, mt = 0;
  for (size_t i = 0; i < tr.size(); ++i) { mi += tr[i]; mt += tt[i]; }
  const double off = (mi - mt) / std::max<size_t>(1, tr.size());
  std::vector<double> tt_al(tt);
  for (double& v : tt_al) v += off;
  AFM_RETURN_IF_ERROR(WriteCsv(dir + "/line_profile.csv",
                               {"x_um", "trace_height_nm", "retrace_height_nm", "truth_nm", "trace_error_V", "retrace_error_V"},
                               {x, tr, re, tt, et, er}));
  Figure fig;
  fig.title = "afm sim: line " + std::to_string(row) + " (" + job.profile_name + ", " +
              job.controller.value("name", std::string("?")) + ")";
  Panel p1;
  p1.title = "height (control voltage x k_zp) against the sample";
  p1.xlabel = "x (um)";
  p1.ylabel = "height (nm)";
  p1.series.push_back(MakeSeries("trace", x, tr, "#1f77b4"));
  p1.series.push_back(MakeSeries("retrace", x, re, "#d62728"));
  p1.series.push_back(MakeSeries("sample (truth, offset)", x, tt_al, "#2ca02c", true));
  Panel p2;
  p2.title = "deflection error psd - set-point";
  p2.xlabel = "x (um)";
  p2.ylabel = "error (V)";
  p2.series.push_back(MakeSeries("trace", x, et, "#1f77b4"));
  p2.series.push_back(MakeSeries("retrace", x, er, "#d62728"));
  fig.panels = {p1, p2};
  return WriteSvg(dir + "/line_profile.svg", fig);
}

// ---------------------------------------------------------------------------------------------
// Injection experiments (experiment.hpp).

Status InjectionSpec::Validate(double fs) const {
  if (kind != "multisine" && kind != "noise") return Status::Error("injection.kind: '" + kind + "' (allowed: multisine, noise)");
  if (!(amplitude_V > 0 && amplitude_V <= 2)) return Status::Error("injection.amplitude_V: out of range (allowed (0, 2] V)");
  if (!(f_min_hz > 0 && f_min_hz < f_max_hz)) return Status::Error("injection.f_min_hz: must be > 0 and below f_max_hz");
  if (!(f_max_hz < 0.5 * fs)) return Status::Error("injection.f_max_hz: must be below half the sample rate (" + std::to_string(0.5 * fs) + " Hz)");
  if (lines < 4 || lines > 2000) return Status::Error("injection.lines: out of range (allowed [4, 2000])");
  if (!(duration_s >= 0.05 && duration_s <= 600)) return Status::Error("injection.duration_s: out of range (allowed [0.05, 600] s)");
  if (!(settle_s >= 0 && settle_s <= 10)) return Status::Error("injection.settle_s: out of range (allowed [0, 10] s)");
  return Status::Ok();
}

Result<InjectionSpec> InjectionSpec::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object()) return Status::Error(path + ": expected an object");
  InjectionSpec s;
  JsonReader r(j, path);
  s.kind = r.choice_or("kind", s.kind, {"multisine", "noise"});
  s.amplitude_V = r.number_or("amplitude_V", s.amplitude_V, 1e-9, 2);
  s.f_min_hz = r.number_or("f_min_hz", s.f_min_hz, 1e-3, 1e7);
  s.f_max_hz = r.number_or("f_max_hz", s.f_max_hz, 1e-3, 1e7);
  s.lines = r.integer_or("lines", s.lines, 4, 2000);
  s.duration_s = r.number_or("duration_s", s.duration_s, 0.05, 600);
  s.settle_s = r.number_or("settle_s", s.settle_s, 0, 10);
  s.seed = static_cast<uint64_t>(r.number_or("seed", static_cast<double>(s.seed), 0, 9007199254740992.0));
  r.reject_unknown();
  if (!r.ok()) return r.status();
  return s;
}

std::vector<double> InjectionWaveform(const InjectionSpec& s, double fs) {
  const size_t n = static_cast<size_t>(std::llround((s.settle_s + s.duration_s) * fs));
  std::vector<double> w(n, 0.0);
  Rng rng(s.seed, "injection");
  if (s.kind == "noise") {
    for (double& v : w) v = s.amplitude_V * rng.Normal();
    return w;
  }
  // Random-phase multisine: `lines` log-spaced frequencies in [f_min, f_max], peak-normalised.
  std::vector<double> f(s.lines), ph(s.lines);
  for (int i = 0; i < s.lines; ++i) {
    f[i] = s.f_min_hz * std::pow(s.f_max_hz / s.f_min_hz, s.lines > 1 ? double(i) / (s.lines - 1) : 0.0);
    ph[i] = 2 * kPi * rng.Uniform();
  }
  double peak = 0;
  for (size_t k = 0; k < n; ++k) {
    const double t = k / fs;
    double v = 0;
    for (int i = 0; i < s.lines; ++i) v += std::sin(2 * kPi * f[i] * t + ph[i]);
    w[k] = v;
    peak = std::max(peak, std::fabs(v));
  }
  for (double& v : w) v *= s.amplitude_V / std::max(peak, 1e-300);
  return w;
}

namespace {

// The injection port: adds r[k] to the k-th controller answer (clamped to the DAC range); r from
// the generated waveform or streamed (a lost stream ends the experiment like a lost controller).
class InjectingLink final : public FeedbackLink {
 public:
  InjectingLink(FeedbackLink* in, const std::vector<double>* r, InjectionSource* src) : in_(in), r_(r), src_(src) {}
  bool Send(const frames::SensorFrame& f) noexcept override { return in_->Send(f); }
  bool Receive(frames::ActuatorFrame* a) noexcept override {
    if (!in_->Receive(a)) return false;
    c_ = a->vz_V;
    if (src_ != nullptr) {
      double r = 0.0;
      if (!src_lost_ && !src_->Next(&r)) {
        src_lost_ = true;
        r = 0.0;
      }
      r_now_ = r;
    } else {
      r_now_ = k_ < r_->size() ? (*r_)[k_] : 0.0;
    }
    ++k_;
    a->vz_V = control::Clamp(a->vz_V + r_now_, -10.0, 10.0);
    return true;
  }
  bool lost() const noexcept override { return in_->lost() || src_lost_; }
  std::string lost_reason() const override { return in_->lost() ? in_->lost_reason() : src_->lost_reason(); }
  double controller_V() const { return c_; }
  double injection_V() const { return r_now_; }

 private:
  FeedbackLink* in_;
  const std::vector<double>* r_;
  InjectionSource* src_;
  size_t k_ = 0;
  double c_ = 0, r_now_ = 0;
  bool src_lost_ = false;
};

class ExperimentSink final : public loop::SampleSink {
 public:
  ExperimentSink(ExperimentRecord* rec, const InjectingLink* link, uint64_t skip, size_t n)
      : rec_(rec), link_(link), skip_(skip) {
    for (auto* v : {&rec->t_s, &rec->r_V, &rec->vz_V, &rec->psd_V, &rec->controller_V, &rec->x_m, &rec->y_m,
                    &rec->z_m, &rec->force_N, &rec->lateral_V})
      v->reserve(n);
    rec->contact.reserve(n);
  }
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame&, const physics::PlantOutput& o) noexcept override {
    // f.vz_applied_V was the previous answer: its injection is the one applied over this sample.
    const double r_applied = r_prev_, c_applied = c_prev_;
    r_prev_ = link_->injection_V();
    c_prev_ = link_->controller_V();
    if (k_++ < skip_ || rec_->t_s.size() >= rec_->t_s.capacity()) return;
    rec_->t_s.push_back(f.time_s);
    rec_->r_V.push_back(r_applied);
    rec_->vz_V.push_back(f.vz_applied_V);
    rec_->controller_V.push_back(c_applied);
    rec_->psd_V.push_back(f.psd_V);
    rec_->x_m.push_back(f.x_m);
    rec_->y_m.push_back(f.y_m);
    rec_->z_m.push_back(f.z_m);
    rec_->force_N.push_back(o.force_N);
    rec_->lateral_V.push_back(f.lateral_psd_V);
    rec_->contact.push_back(o.in_contact ? 1 : 0);
  }

 private:
  ExperimentRecord* rec_;
  const InjectingLink* link_;
  uint64_t skip_, k_ = 0;
  double r_prev_ = 0, c_prev_ = 0;
};

}  // namespace

Result<ExperimentRecord> RunInjectionExperiment(SimSetup& s, const InjectionSpec& inj, const ExperimentOptions& o) {
  physics::Plant& plant = *s.plant;
  const double T = plant.sample_period_s();
  AFM_RETURN_IF_ERROR(inj.Validate(1.0 / T));
  ExperimentRecord rec;
  rec.sample_rate_hz = 1.0 / T;
  InProcessFeedback local(s.controller.get());
  FeedbackLink& link = o.feedback != nullptr ? *o.feedback : local;
  loop::LoopState st;
  double vx0 = 0, vy0 = 0;
  CountingSink count(nullptr);
  AFM_RETURN_IF_ERROR(EngageAndSettle(s, link, o.stop, &rec.sequence, &st, &vx0, &vy0, &count));
  const std::vector<double> r = InjectionWaveform(inj, 1.0 / T);
  InjectingLink port(&link, &r, o.injection);
  const uint64_t skip = static_cast<uint64_t>(std::llround(inj.settle_s / T));
  ExperimentSink sink(&rec, &port, skip, r.size() - skip);
  std::vector<double> err;
  HoldTrajectory hold(vx0, vy0, rec.sequence.setpoint_V, r.size(), &err);
  StoppableTrajectory hold_s(&hold, o.stop, &port);
  CountingSink inj_count(&sink);
  loop::RunLoop(plant, port, hold_s, &st, &inj_count);
  SequenceResult& q = rec.sequence;
  q.saturated_samples = count.saturated + inj_count.saturated;
  q.invalid_samples = count.invalid + inj_count.invalid;
  q.no_answer_samples = count.no_answer + inj_count.no_answer;
  SetStopReason(port, "", o.stop, &q);
  auto ret = Retract(plant, &st, vx0, vy0, s.job.retract_m, s.job.retract_speed_m_s, q.engage.baseline_V);
  if (ret.ok()) q.retract = *ret;
  q.samples = st.seq;
  return rec;
}

MeasuredFrf FrfFromInjection(const ExperimentRecord& rec, double f_min_hz, double f_max_hz) {
  MeasuredFrf out;
  const size_t n = rec.r_V.size();
  if (n < 64) return out;
  signal::WelchOptions wo;
  const signal::FrfEstimate hy = signal::EstimateFrf(rec.r_V.data(), rec.psd_V.data(), n, rec.sample_rate_hz, wo);
  const signal::FrfEstimate hu = signal::EstimateFrf(rec.r_V.data(), rec.vz_V.data(), n, rec.sample_rate_hz, wo);
  out.segments = hy.segments;
  for (size_t i = 0; i < hy.f_hz.size(); ++i) {
    const double f = hy.f_hz[i];
    if (f < f_min_hz || f > f_max_hz || std::abs(hu.h[i]) == 0.0) continue;
    const std::complex<double> g = hy.h[i] / hu.h[i];
    out.f_hz.push_back(f);
    out.mag.push_back(std::abs(g));
    out.phase_deg.push_back(std::arg(g) * 180.0 / kPi);
    out.coherence.push_back(hy.coherence[i]);
  }
  return out;
}

Json ToJson(const MeasuredFrf& f) {
  return Json{{"estimator", "G = P_ry / P_ru (Welch, Hann)"}, {"segments", f.segments}, {"f_hz", f.f_hz},
              {"mag_V_per_V", f.mag}, {"phase_deg", f.phase_deg}, {"coherence_ry", f.coherence}};
}

}  // namespace afm::scan
