#include "afm/physics/modal_plant.hpp"

#include <cmath>

#include "afm/core/units.hpp"

namespace afm::physics {

Status ModalPlantParams::Validate() const {
  auto bad = [](const std::string& f, const std::string& range) {
    return Status::InvalidArgument("modal plant: " + f + " out of range " + range);
  };
  if (!(sample_rate_hz >= 100 && sample_rate_hz <= 10e6)) return bad("sample_rate_hz", "[100, 1e7] Hz");
  if (!(std::fabs(tf.gain) > 0 && std::fabs(tf.gain) < 1e6)) return bad("gain", "0 < |gain| < 1e6 V/V");
  if (!(k_zp_m_per_V > 0 && k_zp_m_per_V < 1e-3)) return bad("k_zp_m_per_V", "(0, 1e-3] m/V");
  if (!(k_xy_m_per_V > 0 && k_xy_m_per_V < 1e-3)) return bad("k_xy_m_per_V", "(0, 1e-3] m/V");
  if (!(xy_bandwidth_hz > 0 && xy_bandwidth_hz < sample_rate_hz)) return bad("xy_bandwidth_hz", "(0, sample rate)");
  if (!(pulloff_V >= 0 && pulloff_V < 100)) return bad("pulloff_V", "[0, 100) V");
  if (!(std::fabs(gap0_m) < 1e-3)) return bad("gap0_m", "(-1e-3, 1e-3) m");
  if (!(cantilever_k_N_per_m > 0 && cantilever_k_N_per_m < 1e4)) return bad("cantilever_k_N_per_m", "(0, 1e4) N/m");
  if (!(noise_rms_m >= 0 && noise_rms_m < 1e-6)) return bad("noise_rms_m", "[0, 1e-6) m");
  if (!(noise_bandwidth_hz > 0 && noise_bandwidth_hz < sample_rate_hz / 2)) return bad("noise_bandwidth_hz", "(0, Nyquist)");
  if (Status s = creep.Validate(); !s.ok()) return s.WithPrefix("modal plant");
  if (tf.relative_degree() < 0) return bad("zeros", "(no more zeros than poles)");
  if (has_air) AFM_RETURN_IF_ERROR(air.Validate().WithPrefix("modal plant"));
  if (has_zcal) AFM_RETURN_IF_ERROR(zcal.Validate().WithPrefix("modal plant"));
  return Status::Ok();
}

Result<ModalPlantParams> ModalPlantParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ModalPlantParams p;
  const Json* tf = r.object("transfer_function", true);
  if (tf) {
    auto m = signal::ModalTf::FromJson(*tf, r.path_of("transfer_function"));
    if (!m.ok()) return m.status();
    p.tf = *m;
  }
  p.sample_rate_hz = r.number_or("sample_rate_hz", p.sample_rate_hz, 100, 10e6);
  p.k_zp_m_per_V = r.number_or("k_zp_nm_per_V", p.k_zp_m_per_V * 1e9, 1e-3, 1e6) * 1e-9;
  p.k_xy_m_per_V = r.number_or("k_xy_um_per_V", p.k_xy_m_per_V * 1e6, 1e-6, 1e3) * 1e-6;
  p.xy_bandwidth_hz = r.number_or("xy_bandwidth_hz", p.xy_bandwidth_hz, 1e-3, 1e6);
  p.pulloff_V = r.number_or("pulloff_V", p.pulloff_V, 0, 100);
  p.gap0_m = r.number_or("gap0_nm", p.gap0_m * 1e9, -1e6, 1e6) * 1e-9;
  p.cantilever_k_N_per_m = r.number_or("cantilever_k_N_per_m", p.cantilever_k_N_per_m, 1e-6, 1e4);
  p.noise_rms_m = r.number_or("noise_rms_A", p.noise_rms_m * 1e10, 0, 1e4) * 1e-10;
  p.noise_bandwidth_hz = r.number_or("noise_bandwidth_hz", p.noise_bandwidth_hz, 1, 1e7);
  if (const Json* d = r.object("drift", false)) {
    JsonReader dr(*d, r.path_of("drift"));
    p.drift.rate_V_per_s = dr.number_or("rate_V_per_s", 0.0, -100, 100);
    // The same drift stated as apparent deflection (thesis 4.9 quotes it so: 1.4 A/s), converted
    // with the profile's PSD sensitivity (DC gain / k_zp, read above); one of the two, not both.
    if (dr.has("rate_A_per_s")) {
      if (dr.has("rate_V_per_s")) dr.fail("rate_A_per_s", "give rate_A_per_s or rate_V_per_s, not both");
      p.drift.rate_V_per_s = dr.number_or("rate_A_per_s", 0.0, -1e4, 1e4) * 1e-10 * p.psd_V_per_m();
    }
    p.drift.walk_V_per_sqrt_s = dr.number_or("walk_V_per_sqrt_s", 0.0, 0, 100);
    dr.reject_unknown();
    r.merge(dr.status());
  }
  if (const Json* a = r.object("air", false)) {
    auto air = AirPathParams::FromJson(*a, r.path_of("air"));
    if (!air.ok())
      r.merge(air.status());
    else {
      p.has_air = true;
      p.air = *air;
    }
  }
  if (const Json* z = r.object("zcal", false)) {
    auto zc = ZCalCantileverParams::FromJson(*z, r.path_of("zcal"));
    if (!zc.ok())
      r.merge(zc.status());
    else {
      p.has_zcal = true;
      p.zcal = *zc;
    }
  }
  ReadCreepSection(r, &p.creep);
  p.voltage_effects = ReadEffectSections(r, EffectSite::kVoltage);
  p.sensor_effects = ReadEffectSections(r, EffectSite::kSensor);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

ModalPlant::ModalPlant(const ModalPlantParams& p, const Topography* topo) : p_(p), topo_(topo), dt_(1.0 / p.sample_rate_hz) {}

Result<std::unique_ptr<ModalPlant>> ModalPlant::Create(const ModalPlantParams& p, const Topography* topo) {
  AFM_RETURN_IF_ERROR(p.Validate());
  std::unique_ptr<ModalPlant> m(new ModalPlant(p, topo));
  signal::ModalTf g = p.tf;
  const double delay = g.delay_s;
  g.offset = 0.0;
  g.delay_s = 0.0;
  auto ss = g.ToStateSpace();
  if (!ss.ok()) return ss.status();
  m->g_.Configure(signal::ZohDiscretize(*ss, m->dt_, delay));
  if (p.creep.enabled()) {
    auto cr = LtiCreep::Create(p.creep, m->dt_);
    if (!cr.ok()) return cr.status();
    m->creep_ = std::move(*cr);
  }
  auto ve = CreateEffects(p.voltage_effects, m->dt_);
  if (!ve.ok()) return ve.status();
  m->voltage_ = std::move(*ve);
  auto se = CreateEffects(p.sensor_effects, m->dt_);
  if (!se.ok()) return se.status();
  m->sensor_ = std::move(*se);
  if (p.has_air) {
    auto air = AirPathStateSpace(p.air, p.psd_V_per_m(), p.k_zp_m_per_V);
    if (!air.ok()) return air.status();
    m->air_.Configure(signal::ZohDiscretize(*air, m->dt_));
  }
  if (p.has_zcal) {
    auto zc = ZCalCantilever::Create(p.zcal, m->dt_);
    if (!zc.ok()) return zc.status();
    m->zcal_ = std::move(*zc);
  }
  signal::ModalTf lp;
  lp.real_poles_hz = {p.xy_bandwidth_hz};
  m->lpx_.Configure(signal::ZohDiscretize(*lp.ToStateSpace(), m->dt_));
  m->lpy_.Configure(signal::ZohDiscretize(*lp.ToStateSpace(), m->dt_));
  if (p.noise_rms_m > 0) {
    // White N(0,1) through a 2nd-order Butterworth; scale so the output RMS is noise_rms.
    signal::ModalTf nb;
    nb.poles = {{p.noise_bandwidth_hz, std::sqrt(0.5)}};
    auto d = signal::ZohDiscretize(*nb.ToStateSpace(), m->dt_);
    m->noise_lp_.Configure(d);
    // Stationary variance of x[k+1] = Ad x + B0 w: P = Ad P Ad' + B0 B0' (fixed point).
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(d.states(), d.states());
    for (int i = 0; i < 20000; ++i) {
      Eigen::MatrixXd Pn = d.Ad * P * d.Ad.transpose() + d.B0 * d.B0.transpose();
      if ((Pn - P).norm() < 1e-14 * Pn.norm()) {
        P = Pn;
        break;
      }
      P = Pn;
    }
    const double var = (d.C * P * d.C.transpose())(0, 0);
    m->noise_gain_ = p.noise_rms_m * p.psd_V_per_m() / std::sqrt(var);
  }
  m->Reset(0);
  return m;
}

void ModalPlant::Reset(uint64_t seed) {
  g_.Reset();
  if (p_.creep.enabled()) creep_.Reset();
  lpx_.Reset();
  lpy_.Reset();
  noise_lp_.Reset();
  if (p_.has_air) air_.Reset();
  if (p_.has_zcal) zcal_.Reset(seed);
  for (auto& e : voltage_) e->Reset();
  for (auto& e : sensor_) e->Reset();
  noise_rng_ = Rng(seed, "modal_plant.noise");
  drift_rng_ = Rng(seed, "modal_plant.drift");
  t_ = 0.0;
  walk_ = 0.0;
  in_contact_ = p_.gap0_m <= 0.0;
}

void ModalPlant::SetSteadyState(double vz0_V, bool in_contact) {
  double u = vz0_V;
  for (auto& e : voltage_) {
    e->SetSteadyState(u);
    u = e->Step({u, in_contact});
  }
  if (p_.creep.enabled()) creep_.SetSteadyState(u);
  g_.SetSteadyState(u);
  if (p_.has_air) air_.SetSteadyState(u);
  if (p_.has_zcal) zcal_.SetSteadyState(p_.k_zp_m_per_V * u);
  for (auto& e : sensor_) e->SetSteadyState(vz0_V);
  in_contact_ = in_contact;
}

PlantCalibration ModalPlant::calibration() const {
  PlantCalibration c;
  c.k_xy_m_per_V = p_.k_xy_m_per_V;
  c.k_cantilever_N_per_m = p_.cantilever_k_N_per_m;
  return c;
}

Status ModalPlant::Preset(double vz0_V, bool in_contact) {
  SetSteadyState(vz0_V, in_contact);
  return Status::Ok();
}

void ModalPlant::Step(const PlantInput& in, PlantOutput* out) noexcept {
  double u = in.vz_V;
  for (auto& e : voltage_) u = e->Step({u, in_contact_});
  if (p_.creep.enabled()) u = creep_.Advance(u);
  const double s_g = g_.Advance(u);
  const double air = p_.has_air ? air_.Advance(u) : 0.0;
  const double x = p_.k_xy_m_per_V * lpx_.Advance(in.vx_V);
  const double y = p_.k_xy_m_per_V * lpy_.Advance(in.vy_V);
  const double h = topo_ ? topo_->Height(x, y) : 0.0;
  const double s = s_g + p_.psd_V_per_m() * (h - p_.gap0_m);
  if (in_contact_ && s < -p_.pulloff_V)
    in_contact_ = false;
  else if (!in_contact_ && s >= 0.0)
    in_contact_ = true;
  double noise = 0.0;
  if (noise_gain_ > 0) noise = noise_gain_ * noise_lp_.Advance(noise_rng_.Normal());
  double drift = 0.0;
  if (p_.drift.enabled()) {
    walk_ += p_.drift.walk_V_per_sqrt_s * std::sqrt(dt_) * drift_rng_.Normal();
    drift = p_.drift.rate_V_per_s * (t_ + dt_) + walk_;
  }
  const double defl_V = in_contact_ ? s : 0.0;
  out->psd_V = p_.tf.offset + (in_contact_ ? defl_V : air) + drift + noise;
  if (!sensor_.empty()) {
    double add = 0.0;
    for (auto& e : sensor_) add += e->Step({in.vz_V, in_contact_});
    out->psd_V += add;
  }
  out->lateral_psd_V = 0.0;
  out->x_m = x;
  out->y_m = y;
  out->z_m = p_.k_zp_m_per_V * u;
  out->zcal_V = p_.has_zcal ? zcal_.Step(out->z_m) : 0.0;
  out->deflection_m = defl_V / p_.psd_V_per_m();
  out->force_N = p_.cantilever_k_N_per_m * out->deflection_m;
  out->height_m = h;
  out->in_contact = in_contact_;
  t_ += dt_;
}

}  // namespace afm::physics
