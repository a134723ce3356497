#include "afm/scan/sequence.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace afm::scan {
namespace {

// Open-loop Vz ramp as a controller: output = vz0 + rate t until the target or the trigger, then
// held. Its Linearize is meaningless (no feedback) and refused.
class RampController final : public control::Controller {
 public:
  std::string name() const override { return "ramp"; }
  Result<control::ControllerLti> Linearize() const override { return Status::Unimplemented("ramp: open-loop ramp has no linearisation"); }
  void Start(double vz0, double rate_per_sample, double target, double trigger) {
    vz_ = vz0;
    step_ = rate_per_sample;
    target_ = target;
    trigger_ = trigger;
    done_ = false;
    triggered_ = false;
    stop_index_ = 0;
    n_ = 0;
  }
  bool done() const { return done_; }
  bool triggered() const { return triggered_; }
  uint64_t stop_index() const { return stop_index_; }

 protected:
  Status DoConfigure(JsonReader& r, const control::ControllerContext&) override { return r.status(); }
  void DoReset() override {}
  void DoPreset(double u, double, double) override { vz_ = u; }
  void DoShift(double d) noexcept override { vz_ += d; }
  double Step(const control::Measurement& m) noexcept override {
    if (!done_) {
      if (std::isfinite(trigger_) && m.psd_V >= trigger_) {
        done_ = triggered_ = true;
        stop_index_ = n_;
      } else {
        const double next = vz_ + step_;
        if ((step_ >= 0 && next >= target_) || (step_ < 0 && next <= target_)) {
          vz_ = target_;
          done_ = true;
          stop_index_ = n_;
        } else {
          vz_ = next;
        }
      }
    }
    ++n_;
    return control::Clamp(vz_, lo_, hi_);
  }

 private:
  double vz_ = 0, step_ = 0, target_ = 0, trigger_ = 0;
  bool done_ = false, triggered_ = false;
  uint64_t stop_index_ = 0, n_ = 0;
};

class PointTrajectory final : public loop::Trajectory {
 public:
  PointTrajectory(const RampSpec& s, const RampController* c, uint64_t hold_n) : s_(s), c_(c), hold_n_(hold_n) {}
  bool Next(loop::PlanSample* p) noexcept override {
    if (c_->done()) {
      if (held_ >= hold_n_) return false;
      ++held_;
    }
    p->vx_V = s_.vx_V;
    p->vy_V = s_.vy_V;
    p->setpoint_V = s_.setpoint_V;
    p->x_frac = std::numeric_limits<double>::quiet_NaN();
    p->line = -1;
    p->sample_in_pass = -1;
    p->direction = frames::kDirNone;
    p->flags = 0;
    return true;
  }

 private:
  RampSpec s_;
  const RampController* c_;
  uint64_t hold_n_, held_ = 0;
};

class CurveSink final : public loop::SampleSink {
 public:
  explicit CurveSink(Curve* c) : c_(c) {}
  void OnSample(const frames::SensorFrame& f, const frames::ActuatorFrame&, const physics::PlantOutput& o) noexcept override {
    if (c_->t_s.size() >= c_->t_s.capacity()) return;  // never reallocates
    c_->t_s.push_back(f.time_s);
    c_->vz_V.push_back(f.vz_applied_V);
    c_->psd_V.push_back(f.psd_V);
    c_->z_m.push_back(f.z_m);
    c_->force_N.push_back(o.force_N);
    c_->lateral_V.push_back(f.lateral_psd_V);
    c_->contact.push_back(o.in_contact ? 1 : 0);
  }

