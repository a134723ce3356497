#include "afm/control/controller.hpp"

#include <cmath>
#include <sstream>

namespace afm::control {

Status ControllerContext::Validate() const {
  auto err = [&](const std::string& f, const std::string& what) { return Status::InvalidArgument(path + ".context." + f + ": " + what); };
  if (!(sample_period_s >= 1e-7 && sample_period_s <= 1.0)) return err("sample_period_s", "must be in [1e-7, 1] s");
  if (!(std::isfinite(output_min_V) && std::isfinite(output_max_V) && output_min_V < output_max_V))
    return err("output_min_V", "must be finite and below output_max_V");
  if (!(max_samples_per_pass >= 1 && max_samples_per_pass <= (1 << 26))) return err("max_samples_per_pass", "must be in [1, 67108864]");
  return Status::Ok();
}

Status Controller::Configure(const Json& params, const ControllerContext& ctx) {
  configured_ = false;
  AFM_RETURN_IF_ERROR(ctx.Validate());
  ctx_ = ctx;
  lo_ = ctx.output_min_V;
  hi_ = ctx.output_max_V;
  const Json p = params.is_null() ? Json::object() : params;
  JsonReader r(p, ctx.path);
  if (!r.ok()) return r.status();
  retract_mode_ = r.choice_or("on_invalid", "hold", {"hold", "retract"}) == "retract";
  retract_rate_ = r.number_or("retract_rate_V_per_s", 1e4, 1.0, 1e9);
  if (!r.ok()) return r.status();
  Status s = DoConfigure(r, ctx_);
  if (!s.ok()) return s;
  if (!r.ok()) return r.status();
  r.reject_unknown();
  if (!r.ok()) return r.status();
  params_ = p;
  configured_ = true;
  Reset();
  return Status::Ok();
}

void Controller::Reset() {
  lo_ = ctx_.output_min_V;
  hi_ = ctx_.output_max_V;
  faulted_ = retracting_ = false;
  status_ = sticky_ = 0;
  invalid_count_ = saturated_count_ = 0;
  last_ = Clamp(0.0, lo_, hi_);
  if (configured_) DoReset();
}

void Controller::Preset(double output_V, double psd_V, double setpoint_V) {
  faulted_ = retracting_ = false;
  status_ = 0;
  const double u = std::isfinite(output_V) ? Clamp(output_V, lo_, hi_) : last_;
  last_ = u;
  if (configured_ && std::isfinite(psd_V) && std::isfinite(setpoint_V)) DoPreset(u, psd_V, setpoint_V);
}

void Controller::ShiftOutput(double delta_V) noexcept {
  if (!configured_ || !std::isfinite(delta_V)) return;
  DoShift(delta_V);
  last_ += delta_V;
}

void Controller::SetOutputLimits(double lo_V, double hi_V) noexcept {
  if (!(lo_V <= hi_V)) {
    const double t = lo_V;
    lo_V = hi_V;
    hi_V = t;
  }
  if (!std::isfinite(lo_V) || !std::isfinite(hi_V)) return;
  lo_ = lo_V;
  hi_ = hi_V;
}

double Controller::Update(const Measurement& m) noexcept {
  status_ = 0;
  if (!configured_) {
    status_ = kFault;
    sticky_ |= status_;
    return 0.0;
  }
  if (faulted_) {
    status_ = kFault;
    sticky_ |= status_;
    return last_;
  }
  const bool valid = std::isfinite(m.psd_V) && std::isfinite(m.setpoint_V);
  if (!valid) {
    ++invalid_count_;
    status_ |= kInvalidInput;
    if (retract_mode_) retracting_ = true;
  }
  if (retracting_) {
    // Ramp towards the retracted end of the range (contact presumed lost).
    const double target = ctx_.output_min_V;
    last_ = std::fmax(target, last_ - retract_rate_ * ctx_.sample_period_s);
    status_ |= kRetracted;
    if (last_ <= lo_) status_ |= kSaturatedLow;
    sticky_ |= status_;
    return last_;
  }
  if (!valid) {
    sticky_ |= status_;
    return last_;  // hold: state frozen
  }
  double u = Step(m);
  if (!std::isfinite(u)) {
    faulted_ = true;
    status_ |= kFault;
    sticky_ |= status_;
    return last_;
  }
  u = Clamp(u, lo_, hi_);
  if (u >= hi_) status_ |= kSaturatedHigh;
  if (u <= lo_) status_ |= kSaturatedLow;
  if (status_ & (kSaturatedHigh | kSaturatedLow)) ++saturated_count_;
  last_ = u;
  sticky_ |= status_;
  return u;
}

ControllerLti MakeLti(const signal::Mat& Ad, const signal::Mat& B, const signal::Mat& C, const signal::Mat& D, double dt) {
  ControllerLti s;
  s.Ad = Ad;
  s.B0 = B;
  s.B1 = signal::Mat::Zero(B.rows(), B.cols());
  s.C = C;
  s.D = D;
  s.dt = dt;
  s.delay_samples = 0;
  s.fractional = false;
  return s;
}

ControllerLti SeriesLti(const ControllerLti& a, const ControllerLti& b) {
  using signal::Mat;
  const int na = a.states(), nb = b.states();
  Mat A = Mat::Zero(na + nb, na + nb);
  A.topLeftCorner(na, na) = a.Ad;
  A.bottomRightCorner(nb, nb) = b.Ad;
  if (na > 0 && nb > 0) A.bottomLeftCorner(nb, na) = b.B0 * a.C;
  Mat B = Mat::Zero(na + nb, a.B0.cols());
  if (na > 0) B.topRows(na) = a.B0;
  if (nb > 0) B.bottomRows(nb) = b.B0 * a.D;
  Mat C = Mat::Zero(b.C.rows(), na + nb);
  if (na > 0) C.leftCols(na) = b.D * a.C;
  if (nb > 0) C.rightCols(nb) = b.C;
  return MakeLti(A, B, C, b.D * a.D, a.dt);
}

signal::cd LtiResponse(const ControllerLti& s, double f_hz) { return s.Response(f_hz)(0, 0); }

}  // namespace afm::control
