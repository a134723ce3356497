// Integral controller (thesis 6.5): C(s) = ki / s, backward Euler, clamped integrator.
#include <memory>

#include "afm/control/linear.hpp"

namespace afm::control {

void IntegratingController::ReadKi(JsonReader& r, const ControllerContext& ctx) {
  ki_ = r.number("ki", 0.0, 1e8);
  kiT_ = ki_ * ctx.sample_period_s;
}

Status IntegralController::DoConfigure(JsonReader& r, const ControllerContext& ctx) {
  ReadKi(r, ctx);
  return r.status();
}

double IntegralController::Step(const Measurement& m) noexcept {
  const double e = m.setpoint_V - m.psd_V;
  // The output is the integrator itself, so clamping it is exact anti-windup.
  x_ = Clamp(x_ + kiT_ * e, lo_, hi_);
  return x_;
}

Result<ControllerLti> IntegralController::Linearize() const {
  using signal::Mat;
  // State: u[k-1].  u[k] = x + kiT e,  x+ = x + kiT e.
  return MakeLti(Mat::Constant(1, 1, 1.0), Mat::Constant(1, 1, kiT_), Mat::Constant(1, 1, 1.0), Mat::Constant(1, 1, kiT_), dt());
}

std::vector<std::pair<std::string, double>> IntegralController::Internals() const { return {{"ki_per_s", ki_}, {"integrator_V", x_}}; }

std::unique_ptr<Controller> NewIntegralController() { return std::make_unique<IntegralController>(); }

}  // namespace afm::control