 private:
  Curve* c_;
};

// Least-squares slope of y against x.
double Slope(const std::vector<double>& x, const std::vector<double>& y, size_t a, size_t b) {
  const double n = static_cast<double>(b - a);
  if (b <= a + 1) return 0;
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (size_t i = a; i < b; ++i) {
    sx += x[i];
    sy += y[i];
    sxx += x[i] * x[i];
    sxy += x[i] * y[i];
  }
  const double d = n * sxx - sx * sx;
  return d != 0 ? (n * sxy - sx * sy) / d : 0;
}

Status Bad(const std::string& path, const std::string& f, const std::string& what) {
  return Status::InvalidArgument(path + "." + f + ": " + what);
}

// The approach an engage and a force curve both start with: the gap at the start ("start_gap_nm",
// [0, 1e5] nm) and the approach speed ("speed_um_s", (0, 1000] um/s). Absent fields keep *start_gap_m
// and *speed_m_s.
void ReadApproach(JsonReader& r, double* start_gap_m, double* speed_m_s) {
  *start_gap_m = r.number_or("start_gap_nm", *start_gap_m * 1e9, 0, 1e5) * 1e-9;
  *speed_m_s = r.number_or("speed_um_s", *speed_m_s * 1e6, 1e-6, 1000) * 1e-6;
}

Status ValidateApproach(const std::string& path, double start_gap_m, double speed_m_s) {
  if (!(start_gap_m >= 0 && start_gap_m <= 1e-4)) return Bad(path, "start_gap_nm", "out of range (allowed [0, 1e5] nm)");
  if (!(speed_m_s > 0 && speed_m_s <= 1e-3)) return Bad(path, "speed_um_s", "out of range (allowed (0, 1000] um/s)");
  return Status::Ok();
}

}  // namespace

void Curve::Reserve(size_t n) {
  t_s.reserve(n);
  vz_V.reserve(n);
  psd_V.reserve(n);
  z_m.reserve(n);
  force_N.reserve(n);
  lateral_V.reserve(n);
  contact.reserve(n);
}

RampOutcome RunRamp(physics::Plant& plant, loop::LoopState* st, const RampSpec& spec, Curve* rec) {
  RampController ramp;
  control::ControllerContext ctx;
  ctx.sample_period_s = plant.sample_period_s();
  ctx.path = "ramp";
  (void)ramp.Configure(Json::object(), ctx);
  const double T = plant.sample_period_s();
  ramp.Start(st->vz_V, spec.rate_V_per_s * T, spec.vz_target_V, spec.trigger_psd_V);
  const uint64_t hold_n = static_cast<uint64_t>(std::llround(spec.hold_after_s / T));
  PointTrajectory traj(spec, &ramp, hold_n);
  loop::InProcessLink link(&ramp);
  CurveSink sink(rec);
  if (rec) {
    uint64_t expect = hold_n + 16;
    if (spec.rate_V_per_s != 0) expect += static_cast<uint64_t>(std::fabs(spec.vz_target_V - st->vz_V) / std::fabs(spec.rate_V_per_s) / T);
    rec->Reserve(static_cast<size_t>(std::min<uint64_t>(expect, spec.max_samples)));
  }
  const loop::RunStats rs = loop::RunLoop(plant, link, traj, st, rec ? &sink : nullptr, spec.max_samples);
  RampOutcome out;
  out.samples = rs.samples;
  out.triggered = ramp.triggered();
  out.limit = !ramp.done() || (rs.samples >= spec.max_samples);
  out.stop_index = ramp.stop_index();
  return out;
}

Status EngageParams::Validate(const std::string& path) const {
  AFM_RETURN_IF_ERROR(ValidateApproach(path, start_gap_m, speed_m_s));
  if (!(max_travel_m > 0 && max_travel_m <= 1e-4)) return Bad(path, "max_travel_um", "out of range (allowed (0, 100] um)");
  if (!(baseline_s >= 1e-4 && baseline_s <= 10)) return Bad(path, "baseline_s", "out of range (allowed [1e-4, 10] s)");
  if (!(settle_s >= 0 && settle_s <= 100)) return Bad(path, "settle_s", "out of range (allowed [0, 100] s)");
  return Status::Ok();
}

