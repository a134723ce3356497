#include "afm/scan/trajectory.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/units.hpp"

namespace afm::scan {
namespace {
Status Bad(const std::string& path, const std::string& field, const std::string& what) {
  return Status::Error(path + "." + field + ": " + what);
}
}  // namespace

Status VariableSpeedParams::Validate(const std::string& path) const {
  if (!(hold1_s >= 0 && hold1_s <= 1)) return Bad(path, "hold1_s", "out of range (allowed [0, 1] s)");
  if (!(hold2_s >= 0 && hold2_s <= 1)) return Bad(path, "hold2_s", "out of range (allowed [0, 1] s)");
  if (!(beta1 > 0 && beta1 < 1)) return Bad(path, "beta1", "out of range (allowed (0, 1))");
  if (!(beta2 >= 1 && beta2 <= 100)) return Bad(path, "beta2", "out of range (allowed [1, 100])");
  if (!(min_factor > 0 && min_factor <= 1)) return Bad(path, "min_factor", "out of range (allowed (0, 1])");
  if (!(max_factor >= 1 && max_factor <= 100)) return Bad(path, "max_factor", "out of range (allowed [1, 100])");
  return Status::Ok();
}

Result<VariableSpeedParams> VariableSpeedParams::FromJson(const Json& j, const std::string& path) {
  VariableSpeedParams p;
  if (j.is_boolean()) {
    p.enabled = j.get<bool>();
    return p;
  }
  if (!j.is_object()) return Status::Error(path + ": expected true, false or an object");
  JsonReader r(j, path);
  p.enabled = r.boolean_or("enabled", true);
  p.hold1_s = r.number_or("hold1_s", p.hold1_s, 0, 1);
  p.hold2_s = r.number_or("hold2_s", p.hold2_s, 0, 1);
  p.beta1 = r.number_or("beta1", p.beta1, 1e-6, 0.999999);
  p.beta2 = r.number_or("beta2", p.beta2, 1, 100);
  p.min_factor = r.number_or("min_factor", p.min_factor, 1e-6, 1);
  p.max_factor = r.number_or("max_factor", p.max_factor, 1, 100);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate(path));
  return p;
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
  if (!j.is_object()) return Status::Error(path + ": expected an object");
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
    if (c.size() != 2) r.fail("center_um", "expected [x, y] in um");
    else { p.center_x_m = c[0] * 1e-6; p.center_y_m = c[1] * 1e-6; }
  }
  p.kind = r.choice_or("kind", "triangle", {"triangle", "ramp"});
  p.flyback_factor = r.number_or("flyback_factor", p.flyback_factor, 1, 1000);
  p.turn_hold_s = r.number_or("turn_hold_s", 0, 0, 10);
  p.line_hold_s = r.number_or("line_hold_s", 0, 0, 10);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate(path));
  return p;
}

