// The modal plant's out-of-contact path (air_path.hpp: model, units, thesis sections).
#include "afm/physics/air_path.hpp"

#include <cmath>

#include "afm/core/units.hpp"

namespace afm::physics {

const FieldTable<AirPathParams>& AirPathParams::Fields() {
  static const FieldTable<AirPathParams> t{
      "air",
      {{"bending_f_hz", "Hz", 1.0, 1e5, &AirPathParams::bending_f_hz, "first bending mode of the scanner (thesis Fig. 4-3: 380 Hz)"},
       {"bending_zeta", "1", 1e-4, 1.0, &AirPathParams::bending_zeta, "damping ratio of that mode"},
       {"tilt_rad_per_m", "rad/m", -1e4, 1e4, &AirPathParams::tilt_rad_per_m,
        "static holder tilt per metre of z (thesis 3.3: 2e-5 rad per 5 um of z)"},
       {"bending_share", "1", 0.0, 1.0, &AirPathParams::bending_share, "share of the tilt carried by the first bending mode"},
       {"cantilever_f_hz", "Hz", 10.0, 1e7, &AirPathParams::cantilever_f_hz, "the free cantilever's first mode"},
       {"cantilever_zeta", "1", 1e-4, 1.0, &AirPathParams::cantilever_zeta, "its damping ratio"},
       {"cantilever_length_um", "um", 1.0, 1e4, &AirPathParams::cantilever_length_m,
        "cantilever length: the optical lever's volts per radian are S_m L / 1.3765", 1e-6},
       {"amplifier_f_hz", "Hz", 10.0, 1e7, &AirPathParams::amplifier_f_hz, "each of the Z amplifier's two 2nd-order sections"},
       {"amplifier_zeta", "1", 0.05, 1.0, &AirPathParams::amplifier_zeta, "their damping ratio"}},
      {}};
  return t;
}

Status AirPathParams::Validate() const { return ValidateFields(Fields(), *this); }

Result<AirPathParams> AirPathParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  AirPathParams p;
  ReadFields(Fields(), r, p);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

Result<signal::StateSpace> AirPathStateSpace(const AirPathParams& p, double s_m, double k_zp) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (!(std::isfinite(s_m) && std::isfinite(k_zp) && k_zp != 0))
    return Status::InvalidArgument("air: the plant's PSD gain and k_zp must be finite, k_zp nonzero");
  const double wb = 2 * kPi * p.bending_f_hz, zb = p.bending_zeta;
  const double wc = 2 * kPi * p.cantilever_f_hz, zc = p.cantilever_zeta;
  const double L = p.cantilever_length_m;
  const double g_th = p.bending_share * p.tilt_rad_per_m * k_zp;  // rad of static tilt per control volt
  const double s_rad = s_m * L / kAirEndSlope;                    // V/rad
  const double a_u = s_m * kAirGammaU * k_zp;                     // V/V: the lever's base translation, in PSD volts
  const double a_th = s_m * kAirGammaTheta * L * g_th;            // V/V: its base rotation, in PSD volts
  const double wa = 2 * kPi * p.amplifier_f_hz, za = p.amplifier_zeta;
  // States (balanced pairs: x' = w y, y' = -w x - 2 zeta w y + w input, static x = input):
  //   0, 1 the amplifier's first section (input u), 2, 3 its second (input state 0): state 2 = z / k_zp;
  //   4, 5 the bending pair (input state 2): state 4 = th_b / g_th;
  //   6, 7 the lever filter L(s) = (w_c^2 + 2 zeta_c w_c s) / (s^2 + 2 zeta_c w_c s + w_c^2) of
  //   v = a_u x2 - a_th x4 (L v = x6 + 2 zeta_c x7), so that S_m q = H_c v = v - L v and
  //   psd_air = s_rad g_th x4 + v - x6 - 2 zeta_c x7.
  signal::StateSpace ss;
  ss.A = signal::Mat::Zero(8, 8);
  ss.B = signal::Mat::Zero(8, 1);
  ss.C = signal::Mat::Zero(1, 8);
  ss.D = signal::Mat::Zero(1, 1);
  auto pair = [&](int i, double w, double z) {
    ss.A(i, i + 1) = w;
    ss.A(i + 1, i) = -w;
    ss.A(i + 1, i + 1) = -2 * z * w;
  };
  pair(0, wa, za);
  ss.B(1, 0) = wa;
  pair(2, wa, za);
  ss.A(3, 0) = wa;
  pair(4, wb, zb);
  ss.A(5, 2) = wb;
  pair(6, wc, zc);
  ss.A(7, 2) = wc * a_u;
  ss.A(7, 4) = -wc * a_th;
  ss.C(0, 2) = a_u;
  ss.C(0, 4) = s_rad * g_th - a_th;
  ss.C(0, 6) = -1.0;
  ss.C(0, 7) = -2 * zc;
  return ss;
}

std::complex<double> AirPathResponse(const AirPathParams& p, double s_m, double k_zp, double f_hz) {
  const std::complex<double> s(0.0, 2 * kPi * f_hz);
  const double wb = 2 * kPi * p.bending_f_hz, wc = 2 * kPi * p.cantilever_f_hz;
  const double wa = 2 * kPi * p.amplifier_f_hz;
  const std::complex<double> amp = wa * wa / (s * s + 2 * p.amplifier_zeta * wa * s + wa * wa);
  const std::complex<double> zk = k_zp * amp * amp;  // z per control volt
  const std::complex<double> th = p.bending_share * p.tilt_rad_per_m * zk * wb * wb / (s * s + 2 * p.bending_zeta * wb * s + wb * wb);
  const std::complex<double> hc = s * s / (s * s + 2 * p.cantilever_zeta * wc * s + wc * wc);
  const double L = p.cantilever_length_m;
  return s_m * L / kAirEndSlope * th + s_m * hc * (kAirGammaU * zk - kAirGammaTheta * L * th);
}

}  // namespace afm::physics
