// PI controller: C(s) = kp + ki / s, backward-Euler integral, conditional integration.
#include <cmath>
#include <memory>

#include "afm/control/linear.hpp"

namespace afm::control {

Status PiController::DoConfigure(JsonReader& r, const ControllerContext& ctx) {
  kp_ = r.number("kp", 0.0, 1e4);
  ReadKi(r, ctx);
  return r.status();
}

double PiController::Step(const Measurement& m) noexcept {
  const double e = m.setpoint_V - m.psd_V;
  const double di = kiT_ * e;
  double xi = x_ + di;
  const double v = kp_ * e + xi;
  // Conditional integration: integrate into a saturated direction only up to the limit.
  if (v > hi_ && di > 0) xi = std::fmax(x_, hi_ - kp_ * e);
  if (v < lo_ && di < 0) xi = std::fmin(x_, lo_ - kp_ * e);
  x_ = Clamp(xi, lo_, hi_);
  return kp_ * e + x_;
}

Result<ControllerLti> PiController::Linearize() const {
  using signal::Mat;
  return MakeLti(Mat::Constant(1, 1, 1.0), Mat::Constant(1, 1, kiT_), Mat::Constant(1, 1, 1.0), Mat::Constant(1, 1, kiT_ + kp_), dt());
}

std::vector<std::pair<std::string, double>> PiController::Internals() const {
  return {{"kp", kp_}, {"ki_per_s", ki_}, {"integrator_V", x_}};
}

std::unique_ptr<Controller> NewPiController() { return std::make_unique<PiController>(); }

}  // namespace afm::control
