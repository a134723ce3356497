#include "afm/physics/incontact.hpp"

#include <cmath>
#include <cstdio>
#include <limits>

#include "afm/core/units.hpp"

namespace afm::physics {
namespace {

using cd = std::complex<double>;

std::string Num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

bool In(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

Status RangeError(const std::string& field, double v, const std::string& range) {
  return Status::InvalidArgument(field + ": value " + Num(v) + " out of range " + range);
}

Status CheckRatio(double ratio) {
  if (!In(ratio, 0.0, 1e9) || ratio <= 0.0) return RangeError("in_contact.ratio", ratio, "(0, 1e9] (ks/kc)");
  return Status::Ok();
}

}  // namespace

InContactParams InContactParams::ThesisDefault() {
  auto p = InContactParamsFromTargets(InContactTargets{});
  return p.ok() ? *p : InContactParams{};
}

Status InContactParams::Validate() const {
  const std::string p = "in_contact.";
  if (!In(bend_f_hz, 0.0, 1e6) || bend_f_hz <= 0) return RangeError(p + "bend_f_hz", bend_f_hz, "(0, 1e6] Hz");
  if (!In(bend_zeta, 0.0, 5.0)) return RangeError(p + "bend_zeta", bend_zeta, "[0, 5]");
  if (!In(kz_m_per_V, 0.0, 1e-3) || kz_m_per_V <= 0) return RangeError(p + "kz_m_per_v", kz_m_per_V, "(0, 1e-3] m/V");
  if (!In(bend_kz_m_per_V, -1e-3, 1e-3)) return RangeError(p + "bend_kz_m_per_v", bend_kz_m_per_V, "[-1e-3, 1e-3] m/V");
  if (!In(k_theta_rad_per_V, -1.0, 1.0)) return RangeError(p + "k_theta_rad_per_v", k_theta_rad_per_V, "[-1, 1] rad/V");
  if (!In(tip_offset_m, -0.1, 0.1)) return RangeError(p + "tip_offset_m", tip_offset_m, "[-0.1, 0.1] m");
  if (!In(cantilever_length_m, 0.0, 0.01) || cantilever_length_m <= 0)
    return RangeError(p + "cantilever_length_m", cantilever_length_m, "(0, 0.01] m");
  if (!In(kc_n_per_m, 0.0, 1e3) || kc_n_per_m <= 0) return RangeError(p + "kc_n_per_m", kc_n_per_m, "(0, 1e3] N/m");
  if (!In(psd_V_per_rad, 0.0, 1e7) || psd_V_per_rad <= 0) return RangeError(p + "psd_v_per_rad", psd_V_per_rad, "(0, 1e7] V/rad");
  if (!In(cantilever_f_hz, 0.0, 1e8) || cantilever_f_hz <= 0) return RangeError(p + "cantilever_f_hz", cantilever_f_hz, "(0, 1e8] Hz");
  if (!In(cantilever_zeta, 0.0, 5.0)) return RangeError(p + "cantilever_zeta", cantilever_zeta, "[0, 5]");
  if (!In(electrode_volts_per_control_volt, 0.0, 1e4) || electrode_volts_per_control_volt <= 0)
    return RangeError(p + "electrode_volts_per_control_volt", electrode_volts_per_control_volt, "(0, 1e4]");
  return Status::Ok();
}

Result<InContactParams> InContactParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  InContactParams p, d = ThesisDefault();
  p.bend_f_hz = r.number_or("bend_f_hz", d.bend_f_hz, 1e-9, 1e6);
  p.bend_zeta = r.number_or("bend_zeta", d.bend_zeta, 0.0, 5.0);
  p.kz_m_per_V = r.number_or("kz_m_per_v", d.kz_m_per_V, 1e-18, 1e-3);
  p.bend_kz_m_per_V = r.number_or("bend_kz_m_per_v", d.bend_kz_m_per_V, -1e-3, 1e-3);
  p.k_theta_rad_per_V = r.number_or("k_theta_rad_per_v", d.k_theta_rad_per_V, -1.0, 1.0);
  p.tip_offset_m = r.number_or("tip_offset_m", d.tip_offset_m, -0.1, 0.1);
  p.cantilever_length_m = r.number_or("cantilever_length_m", d.cantilever_length_m, 1e-9, 0.01);
  p.kc_n_per_m = r.number_or("kc_n_per_m", d.kc_n_per_m, 1e-12, 1e3);
  p.psd_V_per_rad = r.number_or("psd_v_per_rad", d.psd_V_per_rad, 1e-12, 1e7);
  p.cantilever_f_hz = r.number_or("cantilever_f_hz", d.cantilever_f_hz, 1e-9, 1e8);
  p.cantilever_zeta = r.number_or("cantilever_zeta", d.cantilever_zeta, 0.0, 5.0);
  p.electrode_volts_per_control_volt = r.number_or("electrode_volts_per_control_volt", d.electrode_volts_per_control_volt, 1e-12, 1e4);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

Json InContactParams::ToJson() const {
  return {{"bend_f_hz", bend_f_hz},
          {"bend_zeta", bend_zeta},
          {"kz_m_per_v", kz_m_per_V},
          {"bend_kz_m_per_v", bend_kz_m_per_V},
          {"k_theta_rad_per_v", k_theta_rad_per_V},
          {"tip_offset_m", tip_offset_m},
          {"cantilever_length_m", cantilever_length_m},
          {"kc_n_per_m", kc_n_per_m},
          {"psd_v_per_rad", psd_V_per_rad},
          {"cantilever_f_hz", cantilever_f_hz},
          {"cantilever_zeta", cantilever_zeta},
          {"electrode_volts_per_control_volt", electrode_volts_per_control_volt}};
}

Result<InContactParams> InContactParamsFromTargets(const InContactTargets& t) {
  const std::string p = "in_contact_targets.";
  if (!In(t.crossover_ratio, 0.0, 1e6) || t.crossover_ratio <= 0) return RangeError(p + "crossover_ratio", t.crossover_ratio, "(0, 1e6]");
  if (!In(t.rigid_zero_hz, 0.0, 1e7) || t.rigid_zero_hz <= 0) return RangeError(p + "rigid_zero_hz", t.rigid_zero_hz, "(0, 1e7] Hz");
  if (!In(t.rigid_dc_gain_V_per_V, 0.0, 1e6) || t.rigid_dc_gain_V_per_V <= 0)
    return RangeError(p + "rigid_dc_gain_v_per_v", t.rigid_dc_gain_V_per_V, "(0, 1e6] V/V");
  InContactParams q;
  q.bend_f_hz = t.bend_f_hz;
  q.bend_zeta = t.bend_zeta;
  q.kz_m_per_V = t.kz_m_per_V;
  q.bend_kz_m_per_V = 0.0;
  q.cantilever_length_m = t.cantilever_length_m;
  q.kc_n_per_m = t.kc_n_per_m;
  const double lc = t.cantilever_length_m, ks = t.crossover_ratio;
  // rho(r*) = 0 with kzb = 0: x_tip = 2 Lc / (3 r*).
  q.tip_offset_m = 2.0 * lc * (1.0 + ks) / (3.0 * ks);
  // rho(1) = (kth / kz) (x_tip - 2 Lc / 3) = (kth / kz) 2 Lc / (3 k*).
  const double rho1 = (t.rigid_zero_hz / t.bend_f_hz) * (t.rigid_zero_hz / t.bend_f_hz) - 1.0;
  q.k_theta_rad_per_V = rho1 * ks * 3.0 * t.kz_m_per_V / (2.0 * lc);
  // |DC(r = 1)| = S 3 kz (1 + rho(1)) / (2 Lc).
  q.psd_V_per_rad = t.rigid_dc_gain_V_per_V / (3.0 * t.kz_m_per_V * (1.0 + rho1) / (2.0 * lc));
  AFM_RETURN_IF_ERROR(q.Validate());
  return q;
}

Result<InContactParams> InContactParamsForScanner(const ScannerModal& scanner, const InContactParams& base) {
  AFM_RETURN_IF_ERROR(scanner.Validate());
  AFM_RETURN_IF_ERROR(base.Validate());
  const int dom = scanner.DominantMode(ScannerModeKind::kBending, kOutThetaY, kVz);
  if (dom < 0) return Status::InvalidArgument("in-contact: the scanner has no bending mode with a Vz -> theta_y gain");
  const double a = base.electrode_volts_per_control_volt;
  InContactParams q = base;
  q.bend_f_hz = scanner.modes[dom].f_hz;
  q.bend_zeta = scanner.modes[dom].zeta;
  q.bend_kz_m_per_V = a * scanner.modes[dom].dc_gain(kOutZ, kVz);
  double kz = 0.0;
  for (size_t i = 0; i < scanner.modes.size(); ++i)
    if (static_cast<int>(i) != dom) kz += a * scanner.modes[i].dc_gain(kOutZ, kVz);
  q.kz_m_per_V = kz;
  AFM_RETURN_IF_ERROR(q.Validate());
  return q;
}

cd InContactReduced::Response(double f_hz) const {
  const cd s(0.0, TwoPi(f_hz));
  return (b2 * s * s + b1 * s + b0) / (s * s + a1 * s + a0) * (-kz_m_per_V);
}

Result<signal::ModalTf> InContactReduced::ToModalTf() const {
  signal::ModalTf tf;
  tf.gain = dc_gain_V_per_V;
  tf.poles = {pole};
  if (zeros_complex) {
    tf.zeros = {zero};
  } else {
    if (dc_gain_V_per_V == 0.0 || zero_roots[0].real() == 0.0 || zero_roots[1].real() == 0.0)
      return Status::Unimplemented("in-contact model: zero at the origin (DC gain 0) cannot be written as a ModalTf");
    for (const cd& z : zero_roots) tf.real_zeros_hz.push_back(-z.real() / (2.0 * kPi));
  }
  return tf;
}

Result<InContactReduced> ReduceInContact(const InContactParams& p, double ratio) {
  AFM_RETURN_IF_ERROR(p.Validate());
  AFM_RETURN_IF_ERROR(CheckRatio(ratio));
  InContactReduced m;
  m.ratio = ratio;
  m.r = ratio / (1.0 + ratio);
  m.kz_m_per_V = p.kz_m_per_V;
  const double w = TwoPi(p.bend_f_hz), lc = p.cantilever_length_m;
  const double g = 3.0 * m.r * p.psd_V_per_rad / (2.0 * lc);
  m.rho = (p.bend_kz_m_per_V + p.tip_offset_m * p.k_theta_rad_per_V) / p.kz_m_per_V -
          2.0 * lc * p.k_theta_rad_per_V / (3.0 * m.r * p.kz_m_per_V);
  m.a1 = 2.0 * p.bend_zeta * w;
  m.a0 = w * w;
  m.b2 = g;
  m.b1 = g * m.a1;
  m.b0 = g * m.a0 * (1.0 + m.rho);
  m.pole = {p.bend_f_hz, p.bend_zeta};
  const double c0 = m.a0 * (1.0 + m.rho);  // zeros: s^2 + a1 s + c0 = 0
  const cd disc = std::sqrt(cd(m.a1 * m.a1 - 4.0 * c0, 0.0));
  m.zero_roots[0] = 0.5 * (-m.a1 - disc);
  m.zero_roots[1] = 0.5 * (-m.a1 + disc);
  m.zeros_complex = 1.0 + m.rho > 0.0;
  if (m.zeros_complex) {
    const double wz = w * std::sqrt(1.0 + m.rho);
    m.zero = {wz / (2.0 * kPi), p.bend_zeta / std::sqrt(1.0 + m.rho)};
    m.zero_to_pole_ratio = wz / w;
  } else {
    m.zero_to_pole_ratio = std::numeric_limits<double>::quiet_NaN();
  }
  m.dc_gain_V_per_V = -p.kz_m_per_V * g * (1.0 + m.rho);
  m.dc_force_n_per_V = p.kc_n_per_m * m.r * (p.kz_m_per_V + p.bend_kz_m_per_V + p.tip_offset_m * p.k_theta_rad_per_V);
  return m;
}

Result<std::vector<cd>> FullOrderInContactResponse(const ScannerModal& scanner, const InContactParams& p, double ratio,
                                                   const std::vector<double>& f_hz) {
  AFM_RETURN_IF_ERROR(scanner.Validate());
  AFM_RETURN_IF_ERROR(p.Validate());
  AFM_RETURN_IF_ERROR(CheckRatio(ratio));
  const int dom = scanner.DominantMode(ScannerModeKind::kBending, kOutThetaY, kVz);
  if (dom < 0) return Status::InvalidArgument("in-contact full order: the scanner has no bending mode with a Vz -> theta_y gain");
  const double a = p.electrode_volts_per_control_volt;
  const double tilt1 = -a * scanner.modes[dom].dc_gain(kOutThetaY, kVz);  // cantilever tilt, rad per control V
  const double scale = p.k_theta_rad_per_V / tilt1;
  const double wc = TwoPi(p.cantilever_f_hz), lc = p.cantilever_length_m;
  std::vector<cd> out;
  out.reserve(f_hz.size());
  for (double f : f_hz) {
    const cd s(0.0, TwoPi(f));
    cd zh = 0.0, th = 0.0;
    for (const auto& m : scanner.modes) {
      const double w = TwoPi(m.f_hz);
      const cd gm = w * w / (s * s + 2.0 * m.zeta * w * s + w * w);
      zh += a * m.dc_gain(kOutZ, kVz) * gm;
      if (m.kind == ScannerModeKind::kBending) th += scale * (-a * m.dc_gain(kOutThetaY, kVz)) * gm;
    }
    const cd zt = zh + p.tip_offset_m * th;
    const cd sn = s / wc;
    const cd wdef = -(ratio + sn * sn) / (sn * sn + 2.0 * p.cantilever_zeta * sn + 1.0 + ratio) * zt;
    out.push_back(p.psd_V_per_rad * (th + 3.0 * wdef / (2.0 * lc)));
  }
  return out;
}

}  // namespace afm::physics