Result<RasterTrajectory> RasterTrajectory::Create(const RasterParams& p, const RasterCalibration& c) {
  AFM_RETURN_IF_ERROR(p.Validate("scan"));
  if (!(c.k_xy_m_per_V > 0) || !(c.sample_period_s > 0)) return Status::Error("scan: invalid calibration (k_xy, T)");
  RasterTrajectory t;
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

void RasterTrajectory::Restart() {
  v_ = v0_;
  line_ = 0;
  passes_done_ = 0;
  speeds_.clear();
  const double T = c_.sample_period_s;
  const bool var = p_.variable.enabled;
  turn_n_ = static_cast<int>(std::lround((var ? p_.variable.hold1_s : p_.turn_hold_s) / T));
  hold_n_ = static_cast<int>(std::lround((var ? p_.variable.hold2_s : p_.line_hold_s) / T));
  BeginSeg(Seg::kTrace);
}

int RasterTrajectory::PassSamples(double v) const {
  const double n = std::round(p_.size_x_m / (v * c_.sample_period_s));
  return n < 1 ? 1 : (n > 2e9 ? 2000000000 : static_cast<int>(n));
}

uint64_t RasterTrajectory::planned_samples() const {
  const uint64_t tr = PassSamples(v0_);
  const uint64_t re = PassSamples(p_.kind == "ramp" ? v0_ * p_.flyback_factor : v0_);
  const uint64_t L = static_cast<uint64_t>(p_.lines);
  return L * (tr + re + turn_n_) + (L - 1) * hold_n_;
}

void RasterTrajectory::BeginSeg(Seg s) {
  seg_ = s;
  j_ = 0;
  stat_any_ = false;
  emax_ = 0;
  switch (s) {
    case Seg::kTrace: n_ = PassSamples(v_); break;
    case Seg::kRetrace: n_ = PassSamples(p_.kind == "ramp" ? v_ * p_.flyback_factor : v_); break;
    case Seg::kTurnHold: n_ = turn_n_; break;
    case Seg::kLineHold: n_ = hold_n_; break;
    case Seg::kDone: n_ = 0; break;
  }
  if ((s == Seg::kTrace || s == Seg::kRetrace) && speeds_.size() < speeds_.capacity())
    speeds_.push_back(s == Seg::kRetrace && p_.kind == "ramp" ? v_ * p_.flyback_factor : v_);
}

void RasterTrajectory::EndPass() {
  ++passes_done_;
  if (!p_.variable.enabled || !stat_any_) return;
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
  v_ = std::clamp(v_ * f, p_.variable.min_factor * v0_, p_.variable.max_factor * v0_);
}

void RasterTrajectory::Position(double x_frac, int line, double* vx, double* vy) const {
  const double u = (x_frac - 0.5) * p_.size_x_m;
  const double w = ((line + 0.5) / p_.lines - 0.5) * p_.size_y_m;
  const double x = p_.center_x_m + u * cos_ - w * sin_;
  const double y = p_.center_y_m + u * sin_ + w * cos_;
  *vx = x / c_.k_xy_m_per_V;
  *vy = y / c_.k_xy_m_per_V;
}

bool RasterTrajectory::Next(loop::PlanSample* s) noexcept {
  // Advance over finished (or empty) segments.
  while (seg_ != Seg::kDone && j_ >= n_) {
    switch (seg_) {
      case Seg::kTrace: EndPass(); BeginSeg(Seg::kTurnHold); break;
      case Seg::kTurnHold: BeginSeg(Seg::kRetrace); break;
      case Seg::kRetrace:
        EndPass();
        if (line_ + 1 >= p_.lines) BeginSeg(Seg::kDone);
        else { ++line_; BeginSeg(Seg::kLineHold); }
        break;
      case Seg::kLineHold: BeginSeg(Seg::kTrace); break;
      case Seg::kDone: break;
    }
  }
  if (seg_ == Seg::kDone) return false;
  double xf = 0;
  s->flags = 0;
  switch (seg_) {
    case Seg::kTrace:
      xf = (j_ + 0.5) / n_;
      s->direction = frames::kDirTrace;
      break;
    case Seg::kRetrace:
      xf = 1.0 - (j_ + 0.5) / n_;
      s->direction = frames::kDirRetrace;
      break;
    case Seg::kTurnHold: xf = 1.0; s->direction = frames::kDirHold; break;
    default: xf = 0.0; s->direction = frames::kDirHold; break;  // line hold: at the next line's start
  }
  if (j_ == 0 && (seg_ == Seg::kTrace || seg_ == Seg::kRetrace)) s->flags |= frames::kSensorLineStart;
  Position(xf, line_, &s->vx_V, &s->vy_V);
  s->x_frac = xf;
  s->line = line_;
  s->sample_in_pass = (seg_ == Seg::kTrace || seg_ == Seg::kRetrace) ? j_ : -1;
  s->setpoint_V = c_.setpoint_V;
  ++j_;
  return true;
}

void RasterTrajectory::Observe(const frames::SensorFrame& f, const frames::ActuatorFrame&) noexcept {
  if (!p_.variable.enabled) return;
  if (f.direction != frames::kDirTrace && f.direction != frames::kDirRetrace) return;
  const double e = std::fabs(f.psd_V - f.setpoint_V);
  if (!stat_any_) {
    stat_any_ = true;
    emax_ = e;
    vz_at_emax_ = vz_min_ = f.vz_applied_V;
    return;
  }
  if (e > emax_) { emax_ = e; vz_at_emax_ = f.vz_applied_V; }
  if (f.vz_applied_V < vz_min_) vz_min_ = f.vz_applied_V;
}

}  // namespace afm::scan