Result<EngageParams> EngageParams::FromJson(const Json& j, const std::string& path) {
  EngageParams p;
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  JsonReader r(j, path);
  ReadApproach(r, &p.start_gap_m, &p.speed_m_s);
  p.max_travel_m = r.number_or("max_travel_um", p.max_travel_m * 1e6, 1e-6, 100) * 1e-6;
  p.baseline_s = r.number_or("baseline_s", p.baseline_s, 1e-4, 10);
  p.settle_s = r.number_or("settle_s", p.settle_s, 0, 100);
  return FinishFromJson(r, std::move(p), path);
}

namespace {
struct Baseline {
  double mean = 0, rms = 0, time_s = 0;
};
Baseline MeasureBaseline(physics::Plant& plant, loop::LoopState* st, double vx, double vy, double dur_s) {
  RampSpec hold;
  hold.vx_V = vx;
  hold.vy_V = vy;
  hold.rate_V_per_s = 0;
  hold.vz_target_V = st->vz_V;
  hold.hold_after_s = dur_s;
  Curve c;
  RunRamp(plant, st, hold, &c);
  Baseline b;
  // Use the second half (lateral move transients settled).
  const size_t a = c.size() / 2;
  double s = 0, s2 = 0;
  for (size_t i = a; i < c.size(); ++i) s += c.psd_V[i];
  const double n = static_cast<double>(c.size() - a);
  b.mean = n > 0 ? s / n : 0;
  for (size_t i = a; i < c.size(); ++i) s2 += (c.psd_V[i] - b.mean) * (c.psd_V[i] - b.mean);
  b.rms = n > 0 ? std::sqrt(s2 / n) : 0;
  b.time_s = c.size() * plant.sample_period_s();
  return b;
}
double Threshold(double rms) { return 5.0 * rms + 1e-4; }
}  // namespace

Result<EngageResult> Engage(physics::Plant& plant, loop::LoopState* st, double vx, double vy, double setpoint_defl_V,
                            const EngageParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate("engage"));
  EngageResult r;
  const Baseline b = MeasureBaseline(plant, st, vx, vy, p.baseline_s);
  r.baseline_V = b.mean;
  r.baseline_rms_V = b.rms;
  const double kzp = plant.k_zp_m_per_V();
  RampSpec a;
  a.vx_V = vx;
  a.vy_V = vy;
  a.rate_V_per_s = p.speed_m_s / kzp;
  a.vz_target_V = std::min(10.0, st->vz_V + p.max_travel_m / kzp);
  a.trigger_psd_V = b.mean + setpoint_defl_V;
  a.setpoint_V = b.mean + setpoint_defl_V;
  const RampOutcome o = RunRamp(plant, st, a, &r.curve);
  r.time_s = b.time_s + o.samples * plant.sample_period_s();
  r.vz_end_V = st->vz_V;
  r.psd_end_V = st->last.psd_V;
  r.reached = o.triggered;
  if (!r.reached)
    return Status::FailedPrecondition(
        "engage: set-point not reached within engage.max_travel_um (or the +10 V limit); "
        "increase it or reduce engage.start_gap_nm");
  const Curve& c = r.curve;
  const double thr = Threshold(b.rms);
  size_t ic = c.size();
  for (size_t i = 0; i < c.size(); ++i)
    if (c.psd_V[i] - b.mean > thr) {
      ic = i;
      break;
    }
  if (ic == c.size()) ic = c.size() - 1;
  r.vz_contact_V = c.vz_V[ic];
  double mn = 0;
  size_t imn = 0;
  for (size_t i = 0; i < ic; ++i)
    if (c.psd_V[i] - b.mean < mn) {
      mn = c.psd_V[i] - b.mean;
      imn = i;
    }
  r.pull_in = mn < -thr;
  r.pull_in_defl_V = mn;
  r.pull_in_vz_V = c.vz_V[imn];
  // DC gain: fit over the part of the in-contact ramp between 20 % and 100 % of the set-point.
  size_t i0 = ic, i1 = c.size();
  for (size_t i = ic; i < c.size(); ++i)
    if (c.psd_V[i] - b.mean >= 0.2 * setpoint_defl_V) {
      i0 = i;
      break;
    }
  if (i1 > i0 + 8)
    r.dc_gain_V_per_V = Slope(c.vz_V, c.psd_V, i0, i1);
  else if (r.vz_end_V != r.vz_contact_V)
    r.dc_gain_V_per_V = (r.psd_end_V - c.psd_V[ic]) / (r.vz_end_V - r.vz_contact_V);
  return r;
}

