#include "afm/scan/trajectory.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/units.hpp"

namespace afm::scan {
namespace {
Status Bad(const std::string& path, const std::string& field, const std::string& what) {
  return Status::InvalidArgument(path + "." + field + ": " + what);
}
}  // namespace

Status VariableSpeedParams::Validate(const std::string& path) const {
  if (!(hold1_s >= 0 && hold1_s <= 1)) return Bad(path, "hold1_s", "out of range (allowed [0, 1] s)");
  if (!(hold2_s >= 0 && hold2_s <= 1)) return Bad(path, "hold2_s", "out of range (allowed [0, 1] s)");
  if (!(beta1 > 0 && beta1 < 1)) return Bad(path, "beta1", "out of range (allowed (0, 1))");
  if (!(beta2 >= 1 && beta2 <= 100)) return Bad(path, "beta2", "out of range (allowed [1, 100])");
  if (!(min_factor > 0 && min_factor <= 1)) return Bad(path, "min_factor", "out of range (allowed (0, 1])");
  if (!(max_factor >= 1 && max_factor <= 100)) return Bad(path, "max_factor", "out of range (allowed [1, 100])");
  if (!(start_factor >= min_factor && start_factor <= 1)) return Bad(path, "start_factor", "out of range (allowed [min_factor, 1])");
  return Status::Ok();
}

Result<VariableSpeedParams> VariableSpeedParams::FromJson(const Json& j, const std::string& path) {
  VariableSpeedParams p;
  if (j.is_boolean()) {
    p.enabled = j.get<bool>();
    return p;
  }
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected true, false or an object");
  JsonReader r(j, path);
  p.enabled = r.boolean_or("enabled", true);
  p.hold1_s = r.number_or("hold1_s", p.hold1_s, 0, 1);
  p.hold2_s = r.number_or("hold2_s", p.hold2_s, 0, 1);
  p.beta1 = r.number_or("beta1", p.beta1, 1e-6, 0.999999);
  p.beta2 = r.number_or("beta2", p.beta2, 1, 100);
  p.min_factor = r.number_or("min_factor", p.min_factor, 1e-6, 1);
  p.max_factor = r.number_or("max_factor", p.max_factor, 1, 100);
  p.start_factor = r.number_or("start_factor", p.start_factor, 1e-6, 1);
  const std::string adapt = r.string_or("adapt", "pass");
  if (r.ok() && adapt != "pass" && adapt != "retrace")
    return Status::InvalidArgument(path + ".adapt: '" + adapt.substr(0, 40) + "' (allowed: pass, retrace)");
  p.retrace_only = adapt == "retrace";
  return FinishFromJson(r, std::move(p), path);
}

Status RasterParams::Validate(const std::string& path) const {
  if (!(size_x_m > 0 && size_x_m <= 1e-3)) return Bad(path, "size_um", "out of range (allowed (0, 1000] um)");
  if (!(size_y_m >= 0 && size_y_m <= 1e-3)) return Bad(path, "size_y_um", "out of range (allowed [0, 1000] um)");
  if (lines < 1 || lines > 8192) return Bad(path, "lines", "out of range (allowed [1, 8192])");
  if (pixels < 2 || pixels > 8192) return Bad(path, "pixels", "out of range (allowed [2, 8192])");
  if (!(speed_m_s >= 0 && speed_m_s <= 1e-2)) return Bad(path, "speed_um_s", "out of range (allowed (0, 1e4] um/s)");
  if (speed_m_s == 0 && !(line_rate_hz > 0 && line_rate_hz <= 1000))
    return Bad(path, "line_rate_hz", "out of range (allowed (0, 1000] Hz)");
  if (!(std::fabs(angle_deg) <= 360)) return Bad(path, "angle_deg", "out of range (allowed [-360, 360])");
  if (!(std::fabs(center_x_m) <= 1e-3 && std::fabs(center_y_m) <= 1e-3))
    return Bad(path, "center_um", "out of range (allowed |x|, |y| <= 1000 um)");
  if (kind != "triangle" && kind != "ramp") return Bad(path, "kind", "must be \"triangle\" or \"ramp\"");
  if (!(flyback_factor >= 1 && flyback_factor <= 1000)) return Bad(path, "flyback_factor", "out of range (allowed [1, 1000])");
  if (!(turn_hold_s >= 0 && turn_hold_s <= 10)) return Bad(path, "turn_hold_s", "out of range (allowed [0, 10] s)");
  if (!(line_hold_s >= 0 && line_hold_s <= 10)) return Bad(path, "line_hold_s", "out of range (allowed [0, 10] s)");
  if (!(trace_speed() > 0 && trace_speed() <= 1e-2)) return Bad(path, "speed_um_s", "trace speed out of range (allowed (0, 1e4] um/s)");
  return variable.Validate(path + ".variable_speed");
}

Result<RasterParams> RasterParams::FromJson(const Json& j, const std::string& path) {
  RasterParams p;
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  JsonReader r(j, path);
  p.size_x_m = r.number("size_um", 1e-6, 1000) * 1e-6;
  p.size_y_m = r.number_or("size_y_um", p.size_x_m * 1e6, 0, 1000) * 1e-6;
  p.lines = r.integer("lines", 1, 8192);
  p.pixels = r.integer("pixels", 2, 8192);
  const bool has_speed = r.has("speed_um_s"), has_rate = r.has("line_rate_hz");
  if (has_speed && has_rate) r.fail("speed_um_s", "give either speed_um_s or line_rate_hz, not both");
  if (!has_speed && !has_rate) r.fail("speed_um_s", "missing (give speed_um_s or line_rate_hz)");
  if (has_speed) p.speed_m_s = r.number("speed_um_s", 1e-6, 1e4) * 1e-6;
  if (has_rate) p.line_rate_hz = r.number("line_rate_hz", 1e-6, 1000);
  p.angle_deg = r.number_or("angle_deg", 0, -360, 360);
  if (r.has("center_um")) {
    std::vector<double> c = r.numbers_or("center_um", -1000, 1000);
    if (c.size() != 2)
      r.fail("center_um", "expected [x, y] in um");
    else {
      p.center_x_m = c[0] * 1e-6;
      p.center_y_m = c[1] * 1e-6;
    }
  }
  p.kind = r.choice_or("kind", "triangle", {"triangle", "ramp"});
  p.flyback_factor = r.number_or("flyback_factor", p.flyback_factor, 1, 1000);
  p.turn_hold_s = r.number_or("turn_hold_s", 0, 0, 10);
  p.line_hold_s = r.number_or("line_hold_s", 0, 0, 10);
  return FinishFromJson(r, std::move(p), path);
}

Result<RasterPlanner> RasterPlanner::Create(const RasterParams& p, const RasterCalibration& c) {
  AFM_RETURN_IF_ERROR(p.Validate("scan"));
  if (!(c.k_xy_m_per_V > 0) || !(c.sample_period_s > 0)) return Status::InvalidArgument("scan: invalid calibration (k_xy, T)");
  RasterPlanner t;
  t.p_ = p;
  t.c_ = c;
  t.v0_ = p.trace_speed();
  const double a = p.angle_deg * kPi / 180.0;
  t.cos_ = std::cos(a);
  t.sin_ = std::sin(a);
  t.speeds_.reserve(2 * static_cast<size_t>(p.lines) + 2);
  t.Restart();
  return t;
}

Status RasterPlanner::StartAt(int line) {
  if (line < 0 || line >= p_.lines)
    return Status::InvalidArgument("scan: start line " + std::to_string(line) + " outside [0, " + std::to_string(p_.lines) + ")");
  start_line_ = line;
  Restart();
  return Status::Ok();
}

void RasterPlanner::Restart() {
  v_ = p_.variable.enabled ? p_.variable.start_factor * v0_ : v0_;
  line_ = start_line_;
  passes_done_ = 0;
  issued_ = 0;
  speeds_.clear();
  next_ = Seg::kTrace;
  pass_open_ = false;
  pass_n_ = observed_ = 0;
  stat_any_ = false;
  emax_ = 0;
  const double T = c_.sample_period_s;
  const bool var = p_.variable.enabled;
  turn_n_ = static_cast<int>(std::lround((var ? p_.variable.hold1_s : p_.turn_hold_s) / T));
  hold_n_ = static_cast<int>(std::lround((var ? p_.variable.hold2_s : p_.line_hold_s) / T));
}

int RasterPlanner::PassSamples(double v) const {
  const double n = std::round(p_.size_x_m / (v * c_.sample_period_s));
  return n < 1 ? 1 : (n > 2e9 ? 2000000000 : static_cast<int>(n));
}

uint64_t RasterPlanner::planned_samples() const {
  const uint64_t tr = PassSamples(v0_);
  const uint64_t re = PassSamples(p_.kind == "ramp" ? v0_ * p_.flyback_factor : v0_);
  const uint64_t L = static_cast<uint64_t>(p_.lines - start_line_);
  return L * (tr + re + turn_n_) + (L - 1) * hold_n_;
}

void RasterPlanner::EndPass() {
  ++passes_done_;
  if (!p_.variable.enabled) return;
  const bool after_trace = next_ == Seg::kTurnHold;
  if (p_.variable.retrace_only && !after_trace) {
    v_ = v0_;  // thesis 6.7: every trace at the nominal speed
    return;
  }
  if (!stat_any_) return;
  const double de = std::fabs(emax_ - c_.e_rms0_V);
  const double n = c_.n_epp_V;
  double f = 1.0;
  if (de < 0.5 * n) {
    f = 1.0;
  } else if (std::fabs(vz_at_emax_ - vz_min_) * c_.dc_gain_V_per_V > n) {
    f = p_.variable.beta1 * c_.dc_gain_V_per_V * std::fabs(vz_at_emax_ - vz_min_) / de;
  } else {
    f = p_.variable.beta2 * n / de;
  }
  v_ = std::clamp((p_.variable.retrace_only ? v0_ : v_) * f, p_.variable.min_factor * v0_, p_.variable.max_factor * v0_);
}

void RasterPlanner::Position(double x_frac, int line, double* vx, double* vy) const {
  frames::LinePlan g{};
  Fill(&g, frames::kPlanLineHold, 0, 0.0);
  g.w_m = ((line + 0.5) / p_.lines - 0.5) * p_.size_y_m;
  const double u = (x_frac - 0.5) * g.size_x_m;
  *vx = (g.center_x_m + u * g.cos_angle - g.w_m * g.sin_angle) / g.k_xy_m_per_V;
  *vy = (g.center_y_m + u * g.sin_angle + g.w_m * g.cos_angle) / g.k_xy_m_per_V;
}

void RasterPlanner::Fill(frames::LinePlan* g, uint32_t segment, int samples, double speed) const {
  g->sequence = issued_;
  g->segment = segment;
  g->line = line_;
  g->samples = samples;
  g->reserved = 0;
  g->speed_m_s = speed;
  g->setpoint_V = c_.setpoint_V;
  g->size_x_m = p_.size_x_m;
  g->w_m = ((line_ + 0.5) / p_.lines - 0.5) * p_.size_y_m;
  g->center_x_m = p_.center_x_m;
  g->center_y_m = p_.center_y_m;
  g->cos_angle = cos_;
  g->sin_angle = sin_;
  g->k_xy_m_per_V = c_.k_xy_m_per_V;
}

RasterPlanner::Poll RasterPlanner::Next(frames::LinePlan* plan, bool wait_for_samples) noexcept {
  if (pass_open_) {
    if (wait_for_samples && p_.variable.enabled && observed_ < pass_n_) return Poll::kWait;
    EndPass();
    pass_open_ = false;
  }
  auto open_pass = [&](int n) {
    pass_open_ = true;
    pass_n_ = n;
    observed_ = 0;
    stat_any_ = false;
    emax_ = 0;
  };
  switch (next_) {
    case Seg::kDone:
      return Poll::kDone;
    case Seg::kTrace: {
      const int n = PassSamples(v_);
      Fill(plan, frames::kPlanTrace, n, v_);
      if (speeds_.size() < speeds_.capacity()) speeds_.push_back(v_);
      open_pass(n);
      next_ = Seg::kTurnHold;
      break;
    }
    case Seg::kTurnHold:
      Fill(plan, frames::kPlanTurnHold, turn_n_, 0.0);
      next_ = Seg::kRetrace;
      break;
    case Seg::kRetrace: {
      const double v = p_.kind == "ramp" ? v_ * p_.flyback_factor : v_;
      const int n = PassSamples(v);
      Fill(plan, frames::kPlanRetrace, n, v);
      if (speeds_.size() < speeds_.capacity()) speeds_.push_back(v);
      open_pass(n);
      next_ = line_ + 1 >= p_.lines ? Seg::kDone : Seg::kLineHold;
      break;
    }
    case Seg::kLineHold:
      ++line_;
      Fill(plan, frames::kPlanLineHold, hold_n_, 0.0);
      next_ = Seg::kTrace;
      break;
  }
  ++issued_;
  return Poll::kPlan;
}

void RasterPlanner::Observe(const frames::SensorFrame& f) noexcept {
  if (f.direction != frames::kDirTrace && f.direction != frames::kDirRetrace) return;
  ++observed_;
  if (!p_.variable.enabled) return;
  const double e = std::fabs(f.psd_V - f.setpoint_V);
  if (!stat_any_) {
    stat_any_ = true;
    emax_ = e;
    vz_at_emax_ = vz_min_ = f.vz_applied_V;
    return;
  }
  if (e > emax_) {
    emax_ = e;
    vz_at_emax_ = f.vz_applied_V;
  }
  if (f.vz_applied_V < vz_min_) vz_min_ = f.vz_applied_V;
}

// ---------------------------------------------------------------------------------------------
void PlanPlayer::Load(const frames::LinePlan& p) noexcept {
  plan_ = p;
  j_ = 0;
  loaded_ = true;
}

bool PlanPlayer::Next(loop::PlanSample* s) noexcept {
  if (!loaded_ || j_ >= plan_.samples) return false;
  const int n = plan_.samples;
  double xf = 0;
  s->flags = 0;
  bool pass = false;
  switch (plan_.segment) {
    case frames::kPlanTrace:
      xf = (j_ + 0.5) / n;
      s->direction = frames::kDirTrace;
      pass = true;
      break;
    case frames::kPlanRetrace:
      xf = 1.0 - (j_ + 0.5) / n;
      s->direction = frames::kDirRetrace;
      pass = true;
      break;
    case frames::kPlanTurnHold:
      xf = 1.0;
      s->direction = frames::kDirHold;
      break;
    default:
      xf = 0.0;
      s->direction = frames::kDirHold;
      break;  // line hold: at the line's start
  }
  if (j_ == 0 && pass) s->flags |= frames::kSensorLineStart;
  const double u = (xf - 0.5) * plan_.size_x_m;
  s->vx_V = (plan_.center_x_m + u * plan_.cos_angle - plan_.w_m * plan_.sin_angle) / plan_.k_xy_m_per_V;
  s->vy_V = (plan_.center_y_m + u * plan_.sin_angle + plan_.w_m * plan_.cos_angle) / plan_.k_xy_m_per_V;
  s->x_frac = xf;
  s->line = plan_.line;
  s->sample_in_pass = pass ? j_ : -1;
  s->setpoint_V = plan_.setpoint_V;
  ++j_;
  return true;
}

// ---------------------------------------------------------------------------------------------
Result<RasterTrajectory> RasterTrajectory::Create(const RasterParams& p, const RasterCalibration& c) {
  auto pl = RasterPlanner::Create(p, c);
  if (!pl.ok()) return pl.status();
  RasterTrajectory t;
  t.planner_ = std::move(*pl);
  return t;
}

void RasterTrajectory::Restart() {
  planner_.Restart();
  player_ = PlanPlayer();
  done_ = false;
}

bool RasterTrajectory::Next(loop::PlanSample* s) noexcept {
  while (!player_.Next(s)) {
    if (done_) return false;
    frames::LinePlan plan;
    // In one process every sample of a pass was observed before the next is planned.
    if (planner_.Next(&plan, /*wait_for_samples=*/false) != RasterPlanner::Poll::kPlan) {
      done_ = true;
      return false;
    }
    player_.Load(plan);
  }
  return true;
}

void RasterTrajectory::Observe(const frames::SensorFrame& f, const frames::ActuatorFrame&) noexcept { planner_.Observe(f); }

// ---------------------------------------------------------------------------------------------
PlanTrajectory::PlanTrajectory(PlanSource* src, double vx0, double vy0, double setpoint_V, size_t max_passes) : src_(src) {
  last_.vx_V = vx0;
  last_.vy_V = vy0;
  last_.setpoint_V = setpoint_V;
  last_.x_frac = 0.0;
  last_.line = 0;
  speeds_.reserve(max_passes);
}

bool PlanTrajectory::Next(loop::PlanSample* s) noexcept {
  while (!player_.Next(s)) {
    if (ended_) return false;
    frames::LinePlan plan;
    switch (src_->Take(&plan)) {
      case PlanSource::Poll::kPlan:
        if (plan.segment == frames::kPlanEnd) {
          ended_ = true;
          return false;
        }
        if ((plan.segment == frames::kPlanTrace || plan.segment == frames::kPlanRetrace) && speeds_.size() < speeds_.capacity())
          speeds_.push_back(plan.speed_m_s);
        player_.Load(plan);
        break;
      case PlanSource::Poll::kNone:
        *s = last_;
        s->direction = frames::kDirHold;
        s->sample_in_pass = -1;
        s->flags = 0;
        ++wait_samples_;
        return true;
      case PlanSource::Poll::kLost:
        ended_ = lost_ = true;
        return false;
    }
  }
  last_ = *s;
  return true;
}

}  // namespace afm::scan
