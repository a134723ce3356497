// The piezoresistive calibration cantilever (thesis Ch. 3); contract in zcal_cantilever.hpp.
#include "afm/physics/zcal_cantilever.hpp"

#include <cmath>
#include <utility>

#include "afm/core/units.hpp"

namespace afm::physics {

Status ZCalCantileverParams::Validate() const {
  auto bad = [](const char* f, const char* range) {
    return Status::InvalidArgument(std::string("zcal.") + f + ": out of range (allowed " + range + ")");
  };
  if (!(f_c_hz > 0 && f_c_hz < 1e6)) return bad("f_c_hz", "(0, 1e6) Hz");
  if (!(q >= 0.5 && q <= 1e5)) return bad("q", "[0.5, 1e5]");
  if (!(sensitivity_V_per_m > 0 && sensitivity_V_per_m <= 1e9)) return bad("sensitivity_V_per_m", "(0, 1e9] V/m");
  if (!(noise_m_per_sqrt_hz >= 0 && noise_m_per_sqrt_hz <= 1e-6)) return bad("noise_m_per_sqrt_hz", "[0, 1e-6] m/sqrt(Hz)");
  if (orientation != 1.0 && orientation != -1.0) return bad("orientation", "+1 or -1");
  if (!(offset_V >= -10 && offset_V <= 10)) return bad("offset_V", "[-10, 10] V");
  return Status::Ok();
}

Result<ZCalCantileverParams> ZCalCantileverParams::FromJson(const Json& j, const std::string& path) {
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected an object");
  ZCalCantileverParams p;
  JsonReader r(j, path);
  p.f_c_hz = r.number_or("f_c_hz", p.f_c_hz, 1e-3, 1e6);
  p.q = r.number_or("q", p.q, 0.5, 1e5);
  p.sensitivity_V_per_m = r.number_or("sensitivity_V_per_m", p.sensitivity_V_per_m, 1e-9, 1e9);
  p.noise_m_per_sqrt_hz = r.number_or("noise_m_per_sqrt_hz", p.noise_m_per_sqrt_hz, 0, 1e-6);
  p.orientation = r.number_or("orientation", p.orientation, -1, 1);
  p.offset_V = r.number_or("offset_V", p.offset_V, -10, 10);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

Result<ZCalCantilever> ZCalCantilever::Create(const ZCalCantileverParams& p, double dt_s) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (!(dt_s > 0 && dt_s < 1.0 / (2.0 * p.f_c_hz))) return Status::InvalidArgument("zcal: the sample rate must exceed twice f_c_hz");
  ZCalCantilever c;
  c.p_ = p;
  const double w = TwoPi(p.f_c_hz), a1 = w / p.q, a0 = w * w;
  // -s^2 / (s^2 + a1 s + a0) = -1 + (a1 s + a0) / (s^2 + a1 s + a0): controllable form.
  signal::StateSpace ss;
  ss.A = signal::Mat{{0.0, 1.0}, {-a0, -a1}};
  ss.B = signal::Mat{{0.0}, {1.0}};
  ss.C = signal::Mat{{a0, a1}};
  ss.D = signal::Mat{{-1.0}};
  // The base moves smoothly (a scanner does not jump with the DAC's steps): linear from the
  // previous sample's z_p to this one's over the period (first-order hold, exact for such a
  // motion; a staircase would put an impulse of acceleration into every sample). The stepper's
  // B1 multiplies the previous input, the FOH's B1 the next: swapped.
  signal::DiscreteStateSpace d = signal::FohDiscretize(ss, dt_s);
  std::swap(d.B0, d.B1);
  d.fractional = true;
  c.h_.Configure(d);
  c.q_static_ = -p.orientation * ZCalCantileverParams::kGravity_m_s2 / a0;
  // White noise of density n (m / sqrt(Hz)) sampled at 1 / dt: sigma = n sqrt(1 / (2 dt)).
  c.noise_sigma_V_ = p.sensitivity_V_per_m * p.noise_m_per_sqrt_hz * std::sqrt(0.5 / dt_s);
  c.Reset(0);
  return c;
}

void ZCalCantilever::Reset(uint64_t seed) {
  h_.Reset();
  rng_ = Rng(seed, "zcal_cantilever.noise");
  q_ = q_static_;
}

void ZCalCantilever::SetSteadyState(double z_p_m) {
  h_.SetSteadyState(z_p_m);
  q_ = q_static_;
}

double ZCalCantilever::Step(double z_p_m) noexcept {
  q_ = q_static_ + h_.Advance(z_p_m);
  return p_.sensitivity_V_per_m * q_ + p_.offset_V + noise_sigma_V_ * rng_.Normal();
}

}  // namespace afm::physics