Result<RetractResult> Retract(physics::Plant& plant, loop::LoopState* st, double vx, double vy, double distance_m, double speed_m_s,
                              double baseline_V) {
  if (!(distance_m > 0) || !(speed_m_s > 0)) return Status::InvalidArgument("retract: distance and speed must be > 0");
  const double kzp = plant.k_zp_m_per_V();
  RampSpec a;
  a.vx_V = vx;
  a.vy_V = vy;
  a.rate_V_per_s = -speed_m_s / kzp;
  a.vz_target_V = std::max(-10.0, st->vz_V - distance_m / kzp);
  a.setpoint_V = baseline_V;
  a.hold_after_s = 0.005;
  Curve c;
  const RampOutcome o = RunRamp(plant, st, a, &c);
  RetractResult r;
  double mn = 0;
  for (size_t i = 0; i < c.size(); ++i)
    if (c.psd_V[i] - baseline_V < mn) {
      mn = c.psd_V[i] - baseline_V;
      r.pull_off_vz_V = c.vz_V[i];
    }
  r.pull_off_defl_V = mn;
  r.released = !st->last.in_contact;
  r.time_s = o.samples * plant.sample_period_s();
  return r;
}

Status SpectroscopyParams::Validate(const std::string& path) const {
  AFM_RETURN_IF_ERROR(ValidateApproach(path, start_gap_m, speed_m_s));
  if (!(trigger_defl_V > 0 && trigger_defl_V <= 20)) return Bad(path, "trigger_V", "out of range (allowed (0, 20] V)");
  if (!(dwell_s >= 0 && dwell_s <= 10)) return Bad(path, "dwell_s", "out of range (allowed [0, 10] s)");
  if (!(retract_m > 0 && retract_m <= 1e-4)) return Bad(path, "retract_nm", "out of range (allowed (0, 1e5] nm)");
  if (grid_x < 1 || grid_x > 64) return Bad(path, "grid", "x count out of range (allowed [1, 64])");
  if (grid_y < 1 || grid_y > 64) return Bad(path, "grid", "y count out of range (allowed [1, 64])");
  if (!(size_x_m >= 0 && size_x_m <= 1e-3 && size_y_m >= 0 && size_y_m <= 1e-3))
    return Bad(path, "size_um", "out of range (allowed [0, 1000] um)");
  return Status::Ok();
}

Result<SpectroscopyParams> SpectroscopyParams::FromJson(const Json& j, const std::string& path) {
  SpectroscopyParams p;
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  JsonReader r(j, path);
  ReadApproach(r, &p.start_gap_m, &p.speed_m_s);
  p.trigger_defl_V = r.number_or("trigger_V", p.trigger_defl_V, 1e-9, 20);
  p.dwell_s = r.number_or("dwell_s", p.dwell_s, 0, 10);
  p.retract_m = r.number_or("retract_nm", p.retract_m * 1e9, 1e-3, 1e5) * 1e-9;
  if (r.has("grid")) {
    std::vector<double> g = r.numbers_or("grid", 1, 64);
    if (g.size() != 2)
      r.fail("grid", "expected [nx, ny]");
    else {
      p.grid_x = static_cast<int>(g[0]);
      p.grid_y = static_cast<int>(g[1]);
    }
  }
  p.size_x_m = r.number_or("size_um", 0, 0, 1000) * 1e-6;
  p.size_y_m = r.number_or("size_y_um", p.size_x_m * 1e6, 0, 1000) * 1e-6;
  return FinishFromJson(r, std::move(p), path);
}

