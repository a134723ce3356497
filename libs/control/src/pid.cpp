// Proper PID of thesis eq. 6.20 (6.4): Gc(s) = (b2 s^2 + b1 s + b0) / (s (s + a0)).
#include <cmath>
#include <memory>

#include "afm/control/linear.hpp"
#include "afm/core/units.hpp"

namespace afm::control {

signal::cd Pid620::Response(double f_hz) const {
  const signal::cd s(0.0, TwoPi(f_hz));
  return (b2 * s * s + b1 * s + b0) / (s * (s + a0));
}

Pid620 Pid620::FromPid(double kp, double ki, double kd, double rolloff_hz) {
  Pid620 c;
  c.a0 = TwoPi(rolloff_hz);
  c.b2 = c.a0 * kd;
  c.b1 = c.a0 * kp;
  c.b0 = c.a0 * ki;
  return c;
}

Pid620 VendorPidTo620(double P, double I, double D, const VendorPidMapping& map) {
  const double scale = std::ldexp(1.0, -static_cast<int>(std::lround(map.shift_bits)));
  const double ki = I * map.fs_hz * scale;
  const double kp = P * scale;
  const double kd = D * scale / map.fs_hz;
  return Pid620::FromPid(kp, ki, kd, map.rolloff_hz);
}

Status PidController::DoConfigure(JsonReader& r, const ControllerContext& ctx) {
  const double fs = 1.0 / ctx.sample_period_s;
  const double fmax = 0.45 * fs;
  const bool vendor = r.has("vendor");
  const bool direct = r.has("b2") || r.has("b1") || r.has("b0") || r.has("a0");
  const bool pid = r.has("kp") || r.has("ki") || r.has("kd") || r.has("rolloff_hz");
  if (static_cast<int>(vendor) + static_cast<int>(direct) + static_cast<int>(pid) != 1) {
    r.fail(vendor ? "vendor" : (direct ? "b0" : "ki"),
           "give exactly one form: {kp, ki, kd, rolloff_hz} or {b2, b1, b0, a0} (eq. 6.20) or "
           "{vendor: {P, I, D}}");
    return r.status();
  }
  if (vendor) {
    const Json* v = r.object("vendor", true);
    if (!v) return r.status();
    JsonReader vr(*v, r.path_of("vendor"));
    const double P = vr.number("P", 0.0, 1e6);
    const double I = vr.number("I", 0.0, 1e6);
    const double D = vr.number("D", 0.0, 1e6);
    VendorPidMapping map;
    map.shift_bits = vr.integer_or("shift_bits", 14, 0, 40);
    map.fs_hz = vr.number_or("fs_hz", 60000.0, 1.0, 1e8);
    map.rolloff_hz = vr.number_or("rolloff_hz", 500.0, 1.0, fmax);
    vr.reject_unknown();
    r.merge(vr.status());
    if (!r.ok()) return r.status();
    c_ = VendorPidTo620(P, I, D, map);
  } else if (direct) {
    c_.b2 = r.number("b2", 0.0, 1e8);
    c_.b1 = r.number("b1", 0.0, 1e12);
    c_.b0 = r.number("b0", 0.0, 1e16);
    c_.a0 = r.number("a0", TwoPi(1.0), TwoPi(fmax));
  } else {
    const double kp = r.number_or("kp", 0.0, 0.0, 1e4);
    const double ki = r.number("ki", 0.0, 1e8);
    const double kd = r.number_or("kd", 0.0, 0.0, 1.0);
    const double fr = r.number_or("rolloff_hz", 500.0, 1.0, fmax);
    c_ = Pid620::FromPid(kp, ki, kd, fr);
  }
  if (!r.ok()) return r.status();
  const double T = ctx.sample_period_s;
  const double ki = c_.ki();
  const double c = c_.b1 - ki - c_.b2 * c_.a0;  // residue of the lag part c / (s + a0)
  half_kiT_ = 0.5 * ki * T;
  alpha_ = (2.0 - c_.a0 * T) / (2.0 + c_.a0 * T);
  beta_ = c * T / (2.0 + c_.a0 * T);
  return Status::Ok();
}

void PidController::DoReset() {
  xi_ = Clamp(0.0, lo_, hi_);
  yl_ = 0.0;
  e_prev_ = 0.0;
}

void PidController::DoPreset(double u, double, double) {
  xi_ = u;
  yl_ = 0.0;
  e_prev_ = 0.0;
}

double PidController::Step(const Measurement& m) noexcept {
  const double e = m.setpoint_V - m.psd_V;
  const double es = e + e_prev_;
  double xi = xi_ + half_kiT_ * es;
  const double yl = alpha_ * yl_ + beta_ * es;
  const double rest = c_.b2 * e + yl;  // the non-integral part of the command
  const double v = xi + rest;
  // Conditional integration: integrate into a saturated direction only up to the limit.
  if (v > hi_ && es > 0) xi = std::fmax(xi_, hi_ - rest);
  if (v < lo_ && es < 0) xi = std::fmin(xi_, lo_ - rest);
  // The integrator may exceed the range by the present non-integral part (so that the command
  // can reach the limit when that part opposes it), never more: bounded windup.
  const double slack = std::fabs(rest);
  xi_ = Clamp(xi, lo_ - slack, hi_ + slack);
  yl_ = yl;
  e_prev_ = e;
  return xi_ + c_.b2 * e + yl_;
}

Result<ControllerLti> PidController::Linearize() const {
  using signal::Mat;
  // State q = [x_I[k-1], y_L[k-1], e[k-1]] (see Step).
  Mat A(3, 3), B(3, 1), C(1, 3), D(1, 1);
  A << 1.0, 0.0, half_kiT_, 0.0, alpha_, beta_, 0.0, 0.0, 0.0;
  B << half_kiT_, beta_, 1.0;
  C << 1.0, alpha_, half_kiT_ + beta_;
  D << half_kiT_ + c_.b2 + beta_;
  return MakeLti(A, B, C, D, dt());
}

std::vector<std::pair<std::string, double>> PidController::Internals() const {
  return {{"b2", c_.b2},   {"b1", c_.b1},     {"b0", c_.b0},         {"a0", c_.a0}, {"ki_per_s", c_.ki()},
          {"kp", c_.kp()}, {"kd_s", c_.kd()}, {"integrator_V", xi_}, {"lag_V", yl_}};
}

std::unique_ptr<Controller> NewPidController() { return std::make_unique<PidController>(); }

}  // namespace afm::control
