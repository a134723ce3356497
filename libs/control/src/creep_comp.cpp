// Creep compensation (thesis Ch. 5, THESIS_NOTES section 8): inverse of the identified LTI creep
// model plus a 10 kHz roll-off pole, in series with an inner controller.
#include <cmath>
#include <memory>
#include <set>

#include "afm/control/registry.hpp"
#include "afm/control/series.hpp"
#include "afm/core/units.hpp"

namespace afm::control {

Status CreepInverseFilter::Configure(const std::vector<double>& pole_hz, const std::vector<double>& zero_hz, double rolloff_hz, double dt_s,
                                     const std::string& path) {
  if (pole_hz.empty() || pole_hz.size() != zero_hz.size())
    return Status::InvalidArgument(path + ".zero_hz: need as many zeros as poles (and at least one), got " +
                                   std::to_string(zero_hz.size()) + " zeros for " + std::to_string(pole_hz.size()) + " poles");
  const double fny = 0.5 / dt_s;
  for (size_t i = 0; i < pole_hz.size(); ++i) {
    if (!(pole_hz[i] > 0 && pole_hz[i] < 0.45 * 2 * fny))
      return Status::InvalidArgument(path + ".pole_hz[" + std::to_string(i) + "]: must be in (0, 0.45 fs) Hz");
    if (!(zero_hz[i] > 0 && zero_hz[i] < 0.45 * 2 * fny))
      return Status::InvalidArgument(path + ".zero_hz[" + std::to_string(i) + "]: must be in (0, 0.45 fs) Hz");
  }
  if (!(rolloff_hz >= 10.0 && rolloff_hz <= 0.45 * 2 * fny))
    return Status::InvalidArgument(path + ".rolloff_hz: must be in [10, 0.45 fs] Hz");
  dt_ = dt_s;
  n0_.clear();
  n1_.clear();
  a1_.clear();
  // Inverse section (s/wp + 1)/(s/wz + 1), Tustin s = (2/T)(z-1)/(z+1): with c = 2/(T wp),
  // d = 2/(T wz): H = ((c+1) + (1-c) z^-1) / ((d+1) + (1-d) z^-1).
  for (size_t i = 0; i < pole_hz.size(); ++i) {
    const double c = 2.0 / (dt_s * TwoPi(pole_hz[i]));
    const double d = 2.0 / (dt_s * TwoPi(zero_hz[i]));
    n0_.push_back((c + 1.0) / (d + 1.0));
    n1_.push_back((1.0 - c) / (d + 1.0));
    a1_.push_back((1.0 - d) / (1.0 + d));
  }
  // Roll-off 1/(s/wr + 1), pre-warped: s/wr -> cr (z-1)/(z+1), cr = 1/tan(wr T/2).
  const double cr = 1.0 / std::tan(0.5 * TwoPi(rolloff_hz) * dt_s);
  n0_.push_back(1.0 / (cr + 1.0));
  n1_.push_back(1.0 / (cr + 1.0));
  a1_.push_back((1.0 - cr) / (1.0 + cr));
  g_ = 1.0;
  for (double n : n0_) g_ *= n;
  w_.assign(n0_.size(), 0.0);
  return Status::Ok();
}

void CreepInverseFilter::Reset() { std::fill(w_.begin(), w_.end(), 0.0); }

void CreepInverseFilter::SetSteadyState(double u) {
  // Every section has unit DC gain: y = u, w = y - n0 u.
  for (size_t i = 0; i < w_.size(); ++i) w_[i] = (1.0 - n0_[i]) * u;
}

void CreepInverseFilter::Shift(double delta) {
  for (size_t i = 0; i < w_.size(); ++i) w_[i] += (1.0 - n0_[i]) * delta;
}

double CreepInverseFilter::residual() const {
  double r = 0.0;
  for (size_t i = 0; i < w_.size(); ++i) r = n0_[i] * r + w_[i];
  return r;
}

double CreepInverseFilter::Step(double u) noexcept {
  double x = u;
  for (size_t i = 0; i < w_.size(); ++i) {
    const double y = n0_[i] * x + w_[i];
    w_[i] = -a1_[i] * w_[i] + (n1_[i] - a1_[i] * n0_[i]) * x;
    x = y;
  }
  return x;
}

signal::cd CreepInverseFilter::Response(double f_hz) const {
  const signal::cd zi = std::exp(signal::cd(0.0, -TwoPi(f_hz) * dt_));  // z^-1
  signal::cd h = 1.0;
  for (size_t i = 0; i < n0_.size(); ++i) h *= (n0_[i] + n1_[i] * zi) / (1.0 + a1_[i] * zi);
  return h;
}

ControllerLti CreepInverseFilter::ToLti() const {
  using signal::Mat;
  ControllerLti s = MakeLti(Mat::Zero(0, 0), Mat::Zero(0, 1), Mat::Zero(1, 0), Mat::Constant(1, 1, 1.0), dt_);
  for (size_t i = 0; i < n0_.size(); ++i) {
    const ControllerLti sec = MakeLti(Mat::Constant(1, 1, -a1_[i]), Mat::Constant(1, 1, n1_[i] - a1_[i] * n0_[i]), Mat::Constant(1, 1, 1.0),
                                      Mat::Constant(1, 1, n0_[i]), dt_);
    s = SeriesLti(s, sec);
  }
  return s;
}

// ---- controller ------------------------------------------------------------------------------

Status CreepCompController::DoConfigure(JsonReader& r, const ControllerContext& ctx) {
  const double fmax = 0.45 / ctx.sample_period_s;
  const std::vector<double> poles = r.numbers_or("pole_hz", 1e-9, fmax);
  const std::vector<double> zeros = r.numbers_or("zero_hz", 1e-9, fmax);
  if (!r.has("pole_hz")) r.fail("pole_hz", "missing (required list of the identified creep model's poles, Hz)");
  if (!r.has("zero_hz")) r.fail("zero_hz", "missing (required list of the identified creep model's zeros, Hz)");
  const double fr = r.number_or("rolloff_hz", 1e4, 10.0, fmax);
  const Json* inner = r.object("inner", true);
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(filt_.Configure(poles, zeros, fr, ctx.sample_period_s, ctx.path));
  ControllerContext ic = ctx;
  ic.path = r.path_of("inner");
  auto c = ControllerRegistry::CreateFromSpec(*inner, ic);
  if (!c.ok()) return c.status();
  inner_ = std::move(c.value());
  return Status::Ok();
}

void CreepCompController::DoReset() {
  inner_->Reset();
  filt_.Reset();
}

void CreepCompController::DoPreset(double u, double psd, double sp) {
  inner_->Preset(u, psd, sp);
  filt_.SetSteadyState(inner_->last_output());
}

void CreepCompController::DoShift(double d) noexcept {
  inner_->ShiftOutput(d);
  filt_.Shift(d);
}

double CreepCompController::Step(const Measurement& m) noexcept {
  // Inner range that keeps G u + R within [lo, hi] (G > 0).
  const double g = filt_.gain(), r = filt_.residual();
  inner_->SetOutputLimits((lo_ - r) / g, (hi_ - r) / g);
  const double u = inner_->Update(m);
  return filt_.Step(u);
}

Result<ControllerLti> CreepCompController::Linearize() const {
  auto in = inner_->Linearize();
  if (!in.ok()) return in.status();
  return SeriesLti(in.value(), filt_.ToLti());
}

std::vector<std::pair<std::string, double>> CreepCompController::Internals() const {
  std::vector<std::pair<std::string, double>> v = {{"feedthrough", filt_.gain()}, {"residual_V", filt_.residual()}};
  for (auto& [k, x] : inner_->Internals()) v.push_back({"inner." + k, x});
  return v;
}

std::unique_ptr<Controller> NewCreepCompController() { return std::make_unique<CreepCompController>(); }

}  // namespace afm::control