Result<std::vector<ForceCurveResult>> Spectroscopy(physics::Plant& plant, loop::LoopState* st, const SpectroscopyParams& p, double k_xy,
                                                   double k_c) {
  AFM_RETURN_IF_ERROR(p.Validate("spectroscopy"));
  std::vector<ForceCurveResult> out;
  const double kzp = plant.k_zp_m_per_V();
  const double spm = plant.psd_V_per_m();
  double vz_start = st->vz_V;
  for (int jy = 0; jy < p.grid_y; ++jy) {
    for (int jx = 0; jx < p.grid_x; ++jx) {
      ForceCurveResult fc;
      fc.x_m = p.center_x_m + ((jx + 0.5) / p.grid_x - 0.5) * p.size_x_m;
      fc.y_m = p.center_y_m + ((jy + 0.5) / p.grid_y - 0.5) * p.size_y_m;
      const double vx = fc.x_m / k_xy, vy = fc.y_m / k_xy;
      const Baseline b = MeasureBaseline(plant, st, vx, vy, 0.01);  // also the lateral move
      fc.baseline_V = b.mean;
      RampSpec a;
      a.vx_V = vx;
      a.vy_V = vy;
      a.rate_V_per_s = p.speed_m_s / kzp;
      a.vz_target_V = 10.0;
      a.trigger_psd_V = b.mean + p.trigger_defl_V;
      a.setpoint_V = a.trigger_psd_V;
      a.hold_after_s = p.dwell_s;
      const RampOutcome o = RunRamp(plant, st, a, &fc.approach);
      fc.triggered = o.triggered;
      RampSpec rr = a;
      rr.rate_V_per_s = -a.rate_V_per_s;
      rr.vz_target_V = std::max(-10.0, st->vz_V - p.retract_m / kzp);
      if (p.retract_to_start) rr.vz_target_V = std::max(-10.0, std::min(rr.vz_target_V, vz_start - p.retract_m / kzp));
      rr.trigger_psd_V = std::numeric_limits<double>::quiet_NaN();
      rr.hold_after_s = 0;
      RunRamp(plant, st, rr, &fc.retract);
      // Analysis on measured signals: deflection = (psd - baseline) / psd_V_per_m.
      const Curve& ap = fc.approach;
      const double thr = Threshold(b.rms);
      size_t ic = ap.size();
      for (size_t i = 0; i < ap.size(); ++i)
        if (ap.psd_V[i] - b.mean > thr) {
          ic = i;
          break;
        }
      double mn = 0;
      size_t imn = 0;
      for (size_t i = 0; i < std::min(ic, ap.size()); ++i)
        if (ap.psd_V[i] - b.mean < mn) {
          mn = ap.psd_V[i] - b.mean;
          imn = i;
        }
      fc.pull_in = mn < -thr;
      fc.pull_in_force_N = k_c * mn / spm;
      fc.pull_in_z_m = ap.size() ? kzp * (ap.vz_V[imn] - vz_start) : 0;
      size_t i0 = ap.size(), i1 = ap.size();
      for (size_t i = ic; i < ap.size(); ++i) {
        const double d = ap.psd_V[i] - b.mean;
        if (i0 == ap.size() && d >= 0.2 * p.trigger_defl_V) i0 = i;
        if (d >= 0.9 * p.trigger_defl_V) {
          i1 = i;
          break;
        }
      }
      if (i1 > i0 + 4) {
        fc.slope_V_per_V = Slope(ap.vz_V, ap.psd_V, i0, i1);
        fc.slope_m_per_m = fc.slope_V_per_V / spm / kzp;
      }
      const Curve& rt = fc.retract;
      double mr = 0;
      size_t imr = 0;
      for (size_t i = 0; i < rt.size(); ++i)
        if (rt.psd_V[i] - b.mean < mr) {
          mr = rt.psd_V[i] - b.mean;
          imr = i;
        }
      fc.pull_off_force_N = k_c * mr / spm;
      fc.pull_off_z_m = rt.size() ? kzp * (rt.vz_V[imr] - vz_start) : 0;
      out.push_back(std::move(fc));
      vz_start = st->vz_V;
    }
  }
  return out;
}

}  // namespace afm::scan
