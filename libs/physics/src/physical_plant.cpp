#include "afm/physics/physical_plant.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/units.hpp"
#include "afm/physics/noise.hpp"

namespace afm::physics {

namespace {

constexpr double kGamma = 1.0 - 0.70710678118654752440;  // SDIRK2 (Alexander), L-stable

Result<signal::StateSpace> CreepBlock(const CreepLtiParams& c) {
  if (!c.enabled()) {
    signal::StateSpace id;
    id.A = Eigen::MatrixXd::Zero(0, 0);
    id.B = Eigen::MatrixXd::Zero(0, 5);
    id.C = Eigen::MatrixXd::Zero(5, 0);
    id.D = Eigen::MatrixXd::Identity(5, 5);
    return id;
  }
  signal::ModalTf g;
  g.real_poles_hz = c.poles_hz;
  g.real_zeros_hz = c.zeros_hz;
  auto one = g.ToStateSpace();
  if (!one.ok()) return one.status();
  return signal::BlockDiag({*one, *one, *one, *one, *one});
}

}  // namespace

PhysicalPlantParams::PhysicalPlantParams() {
  cantilever.modes = 1;  // the 6.9.2 simulation plant's "single mode for the cantilever"
}

Status PhysicalPlantParams::Validate() const {
  auto bad = [](const std::string& f, const std::string& r) {
    return Status::Error("physical plant: " + f + " out of range " + r);
  };
  if (!(sample_rate_hz >= 1e3 && sample_rate_hz <= 10e6)) return bad("sample_rate_hz", "[1e3, 1e7] Hz");
  AFM_RETURN_IF_ERROR(amp_xy.Validate());
  AFM_RETURN_IF_ERROR(amp_z.Validate());
  AFM_RETURN_IF_ERROR(dac.Validate());
  AFM_RETURN_IF_ERROR(adc.Validate());
  AFM_RETURN_IF_ERROR(scanner.Validate());
  AFM_RETURN_IF_ERROR(cantilever.Validate());
  AFM_RETURN_IF_ERROR(contact.Validate());
  if (creep.poles_hz.size() != creep.zeros_hz.size()) return bad("creep.zeros_hz", "(as many as poles)");
  if (!(std::fabs(gap0_m) <= 1e-4)) return bad("gap0_nm", "[-1e5, 1e5] nm");
  if (!(psd_V_per_rad > 0 && psd_V_per_rad < 1e7)) return bad("psd_V_per_rad", "(0, 1e7)");
  if (!(lateral_psd_V_per_rad >= 0 && lateral_psd_V_per_rad < 1e7)) return bad("lateral_psd_V_per_rad", "[0, 1e7)");
  if (!(detector_noise_rms_m >= 0 && detector_noise_rms_m < 1e-6)) return bad("detector_noise_rms_A", "[0, 1e4) A");
  if (!(detector_noise_bandwidth_hz > 0 && detector_noise_bandwidth_hz < sample_rate_hz / 2))
    return bad("detector_noise_bandwidth_hz", "(0, Nyquist)");
  if (!(temperature_k > 0 && temperature_k < 2000)) return bad("temperature_k", "(0, 2000) K");
  if (!(friction_velocity_m_s > 0 && friction_velocity_m_s < 1)) return bad("friction_velocity_um_s", "(0, 1e6) um/s");
  if (substeps_contact < 6 || substeps_contact > 256) return bad("substeps_contact", "[6, 256]");
  if (!(contact_damping_n_s_per_m >= 0 && contact_damping_n_s_per_m < 1)) return bad("contact_damping_n_s_per_m", "[0, 1) N s/m");
  return Status::Ok();
}

Result<PhysicalPlantParams> PhysicalPlantParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  PhysicalPlantParams p;
  p.sample_rate_hz = r.number_or("sample_rate_hz", p.sample_rate_hz, 1e3, 10e6);
  if (const Json* a = r.object("amplifier", false)) {
    JsonReader ar(*a, r.path_of("amplifier"));
    if (const Json* x = ar.object("xy", false)) {
      auto v = HvAmpChannelParams::FromJson(*x, ar.path_of("xy"));
      if (!v.ok()) return v.status();
      p.amp_xy = *v;
    }
    if (const Json* z = ar.object("z", false)) {
      auto v = HvAmpChannelParams::FromJson(*z, ar.path_of("z"));
      if (!v.ok()) return v.status();
      p.amp_z = *v;
    }
    ar.reject_unknown();
    r.merge(ar.status());
  }
  if (const Json* d = r.object("dac", false)) {
    auto v = ConverterParams::FromJson(*d, r.path_of("dac"), 14);
    if (!v.ok()) return v.status();
    p.dac = *v;
  }
  if (const Json* d = r.object("adc", false)) {
    auto v = ConverterParams::FromJson(*d, r.path_of("adc"), 16);
    if (!v.ok()) return v.status();
    p.adc = *v;
  }
  p.quantize = r.boolean_or("quantize", true);
  if (const Json* s = r.object("scanner", false)) {
    JsonReader sr(*s, r.path_of("scanner"));
    const Json* modal = sr.object("modal", false);
    const Json* geo = sr.object("geometry", false);
    const bool td = sr.boolean_or("thesis_default", false);
    if ((modal != nullptr) + (geo != nullptr) + (td ? 1 : 0) != 1) {
      sr.fail("modal", "give exactly one of \"modal\", \"geometry\", \"thesis_default\": true");
    } else if (modal) {
      auto v = ScannerModal::FromJson(*modal, sr.path_of("modal"));
      if (!v.ok()) return v.status();
      p.scanner = *v;
    } else if (geo) {
      auto g = ScannerGeometryParams::FromJson(*geo, sr.path_of("geometry"));
      if (!g.ok()) return g.status();
      auto m = BuildScannerGeometry(*g);
      if (!m.ok()) return m.status();
      p.scanner = m->modal;
    }
    sr.reject_unknown();
    r.merge(sr.status());
  }
  if (const Json* c = r.object("creep", false)) {
    JsonReader cr(*c, r.path_of("creep"));
    p.creep.poles_hz = cr.numbers_or("poles_hz", 1e-9, 1e6);
    p.creep.zeros_hz = cr.numbers_or("zeros_hz", 1e-9, 1e6);
    if (cr.ok() && p.creep.poles_hz.size() != p.creep.zeros_hz.size())
      cr.fail("zeros_hz", "must have as many entries as poles_hz (relative degree zero)");
    cr.reject_unknown();
    r.merge(cr.status());
  }
  if (const Json* c = r.object("cantilever", false)) {
    Json cj = *c;
    if (!cj.contains("modes")) cj["modes"] = 1;
    auto v = CantileverParams::FromJson(cj, r.path_of("cantilever"));
    if (!v.ok()) return v.status();
    p.cantilever = *v;
  }
  if (const Json* c = r.object("contact", false)) {
    auto v = ContactLawParams::FromJson(*c, r.path_of("contact"));
    if (!v.ok()) return v.status();
    p.contact = *v;
  }
  p.gap0_m = r.number_or("gap0_nm", p.gap0_m * 1e9, -1e5, 1e5) * 1e-9;
  p.psd_V_per_rad = r.number_or("psd_V_per_rad", p.psd_V_per_rad, 1e-6, 1e7);
  p.lateral_psd_V_per_rad = r.number_or("lateral_psd_V_per_rad", p.lateral_psd_V_per_rad, 0, 1e7);
  p.detector_noise_rms_m = r.number_or("detector_noise_rms_A", 0.0, 0, 1e4) * 1e-10;
  p.detector_noise_bandwidth_hz = r.number_or("detector_noise_bandwidth_hz", p.detector_noise_bandwidth_hz, 1, 1e7);
  p.thermal_noise = r.boolean_or("thermal_noise", false);
  p.temperature_k = r.number_or("temperature_k", p.temperature_k, 1e-3, 2000);
  p.friction_velocity_m_s = r.number_or("friction_velocity_um_s", p.friction_velocity_m_s * 1e6, 1e-6, 1e6) * 1e-6;
  p.substeps_contact = r.integer_or("substeps_contact", p.substeps_contact, 6, 256);
  p.contact_damping_n_s_per_m = r.number_or("contact_damping_n_s_per_m", p.contact_damping_n_s_per_m, 0, 1);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

double EquilibriumIndentation(const ContactLaw& law, double compliance_m_per_n, double q0,
                              bool* in_contact) {
  // phi(d) = d + C F(d) - q0 on one branch; increasing for d -> -inf and d -> +inf.
  auto phi = [&](double d, bool in) { return d + compliance_m_per_n * law.EvaluateBranch(d, in).force_n - q0; };
  auto bisect = [&](double lo, double hi, bool in) {
    for (int i = 0; i < 200 && hi - lo > 1e-16; ++i) {
      const double mid = 0.5 * (lo + hi);
      (phi(mid, in) > 0 ? hi : lo) = mid;
    }
    return 0.5 * (lo + hi);
  };
  const double on = law.onset_delta_m(), loss = law.loss_delta_m();
  // Free branch: F < 0, so phi(q0) <= 0; the stable free equilibrium is the first upward sign
  // change of phi between q0 and the point of contact (none: the probe snaps into contact).
  if (q0 < on) {
    const int n = 4000;
    double prev = q0;
    for (int k = 1; k <= n; ++k) {
      const double d = q0 + (on - q0) * k / n;
      if (phi(d, false) > 0) {
        *in_contact = false;
        return bisect(prev, d, false);
      }
      prev = d;
    }
  }
  double hi = loss + 1e-9;
  while (phi(hi, true) < 0 && hi < loss + 1.0) hi = loss + 2 * (hi - loss);
  *in_contact = true;
  return bisect(loss, hi, true);
}

PhysicalPlant::PhysicalPlant(const PhysicalPlantParams& p, const Topography* topo, ContactLaw law,
                             Cantilever c)
    : p_(p), topo_(topo), law_(std::move(law)), cant_(std::move(c)), dt_(1.0 / p.sample_rate_hz),
      dac_(p.dac.bits, p.dac.full_scale_v), adc_(p.adc.bits, p.adc.full_scale_v) {}

Result<std::unique_ptr<PhysicalPlant>> PhysicalPlant::Create(const PhysicalPlantParams& p,
                                                             const Topography* topo) {
  AFM_RETURN_IF_ERROR(p.Validate());
  auto law = ContactLaw::Create(p.contact);
  if (!law.ok()) return law.status();
  auto cant = Cantilever::Create(p.cantilever);
  if (!cant.ok()) return cant.status();
  std::unique_ptr<PhysicalPlant> pl(new PhysicalPlant(p, topo, std::move(*law), std::move(*cant)));
  AFM_RETURN_IF_ERROR(pl->Build());
  pl->Reset(0);
  return pl;
}

Status PhysicalPlant::SetVoltageNonlinearity(int electrode, std::unique_ptr<VoltageNonlinearity> nl) {
  if (electrode < 0 || electrode >= 5) return Status::Error("electrode out of range [0, 4]");
  nl_[electrode] = std::move(nl);
  AFM_RETURN_IF_ERROR(Build());
  Reset(0);
  return Status::Ok();
}

Status PhysicalPlant::Build() {
  split_ = false;
  for (const auto& n : nl_) split_ = split_ || (n != nullptr);
  const signal::StateSpace amp3 = signal::BlockDiag(
      {HvAmpStateSpace(p_.amp_xy), HvAmpStateSpace(p_.amp_xy), HvAmpStateSpace(p_.amp_z)});
  // 3 amplifier outputs -> 5 electrode volts (antisymmetric split).
  const signal::StateSpace amp5 =
      signal::Series(amp3, signal::Gain(ScannerInputMap(ScannerInputSet::kAxes)));
  auto creep5 = CreepBlock(p_.creep);
  if (!creep5.ok()) return creep5.status();
  ScannerStateSpaceOptions so;
  so.inputs = ScannerInputSet::kElectrodes;
  so.volts_per_input = 1.0;
  auto scan = p_.scanner.ToStateSpace(so);
  if (!scan.ok()) return scan.status();
  const signal::StateSpace creep_scan = signal::Series(*creep5, *scan);
  if (!split_) {
    mech_.Configure(signal::ZohDiscretize(signal::Series(amp5, creep_scan), dt_));
  } else {
    amp_.Configure(signal::ZohDiscretize(amp5, dt_));
    scan_foh_ = signal::FohDiscretize(creep_scan, dt_);
    scan_x_ = Eigen::VectorXd::Zero(scan_foh_.states());
    scan_xn_ = scan_x_;
  }
  // Static z per control volt (m/V): amplifier gain x scanner z per Vz electrode volt.
  const ScannerGainMatrix sg = p_.scanner.StaticGain();
  k_zp_ = p_.amp_z.gain * sg(kOutZ, kVz);

  // Cantilever subsystem. The contact damper acts through the contact force (on the indentation
  // rate), so both models share the cantilever's own state space; the slots stay separate so a
  // contact-dependent linear model (e.g. a contact spring) can be added without new plumbing.
  const signal::StateSpace cs = cant_.StateSpace();
  const signal::StateSpace& csc = cs;
  nc_ = cs.states();
  Acm_[0] = cs.A;
  Bcm_[0] = cs.B;
  Acm_[1] = csc.A;
  Bcm_[1] = csc.B;
  cw_ = cs.C.row(cantilever_io::kDeflection);
  dw_ub_ = cs.D(cantilever_io::kDeflection, cantilever_io::kBaseDisplacement);
  dw_tb_ = cs.D(cantilever_io::kDeflection, cantilever_io::kBaseRotation);
  cs_ = cs.C.row(cantilever_io::kSlope);
  ds_ub_ = cs.D(cantilever_io::kSlope, cantilever_io::kBaseDisplacement);
  ds_tb_ = cs.D(cantilever_io::kSlope, cantilever_io::kBaseRotation);
  ct_ = cs.C.row(cantilever_io::kTwist);
  dt_ub_ = cs.D(cantilever_io::kTwist, cantilever_io::kBaseDisplacement);
  dt_tb_ = cs.D(cantilever_io::kTwist, cantilever_io::kBaseRotation);
  if (cs.D(cantilever_io::kDeflection, cantilever_io::kForce) != 0.0)
    return Status::Error("physical plant: cantilever deflection has force feedthrough");
  xp_m_ = p_.cantilever.probe_position * p_.cantilever.length_m;
  // Static slope per deflection of the modal model for a probe force (what the PSD sees).
  const Eigen::VectorXd xs = -Acm_[0].partialPivLu().solve(Bcm_[0].col(cantilever_io::kForce));
  const double defl = cw_.dot(xs), slope = cs_.dot(xs);
  compliance_ = defl;
  state_per_newton_ = xs;
  cant_foh_ = signal::FohDiscretize(cs, dt_);
  u0_ = Eigen::VectorXd::Zero(cs.inputs());
  u1_ = u0_;
  psd_per_m_ = p_.psd_V_per_rad * slope / defl;

  for (int m = 0; m < 2; ++m) {
    subs_[m][0] = BuildSubstep(m, p_.substeps_contact);
  }
  X_ = Eigen::VectorXd::Zero(nc_);
  Y1_ = X_;
  K1_ = X_;
  rhs_ = X_;
  tmp_ = X_;
  Xsave_ = X_;
  bconst_ = X_;
  uo_ = Eigen::VectorXd::Zero(Bcm_[0].cols());
  ident_ = Eigen::MatrixXd::Identity(nc_, nc_);
  work_ = ident_;
  lu_ = Eigen::PartialPivLU<Eigen::MatrixXd>(nc_);
  lu_.compute(work_);
  custom_ = subs_[0][0];
  if (p_.detector_noise_rms_m > 0) {
    BandLimitedNoiseParams np;
    np.rms = p_.detector_noise_rms_m * psd_per_m_;
    np.bandwidth_hz = p_.detector_noise_bandwidth_hz;
    np.sample_rate_hz = p_.sample_rate_hz;
    AFM_RETURN_IF_ERROR(det_noise_.Configure(np));
  }
  thermal_sigma_.clear();
  if (p_.thermal_noise) {
    ThermalNoiseBank bank;
    AFM_RETURN_IF_ERROR(bank.Configure(cant_, p_.temperature_k, dt_));
    thermal_sigma_ = bank.sigmas();
  }
  thermal_f_ = Eigen::VectorXd::Zero(cant_.modes());
  return Status::Ok();
}

PhysicalPlant::Sub PhysicalPlant::BuildSubstep(int model, int n) const {
  Sub s;
  s.h = dt_ / n;
  const Eigen::MatrixXd M = Eigen::MatrixXd::Identity(nc_, nc_) - s.h * kGamma * Acm_[model];
  s.Minv = M.inverse();
  s.MinvBf = s.Minv * Bcm_[model].col(cantilever_io::kForce);
  s.c = s.h * kGamma * cw_.dot(s.MinvBf);
  return s;
}

void PhysicalPlant::Reset(uint64_t seed) {
  mech_.Reset();
  amp_.Reset();
  if (scan_x_.size()) scan_x_.setZero();
  for (auto& n : nl_)
    if (n) n->Reset(0.0);
  for (double& v : vel_) v = 0;
  for (double& v : vel_prev_) v = 0;
  for (double& v : holder_) v = 0;
  X_.setZero();
  // Static equilibrium at rest (Vz = 0): delta + C F(delta) = h(0, 0) - gap0, C the modal model's
  // static compliance at the probe.
  const double h0 = topo_ ? topo_->Height(0, 0) : 0.0;
  const double delta0 = EquilibriumIndentation(law_, compliance_, h0 - p_.gap0_m, &cstate_.in_contact);
  last_force_ = law_.EvaluateBranch(delta0, cstate_.in_contact);
  diag_ = {};
  diag_.indentation_m = delta0;
  prev_delta_ = delta0;
  t_ = 0;
  rng_noise_ = Rng(seed, "physical.detector");
  rng_thermal_ = Rng(seed, "physical.thermal");
  rng_amp_ = Rng(seed, "physical.amplifier");
  det_noise_.Reset();
  have_prev_xy_ = false;
  // Start at static equilibrium under the initial force (out of contact: the vdW pull).
  X_ = state_per_newton_ * last_force_.force_n;
}

// One SDIRK2 substep of length h from time t0 (seconds since the sample start, fraction of the
// sample frac0 -> frac1). Base motion and topography are linear in the sample fraction:
// u_b = ub0 + f dub, th_b = tb0 + f dtb, g = h_topo - gap0 = g0 + f dg.
void PhysicalPlant::CantileverStep(double h, double ub0, double dub, double tb0, double dtb,
                                   double g0, double dg, double frac0, double frac1) noexcept {
  // Select precomputed matrices or build for this h (event splits): M = I - h gamma Ac.
  const int model = cstate_.in_contact ? 1 : 0;
  const Eigen::MatrixXd& Ac = Acm_[model];
  const Eigen::MatrixXd& Bc = Bcm_[model];
  const Sub* s = nullptr;
  if (std::fabs(h - subs_[model][0].h) < 1e-12 * dt_) s = &subs_[model][0];
  if (s == nullptr) {
    // Event splits only: factorise I - h gamma Ac into preallocated storage (n = 2 x modes).
    custom_.h = h;
    work_ = ident_ - (h * kGamma) * Ac;
    lu_.compute(work_);
    custom_.Minv = lu_.solve(ident_);
    custom_.MinvBf.noalias() = custom_.Minv * Bc.col(cantilever_io::kForce);
    custom_.c = h * kGamma * cw_.dot(custom_.MinvBf);
    s = &custom_;
  }
  const bool in = cstate_.in_contact;
  // Rate of the kinematic part of the indentation over the sample (linear interpolation).
  const double qdot = (dg - dub * (1.0 + dw_ub_) - dtb * (xp_m_ + dw_tb_)) / dt_;
  auto solve_stage = [&](double frac, const Eigen::VectorXd& base) -> double {
    // base = X_n (+ h a21 K1); Y = Minv (base + h gamma Bo uo) + h gamma Minv Bf F.
    const double ub = ub0 + frac * dub, tb = tb0 + frac * dtb;
    // rhs = base + h gamma (Bc uo), Bc uo = bconst_ + ub Bc(:, u_b) + tb Bc(:, th_b); then
    // tmp = Minv rhs. Plain loops: the cantilever block is tiny (2 states per mode) and a
    // general matrix-vector kernel costs more in set-up than in arithmetic here.
    const int n = nc_;
    const double hg = h * kGamma;
    const double* bub = Bc.data() + static_cast<Eigen::Index>(cantilever_io::kBaseDisplacement) * n;
    const double* btb = Bc.data() + static_cast<Eigen::Index>(cantilever_io::kBaseRotation) * n;
    const double* bc = bconst_.data();
    const double* bs = base.data();
    double* r = rhs_.data();
    for (int i = 0; i < n; ++i) r[i] = bs[i] + hg * (bc[i] + ub * bub[i] + tb * btb[i]);
    const double* mi = s->Minv.data();
    double* t = tmp_.data();
    for (int i = 0; i < n; ++i) t[i] = 0.0;
    for (int j = 0; j < n; ++j) {
      const double rj = r[j];
      const double* col = mi + static_cast<Eigen::Index>(j) * n;
      for (int i = 0; i < n; ++i) t[i] += col[i] * rj;
    }
    const double q = g0 + frac * dg - ub * (1.0 + dw_ub_) - tb * (xp_m_ + dw_tb_);
    double cwt = 0.0;
    for (int i = 0; i < n; ++i) cwt += cw_(i) * t[i];
    const double dfree = q - cwt;
    // Total force F_t = F(d) + c_d d' (contact damper, in contact only). With Y = Y0 + h gamma
    // Minv Bf F_t: d = dfree - c F_t and d' = d'free - (c / (h gamma)) F_t, where
    // d'free = q' - cw (Y0 - base) / (h gamma). Eliminating F_t leaves one scalar equation
    //   phi(d) = d - dfree + ce (F(d) + c_d d'free) = 0,  ce = c / (1 + c_d c / (h gamma)).
    const double c = s->c;
    const double cd = in ? p_.contact_damping_n_s_per_m : 0.0;
    double ddfree = 0.0;
    if (cd > 0) ddfree = qdot - (cwt - cw_.dot(base)) / (h * kGamma);
    const double ce = c / (1.0 + cd * c / (h * kGamma));
    const double extra = cd * ddfree;
    double d = dfree - ce * (last_force_.force_n + extra);
    ContactForce f = law_.EvaluateBranch(d, in);
    double lo = -1e300, hi = 1e300;
    for (int it = 0; it < 60; ++it) {
      const double phi = d - dfree + ce * (f.force_n + extra);
      if (phi > 0) hi = std::min(hi, d);
      else lo = std::max(lo, d);
      if (std::fabs(phi) <= 1e-15 + 1e-13 * std::fabs(d)) break;
      const double dphi = 1.0 + ce * f.dforce_ddelta_n_per_m;
      double dn = d - phi / dphi;
      if (!(dphi > 0) || !(dn > lo && dn < hi)) {
        if (lo > -1e299 && hi < 1e299) dn = 0.5 * (lo + hi);
        else dn = phi > 0 ? d - std::max(std::fabs(phi), 1e-12) : d + std::max(std::fabs(phi), 1e-12);
      }
      d = dn;
      f = law_.EvaluateBranch(d, in);
    }
    const double ft = (dfree - d) / c;  // total force, consistent with d exactly
    last_force_ = f;
    tmp_ += (h * kGamma * ft) * s->MinvBf;
    return d;
  };
  // Stage 1 at t0 + gamma h.
  const double fr1 = frac0 + kGamma * (frac1 - frac0);
  solve_stage(fr1, X_);
  Y1_ = tmp_;
  K1_ = (Y1_ - X_) / (h * kGamma);
  // Stage 2 at t0 + h (stiffly accurate: X_{n+1} = Y2).
  Y1_ = X_ + (h * (1.0 - kGamma)) * K1_;  // stage-2 base: X_n + h (1 - gamma) K1
  solve_stage(frac1, Y1_);
  X_ = tmp_;
}

void PhysicalPlant::Step(const PlantInput& in, PlantOutput* out) noexcept {
  // DAC.
  double u[3] = {in.vx_V, in.vy_V, in.vz_V};
  for (double& v : u) {
    if (!std::isfinite(v)) v = 0.0;
    if (p_.quantize) v = dac_.Convert(v);
    else v = std::clamp(v, -p_.dac.full_scale_v, p_.dac.full_scale_v);
  }
  // Linear electro-mechanical block: holder outputs at the sample start (holder_) and end (y).
  double y[5];
  if (!split_) {
    mech_.Advance(u, y);
  } else {
    double ve[5];
    amp_.Advance(u, ve);
    for (int j = 0; j < 5; ++j) {
      const double lim = j == kVz ? p_.amp_z.output_limit_v : p_.amp_xy.output_limit_v;
      ve[j] = std::clamp(ve[j], -lim, lim);
      vel_[j] = nl_[j] ? nl_[j]->Step(ve[j]) : ve[j];
    }
    scan_xn_.noalias() = scan_foh_.Ad * scan_x_;
    for (int j = 0; j < 5; ++j) {
      scan_xn_.noalias() += scan_foh_.B0.col(j) * vel_prev_[j];
      scan_xn_.noalias() += scan_foh_.B1.col(j) * vel_[j];
    }
    scan_x_.swap(scan_xn_);
    for (int o = 0; o < 5; ++o) y[o] = scan_foh_.C.row(o).dot(scan_x_);
    for (int j = 0; j < 5; ++j) vel_prev_[j] = vel_[j];
  }
  // Base motion at the sample start and end (cantilever frame).
  const double ub0 = -holder_[kOutZ], ub1 = -y[kOutZ];
  const double tb0 = holder_[kOutThetaY], tb1 = y[kOutThetaY];
  const double h0 = topo_ ? topo_->Height(holder_[kOutX], holder_[kOutY]) : 0.0;
  const double h1 = topo_ ? topo_->Height(y[kOutX], y[kOutY]) : 0.0;
  const double g0 = h0 - p_.gap0_m, g1 = h1 - p_.gap0_m;
  // Friction moments and thermal forces, held over the sample.
  const double vx = (y[kOutX] - holder_[kOutX]) / dt_, vy = (y[kOutY] - holder_[kOutY]) / dt_;
  const double ff = cstate_.in_contact ? last_force_.friction_n : 0.0;
  const double v0 = p_.friction_velocity_m_s;
  const FrictionMoments fm = cant_.MomentsFromFriction(-ff * std::tanh(vx / v0), -ff * std::tanh(vy / v0));
  uo_(cantilever_io::kBendingMoment) = fm.bending_n_m;
  uo_(cantilever_io::kTwistingMoment) = fm.twisting_n_m;
  for (int i = 0; i < cant_.modes(); ++i) {
    const double f = thermal_sigma_.empty() ? 0.0 : thermal_sigma_[i] * rng_thermal_.Normal();
    uo_(cantilever_io::kModalForce0 + i) = f;
  }
  // Held inputs' contribution Bc uo (force and base motion excluded: they vary within the sample).
  uo_(cantilever_io::kForce) = 0.0;
  uo_(cantilever_io::kBaseDisplacement) = 0.0;
  uo_(cantilever_io::kBaseRotation) = 0.0;
  bconst_.noalias() = Bcm_[cstate_.in_contact ? 1 : 0] * uo_;
  // Far from the surface (out of contact, and the indentation at least `margin` below the onset
  // over this sample): the force is weak and smooth, so the cantilever is advanced exactly (FOH in
  // the base motion, the force held at its start value). Otherwise: substeps.
  const double dub = ub1 - ub0, dtb = tb1 - tb0, dg = g1 - g0;
  const double d_start = diag_.indentation_m;
  const double q_end = g1 - ub1 * (1.0 + dw_ub_) - tb1 * (xp_m_ + dw_tb_) - cw_.dot(X_);
  const double rate = std::fabs(d_start - prev_delta_);
  const double margin = 2e-9 + 4.0 * rate;
  prev_delta_ = d_start;
  const bool far = !cstate_.in_contact && q_end < law_.onset_delta_m() - margin &&
                   d_start < law_.onset_delta_m() - margin;
  if (far) {
    const ContactForce f = law_.EvaluateBranch(d_start, false);
    u0_ = uo_;
    u0_(cantilever_io::kForce) = f.force_n;
    u1_ = u0_;
    u0_(cantilever_io::kBaseDisplacement) = ub0;
    u0_(cantilever_io::kBaseRotation) = tb0;
    u1_(cantilever_io::kBaseDisplacement) = ub1;
    u1_(cantilever_io::kBaseRotation) = tb1;
    tmp_.noalias() = cant_foh_.Ad * X_;
    tmp_.noalias() += cant_foh_.B0 * u0_;
    tmp_.noalias() += cant_foh_.B1 * u1_;
    X_.swap(tmp_);
  }
  const Sub& sub = subs_[cstate_.in_contact ? 1 : 0][0];
  const int n = far ? 0 : static_cast<int>(std::lround(dt_ / sub.h));
  auto delta_now = [&](double frac) {
    const double ub = ub0 + frac * dub, tb = tb0 + frac * dtb;
    return g0 + frac * dg - ub * (1.0 + dw_ub_) - tb * (xp_m_ + dw_tb_) - cw_.dot(X_);
  };
  double delta = far ? delta_now(1.0) : delta_now(0.0);
  for (int i = 0; i < n; ++i) {
    const double f0 = static_cast<double>(i) / n, f1 = static_cast<double>(i + 1) / n;
    Xsave_ = X_;  // state at the substep start, in case an event splits the substep
    const ContactForce f_start = last_force_;
    const double d0 = delta;
    CantileverStep(sub.h, ub0, dub, tb0, dtb, g0, dg, f0, f1);
    double d1 = delta_now(f1);
    const bool next = law_.NextInContact(cstate_.in_contact, d1);
    if (next != cstate_.in_contact) {
      // Event inside this substep: locate the threshold crossing (delta linear over the
      // substep), redo the first part on the old branch, continue on the new one.
      const double thr = cstate_.in_contact ? law_.loss_delta_m() : law_.onset_delta_m();
      double r = (d1 != d0) ? (thr - d0) / (d1 - d0) : 1.0;
      r = std::clamp(r, 0.0, 1.0);
      const double fe = f0 + r * (f1 - f0);
      X_ = Xsave_;
      last_force_ = f_start;
      if (r > 1e-9) CantileverStep(r * sub.h, ub0, dub, tb0, dtb, g0, dg, f0, fe);
      cstate_.in_contact = next;
      ++diag_.events;
      diag_.last_event_time_s = t_ + fe * dt_;
      diag_.last_event_onset = next;
      last_force_ = law_.EvaluateBranch(delta_now(fe), next);
      if (r < 1.0 - 1e-9) CantileverStep((1.0 - r) * sub.h, ub0, dub, tb0, dtb, g0, dg, fe, f1);
      d1 = delta_now(f1);
    }
    delta = d1;
  }
  for (int o = 0; o < 5; ++o) holder_[o] = y[o];
  t_ += dt_;
  // Sensors at the end of the sample.
  const ContactForce fnow = law_.EvaluateBranch(delta, cstate_.in_contact);
  last_force_ = fnow;
  const double w = cw_.dot(X_) + dw_ub_ * ub1 + dw_tb_ * tb1;
  const double slope = cs_.dot(X_) + ds_ub_ * ub1 + ds_tb_ * tb1;
  const double twist = ct_.dot(X_) + dt_ub_ * ub1 + dt_tb_ * tb1;
  double psd = p_.psd_V_per_rad * (slope + tb1 + p_.cantilever.twist_coupling * twist);
  if (p_.detector_noise_rms_m > 0) psd += det_noise_.Step(rng_noise_);
  double lat = p_.lateral_psd_V_per_rad * twist;
  if (p_.quantize) {
    psd = adc_.Convert(psd);
    lat = adc_.Convert(lat);
  }
  out->psd_V = psd;
  out->lateral_psd_V = lat;
  out->x_m = y[kOutX];
  out->y_m = y[kOutY];
  out->z_m = y[kOutZ];
  out->deflection_m = w;
  out->force_N = fnow.force_n;
  out->height_m = h1;
  out->in_contact = cstate_.in_contact;
  diag_.friction_n = fnow.friction_n;
  diag_.contact_radius_m = fnow.contact_radius_m;
  diag_.indentation_m = delta;
}

}  // namespace afm::physics
