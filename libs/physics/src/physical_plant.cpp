#include "afm/physics/physical_plant.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/units.hpp"
#include "afm/physics/noise.hpp"

namespace afm::physics {

namespace {

constexpr double kGamma = 1.0 - 0.70710678118654752440;  // SDIRK2 (Alexander), L-stable

Result<signal::StateSpace> CreepBlock(const LtiCreepParams& c) {
  if (!c.enabled()) {
    signal::StateSpace id;
    id.A = Eigen::MatrixXd::Zero(0, 0);
    id.B = Eigen::MatrixXd::Zero(0, 5);
    id.C = Eigen::MatrixXd::Zero(5, 0);
    id.D = Eigen::MatrixXd::Identity(5, 5);
    return id;
  }
  auto one = c.ToModalTf().ToStateSpace();
  if (!one.ok()) return one.status();
  return signal::BlockDiag({*one, *one, *one, *one, *one});
}

}  // namespace

void EffectChainNonlinearity::Reset(double v0) {
  for (auto& e : chain_) {
    e->Reset();
    if (v0 != 0.0) e->SetSteadyState(v0);
    v0 = e->Step({v0, false});
  }
}

double EffectChainNonlinearity::Step(double v) noexcept {
  for (auto& e : chain_) v = e->Step({v, false});
  return v;
}

PhysicalPlantParams::PhysicalPlantParams() {
  cantilever.modes = 1;  // the 6.9.2 simulation plant's "single mode for the cantilever"
}

Status PhysicalPlantParams::Validate() const {
  auto bad = [](const std::string& f, const std::string& r) {
    return Status::InvalidArgument("physical plant: " + f + " out of range " + r);
  };
  if (!(sample_rate_hz >= 1e3 && sample_rate_hz <= 10e6)) return bad("sample_rate_hz", "[1e3, 1e7] Hz");
  AFM_RETURN_IF_ERROR(amp_xy.Validate());
  AFM_RETURN_IF_ERROR(amp_z.Validate());
  AFM_RETURN_IF_ERROR(dac.Validate());
  AFM_RETURN_IF_ERROR(adc.Validate());
  AFM_RETURN_IF_ERROR(scanner.Validate());
  AFM_RETURN_IF_ERROR(cantilever.Validate());
  AFM_RETURN_IF_ERROR(contact.Validate());
  if (Status s = creep.Validate(); !s.ok()) return s.WithPrefix("physical plant");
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
  ReadCreepSection(r, &p.creep);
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
  p.voltage_effects = ReadEffectSections(r, EffectSite::kVoltage);
  p.sensor_effects = ReadEffectSections(r, EffectSite::kSensor);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

double EquilibriumIndentation(const ContactLaw& law, double compliance_m_per_n, double q0, bool* in_contact) {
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

PhysicalPlant::PhysicalPlant(const PhysicalPlantParams& p, const Topography* topo, ContactLaw law, Cantilever c)
    : p_(p),
      topo_(topo),
      law_(std::move(law)),
      cant_(std::move(c)),
      dt_(1.0 / p.sample_rate_hz),
      dac_(p.dac.bits, p.dac.full_scale_V),
      adc_(p.adc.bits, p.adc.full_scale_V) {}

Result<std::unique_ptr<PhysicalPlant>> PhysicalPlant::Create(const PhysicalPlantParams& p, const Topography* topo) {
  AFM_RETURN_IF_ERROR(p.Validate());
  auto law = ContactLaw::Create(p.contact);
  if (!law.ok()) return law.status();
  auto cant = Cantilever::Create(p.cantilever);
  if (!cant.ok()) return cant.status();
  std::unique_ptr<PhysicalPlant> pl(new PhysicalPlant(p, topo, std::move(*law), std::move(*cant)));
  const double dt = 1.0 / p.sample_rate_hz;
  if (!p.voltage_effects.empty()) {
    auto ve = CreateEffects(p.voltage_effects, dt);
    if (!ve.ok()) return ve.status();
    pl->nl_[kVz] = std::make_unique<EffectChainNonlinearity>(std::move(*ve));
  }
  auto se = CreateEffects(p.sensor_effects, dt);
  if (!se.ok()) return se.status();
  pl->sensor_ = std::move(*se);
  AFM_RETURN_IF_ERROR(pl->Build());
  pl->Reset(0);
  return pl;
}

Status PhysicalPlant::Build() {
  split_ = false;
  for (const auto& n : nl_) split_ = split_ || (n != nullptr);
  const signal::StateSpace amp3 = signal::BlockDiag({HvAmpStateSpace(p_.amp_xy), HvAmpStateSpace(p_.amp_xy), HvAmpStateSpace(p_.amp_z)});
  // 3 amplifier outputs -> 5 electrode volts (antisymmetric split).
  const signal::StateSpace amp5 = signal::Series(amp3, signal::Gain(ScannerInputMap(ScannerInputSet::kAxes)));
  auto creep5 = CreepBlock(p_.creep);
  if (!creep5.ok()) return creep5.status();
  ScannerStateSpaceOptions so;
  so.inputs = ScannerInputSet::kElectrodes;
  so.volts_per_input = 1.0;
  auto scan = p_.scanner.ToStateSpace(so);
  if (!scan.ok()) return scan.status();
  const signal::StateSpace creep_scan = signal::Series(*creep5, *scan);
  mech_sparse_ = false;
  mech_xu_.clear();
  mech_xn_.clear();
  if (!split_) {
    const signal::DiscreteStateSpace dm = signal::ZohDiscretize(signal::Series(amp5, creep_scan), dt_);
    mech_.Configure(dm);
    const int ns = dm.states(), ni = static_cast<int>(dm.B0.cols());
    mech_sparse_ = dm.delay_samples == 0 && !dm.fractional && ni == 3 && dm.C.rows() == 5;
    if (mech_sparse_) {
      Eigen::MatrixXd upd(ns, ns + ni), outm(dm.C.rows(), ns + ni);
      upd << dm.Ad, dm.B0;
      outm << dm.C, dm.D;
      mech_upd_.Set(upd);
      mech_out_.Set(outm);
      mech_xu_.assign(static_cast<size_t>(ns + ni), 0.0);
      mech_xn_.assign(static_cast<size_t>(ns), 0.0);
    }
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
    return Status::Internal("physical plant: cantilever deflection has force feedthrough");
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
  s.hg = s.h * kGamma;
  s.model = model;
  const Eigen::MatrixXd M = Eigen::MatrixXd::Identity(nc_, nc_) - s.h * kGamma * Acm_[model];
  s.Minv = M.inverse();
  s.MinvBf = s.Minv * Bcm_[model].col(cantilever_io::kForce);
  s.c = s.h * kGamma * cw_.dot(s.MinvBf);
  const double cd = model == 1 ? p_.contact_damping_n_s_per_m : 0.0;
  s.ce = s.c / (1.0 + cd * s.c / (s.h * kGamma));
  return s;
}

void PhysicalPlant::SparseBlocks::Set(const Eigen::MatrixXd& m) {
  constexpr int kWideLen = 6;  // a column with a longer nonzero row range goes to the dense block
  rows = static_cast<int>(m.rows());
  wide_cols.clear();
  int w0 = rows, w1 = -1;
  std::vector<bool> is_wide(static_cast<size_t>(m.cols()), false);
  for (int j = 0; j < m.cols(); ++j) {
    int r0 = -1, r1 = -1;
    for (int i = 0; i < m.rows(); ++i) {
      if (m(i, j) != 0.0) {
        if (r0 < 0) r0 = i;
        r1 = i;
      }
    }
    if (r0 >= 0 && r1 - r0 + 1 >= kWideLen) {
      is_wide[static_cast<size_t>(j)] = true;
      wide_cols.push_back(j);
      w0 = std::min(w0, r0);
      w1 = std::max(w1, r1);
    }
  }
  const int nw = static_cast<int>(wide_cols.size());
  wide_row0 = nw > 0 ? w0 : 0;
  wide_rows = nw > 0 ? w1 - w0 + 1 : 0;
  chunks = (wide_rows + kChunk - 1) / kChunk;
  wide.assign(static_cast<size_t>(chunks) * nw * kChunk, 0.0);
  for (int c = 0; c < chunks; ++c)
    for (int k = 0; k < nw; ++k)
      for (int i = 0; i < kChunk; ++i) {
        const int r = wide_row0 + c * kChunk + i;
        if (r < wide_row0 + wide_rows) wide[(static_cast<size_t>(c) * nw + k) * kChunk + i] = m(r, wide_cols[k]);
      }
  wide_out.assign(static_cast<size_t>(std::max(rows, wide_row0 + chunks * kChunk)), 0.0);
  wide_in.assign(static_cast<size_t>(nw), 0.0);
  row_start.assign(1, 0);
  col.clear();
  val.clear();
  for (int i = 0; i < m.rows(); ++i) {
    for (int j = 0; j < m.cols(); ++j) {
      if (!is_wide[static_cast<size_t>(j)] && m(i, j) != 0.0) {
        col.push_back(j);
        val.push_back(m(i, j));
      }
    }
    row_start.push_back(static_cast<int>(col.size()));
  }
}

void PhysicalPlant::SparseBlocks::Apply(const double* __restrict v, double* __restrict out) noexcept {
  using Chunk = Eigen::Matrix<double, kChunk, 1>;
  const int nw = static_cast<int>(wide_cols.size());
  double* __restrict res = wide_out.data();  // rows + kChunk values
  for (int i = 0; i < rows; ++i) res[i] = 0.0;
  if (nw > 0) {
    double* __restrict win = wide_in.data();
    for (int k = 0; k < nw; ++k) win[k] = v[wide_cols[k]];
    const double* w = wide.data();
    for (int c = 0; c < chunks; ++c) {
      Chunk acc = Chunk::Zero();
      for (int k = 0; k < nw; ++k, w += kChunk) acc.noalias() += win[k] * Chunk::Map(w);
      // Rows past the wide range get exact zeros here (zero padding), before the sparse part.
      Chunk::Map(res + wide_row0 + c * kChunk) = acc;
    }
  }
  const int* __restrict rs = row_start.data();
  const int* __restrict cj = col.data();
  const double* __restrict vv = val.data();
  for (int i = 0; i < rows; ++i) {
    double acc = res[i];
    const int e = rs[i + 1];
    for (int k = rs[i]; k < e; ++k) acc += vv[k] * v[cj[k]];
    out[i] = acc;
  }
}

void PhysicalPlant::Reset(uint64_t seed) {
  mech_.Reset();
  std::fill(mech_xu_.begin(), mech_xu_.end(), 0.0);
  amp_.Reset();
  if (scan_x_.size()) scan_x_.setZero();
  for (auto& n : nl_)
    if (n) n->Reset(0.0);
  for (auto& e : sensor_) e->Reset();
  for (double& v : vel_) v = 0;
  for (double& v : vel_prev_) v = 0;
  for (double& v : holder_) v = 0;
  X_.setZero();
  // Static equilibrium at rest (Vz = 0): delta + C F(delta) = h(0, 0) - gap0, C the modal model's
  // static compliance at the probe.
  const double h0 = topo_ ? topo_->Height(0, 0) : 0.0;
  const double delta0 = EquilibriumIndentation(law_, compliance_, h0 - p_.gap0_m, &cstate_.in_contact);
  last_force_ = law_.EvaluateBranch(delta0, cstate_.in_contact);
  last_delta_ = delta0;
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

inline const PhysicalPlant::Sub& PhysicalPlant::SubFor(double h) noexcept {
  const Sub& s = subs_[cstate_.in_contact ? 1 : 0][0];
  return std::fabs(h - s.h) < 1e-12 * dt_ ? s : CustomSub(h);
}

// Event splits only: I - h gamma Ac of the current model factorised into preallocated storage.
const PhysicalPlant::Sub& PhysicalPlant::CustomSub(double h) noexcept {
  const int model = cstate_.in_contact ? 1 : 0;
  const Eigen::MatrixXd& Ac = Acm_[model];
  const Eigen::MatrixXd& Bc = Bcm_[model];
  custom_.h = h;
  custom_.hg = h * kGamma;
  custom_.model = model;
  work_ = ident_ - (h * kGamma) * Ac;
  lu_.compute(work_);
  custom_.Minv = lu_.solve(ident_);
  custom_.MinvBf.noalias() = custom_.Minv * Bc.col(cantilever_io::kForce);
  custom_.c = h * kGamma * cw_.dot(custom_.MinvBf);
  const double cd = model == 1 ? p_.contact_damping_n_s_per_m : 0.0;
  custom_.ce = custom_.c / (1.0 + cd * custom_.c / (h * kGamma));
  return custom_;
}

// Stage equation phi(d) = d - dfree + ce (F(d) + extra) = 0 on the frozen branch `in`, solved to
// |phi| <= 1e-15 m + 1e-13 |d| by Newton safeguarded with the sign bracket, then polished by one
// Newton correction from the accepted iterate (no new evaluation). Near pull-off 1 + ce F' is
// small and a root accepted anywhere inside the tolerance moved the force-curve PSD error by
// several 0.01 % depending on the starting point; the polished root does not. Starting point: the
// Newton step of this equation from the last evaluated point (last_delta_, last_force_), i.e.
// the force linearised there (one evaluation usually meets the tolerance); if that model is
// unusable (other branch, 1 + ce F' not clearly positive) the force held at its last value.
// Leaves last_force_ = F at the last evaluated point last_delta_ (within the tolerance of d).
__attribute__((always_inline)) inline double PhysicalPlant::SolveStage(double dfree, double ce, double extra, bool in) noexcept {
  double d = dfree - ce * (last_force_.force_n + extra);
  if (last_force_.in_contact == in) {
    const double kl = last_force_.dforce_ddelta_n_per_m;
    const double den = 1.0 + ce * kl;
    if (den > 0.5) d = (d + ce * kl * last_delta_) / den;
  }
  ContactForce f = law_.EvaluateBranch(d, in);
  double de = d;  // where f was evaluated
  double lo = -1e300, hi = 1e300;
  for (int it = 0; it < 60; ++it) {
    const double phi = d - dfree + ce * (f.force_n + extra);
    if (phi > 0)
      hi = std::min(hi, d);
    else
      lo = std::max(lo, d);
    const double dphi = 1.0 + ce * f.dforce_ddelta_n_per_m;
    if (std::fabs(phi) <= 1e-15 + 1e-13 * std::fabs(d)) {
      // Converged: one more Newton correction without a new evaluation (its error is quadratic
      // in phi), so the accepted root does not depend on where the iteration started.
      if (dphi > 0) {
        const double dp = d - phi / dphi;
        if (dp > lo && dp < hi) d = dp;
      }
      break;
    }
    double dn = d - phi / dphi;
    if (!(dphi > 0) || !(dn > lo && dn < hi)) {
      if (lo > -1e299 && hi < 1e299)
        dn = 0.5 * (lo + hi);
      else
        dn = phi > 0 ? d - std::max(std::fabs(phi), 1e-12) : d + std::max(std::fabs(phi), 1e-12);
    }
    d = dn;
    f = law_.EvaluateBranch(d, in);
    de = d;
  }
  last_force_ = f;
  last_delta_ = de;
  return d;
}

// One SDIRK2 substep of length s.h (fraction of the sample frac0 -> frac1) on the cantilever
// state x, in place. Base motion and topography are linear in the sample fraction (Kin).
// Each stage: Y = Minv (base + h gamma Bc uo) + h gamma Minv Bf F_t, base = X_n (stage 1) or
// X_n + h (1 - gamma) K1 (stage 2); the scalar F_t from the stage equation (SolveStage).
template <int N>
void PhysicalPlant::CantileverStep(const Sub& s, const Kin& k, double frac0, double frac1, double* x) noexcept {
  constexpr int M = N > 0 ? N : 1;
  const int n = N > 0 ? N : nc_;
  double tl[M], y1l[M], rl[M];
  double* t = N > 0 ? tl : tmp_.data();
  double* y1 = N > 0 ? y1l : Y1_.data();
  double* r = N > 0 ? rl : rhs_.data();
  const bool in = cstate_.in_contact;
  const Eigen::MatrixXd& Bc = Bcm_[s.model];
  const double hg = s.hg;
  const double* bub = Bc.data() + static_cast<Eigen::Index>(cantilever_io::kBaseDisplacement) * n;
  const double* btb = Bc.data() + static_cast<Eigen::Index>(cantilever_io::kBaseRotation) * n;
  const double* bc = bconst_.data();
  const double* mi = s.Minv.data();
  const double* mbf = s.MinvBf.data();
  const double* cw = cw_.data();
  const double cd = in ? p_.contact_damping_n_s_per_m : 0.0;
  auto stage = [&](double frac, const double* base) __attribute__((always_inline)) {
    const double ub = k.ub0 + frac * k.dub, tb = k.tb0 + frac * k.dtb;
    // rhs = base + h gamma (Bc uo), Bc uo = bconst_ + ub Bc(:, u_b) + tb Bc(:, th_b); t = Minv rhs.
    for (int i = 0; i < n; ++i) r[i] = base[i] + hg * (bc[i] + ub * bub[i] + tb * btb[i]);
    for (int i = 0; i < n; ++i) t[i] = 0.0;
    for (int j = 0; j < n; ++j) {
      const double rj = r[j];
      const double* col = mi + static_cast<Eigen::Index>(j) * n;
      for (int i = 0; i < n; ++i) t[i] += col[i] * rj;
    }
    const double q = k.g0 + frac * k.dg - ub * (1.0 + dw_ub_) - tb * (xp_m_ + dw_tb_);
    double cwt = 0.0;
    for (int i = 0; i < n; ++i) cwt += cw[i] * t[i];
    const double dfree = q - cwt;
    // Total force F_t = F(d) + c_d d' (contact damper, in contact only). With Y = Y0 + h gamma
    // Minv Bf F_t: d = dfree - c F_t and d' = d'free - (c / (h gamma)) F_t, where
    // d'free = q' - cw (Y0 - base) / (h gamma). Eliminating F_t leaves one scalar equation
    //   phi(d) = d - dfree + ce (F(d) + c_d d'free) = 0,  ce = c / (1 + c_d c / (h gamma)).
    double extra = 0.0;
    if (cd > 0) {
      double cwb = 0.0;
      for (int i = 0; i < n; ++i) cwb += cw[i] * base[i];
      extra = cd * (k.qdot - (cwt - cwb) / hg);
    }
    const double d = SolveStage(dfree, s.ce, extra, in);
    const double a = hg * ((dfree - d) / s.c);  // h gamma F_t, F_t consistent with d exactly
    for (int i = 0; i < n; ++i) t[i] += a * mbf[i];
  };
  // Stage 1 at t0 + gamma h.
  stage(frac0 + kGamma * (frac1 - frac0), x);
  // Stage-2 base: X_n + h (1 - gamma) K1, K1 = (Y1 - X_n) / (h gamma).
  const double h2 = s.h * (1.0 - kGamma);
  for (int i = 0; i < n; ++i) y1[i] = x[i] + h2 * ((t[i] - x[i]) / hg);
  // Stage 2 at t0 + h (stiffly accurate: X_{n+1} = Y2).
  stage(frac1, y1);
  for (int i = 0; i < n; ++i) x[i] = t[i];
}

// The substeps of one sample in or near contact; returns the indentation at its end (m).
template <int N>
double PhysicalPlant::ContactSubsteps(const Kin& k) noexcept {
  constexpr int M = N > 0 ? N : 1;
  const int n = N > 0 ? N : nc_;
  double xl[M], xsl[M];
  double* x = N > 0 ? xl : X_.data();
  double* xsave = N > 0 ? xsl : Xsave_.data();
  if (N > 0)
    for (int i = 0; i < n; ++i) x[i] = X_(i);
  const double* cw = cw_.data();
  auto delta_now = [&](double frac) {
    const double ub = k.ub0 + frac * k.dub, tb = k.tb0 + frac * k.dtb;
    double cx = 0.0;
    for (int i = 0; i < n; ++i) cx += cw[i] * x[i];
    return k.g0 + frac * k.dg - ub * (1.0 + dw_ub_) - tb * (xp_m_ + dw_tb_) - cx;
  };
  const double hsub = subs_[cstate_.in_contact ? 1 : 0][0].h;
  const int ns = static_cast<int>(std::lround(dt_ / hsub));
  double delta = delta_now(0.0);
  for (int i = 0; i < ns; ++i) {
    const double f0 = static_cast<double>(i) / ns, f1 = static_cast<double>(i + 1) / ns;
    for (int j = 0; j < n; ++j) xsave[j] = x[j];  // in case an event splits the substep
    const ContactForce f_start = last_force_;
    const double dl_start = last_delta_;
    const double d0 = delta;
    CantileverStep<N>(SubFor(hsub), k, f0, f1, x);
    double d1 = delta_now(f1);
    const bool next = law_.NextInContact(cstate_.in_contact, d1);
    if (next != cstate_.in_contact) {
      // Event inside this substep: locate the threshold crossing (delta linear over the
      // substep), redo the first part on the old branch, continue on the new one.
      const double thr = cstate_.in_contact ? law_.loss_delta_m() : law_.onset_delta_m();
      double r = (d1 != d0) ? (thr - d0) / (d1 - d0) : 1.0;
      r = std::clamp(r, 0.0, 1.0);
      const double fe = f0 + r * (f1 - f0);
      for (int j = 0; j < n; ++j) x[j] = xsave[j];
      last_force_ = f_start;
      last_delta_ = dl_start;
      if (r > 1e-9) CantileverStep<N>(SubFor(r * hsub), k, f0, fe, x);
      cstate_.in_contact = next;
      ++diag_.events;
      diag_.last_event_time_s = t_ + fe * dt_;
      diag_.last_event_onset = next;
      last_delta_ = delta_now(fe);
      last_force_ = law_.EvaluateBranch(last_delta_, next);
      if (r < 1.0 - 1e-9) CantileverStep<N>(SubFor((1.0 - r) * hsub), k, fe, f1, x);
      d1 = delta_now(f1);
    }
    delta = d1;
  }
  if (N > 0)
    for (int i = 0; i < n; ++i) X_(i) = x[i];
  return delta;
}

void PhysicalPlant::Step(const PlantInput& in, PlantOutput* out) noexcept {
  // DAC.
  double u[3] = {in.vx_V, in.vy_V, in.vz_V};
  for (double& v : u) {
    if (!std::isfinite(v)) v = 0.0;
    if (p_.quantize)
      v = dac_.Convert(v);
    else
      v = std::clamp(v, -p_.dac.full_scale_V, p_.dac.full_scale_V);
  }
  // Linear electro-mechanical block: holder outputs at the sample start (holder_) and end (y).
  double y[5];
  if (!split_) {
    if (mech_sparse_) {
      const int ns = static_cast<int>(mech_xn_.size());
      double* xu = mech_xu_.data();
      for (int i = 0; i < 3; ++i) xu[ns + i] = u[i];
      mech_upd_.Apply(xu, mech_xn_.data());
      std::copy(mech_xn_.begin(), mech_xn_.end(), xu);
      mech_out_.Apply(xu, y);
    } else {
      mech_.Advance(u, y);
    }
  } else {
    double ve[5];
    amp_.Advance(u, ve);
    for (int j = 0; j < 5; ++j) {
      const double lim = j == kVz ? p_.amp_z.output_limit_V : p_.amp_xy.output_limit_V;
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
  const FrictionMoments fm =
      ff != 0.0 ? cant_.MomentsFromFriction(-ff * std::tanh(vx / v0), -ff * std::tanh(vy / v0)) : cant_.MomentsFromFriction(0.0, 0.0);
  uo_(cantilever_io::kBendingMoment) = fm.bending_n_m;
  uo_(cantilever_io::kTwistingMoment) = fm.twisting_n_m;
  for (int i = 0; i < cant_.modes(); ++i) {
    const double f = thermal_sigma_.empty() ? 0.0 : thermal_sigma_[i] * rng_thermal_.Normal();
    uo_(cantilever_io::kModalForce0 + i) = f;
  }
  // Held inputs' contribution Bc uo (force and base motion excluded: they vary within the
  // sample; exact zeros skipped).
  uo_(cantilever_io::kForce) = 0.0;
  uo_(cantilever_io::kBaseDisplacement) = 0.0;
  uo_(cantilever_io::kBaseRotation) = 0.0;
  {
    const Eigen::MatrixXd& Bc = Bcm_[cstate_.in_contact ? 1 : 0];
    bconst_.setZero();
    for (int j = 0; j < Bc.cols(); ++j) {
      const double a = uo_(j);
      if (a != 0.0) bconst_.noalias() += a * Bc.col(j);
    }
  }
  // Far from the surface (out of contact, and the indentation at least `margin` below the onset
  // over this sample): the force is weak and smooth, so the cantilever is advanced exactly (FOH in
  // the base motion, the force held at its start value). Otherwise: substeps.
  const double dub = ub1 - ub0, dtb = tb1 - tb0, dg = g1 - g0;
  const double d_start = diag_.indentation_m;
  const double q_end = g1 - ub1 * (1.0 + dw_ub_) - tb1 * (xp_m_ + dw_tb_) - cw_.dot(X_);
  const double rate = std::fabs(d_start - prev_delta_);
  const double margin = 2e-9 + 4.0 * rate;
  prev_delta_ = d_start;
  const bool far = !cstate_.in_contact && q_end < law_.onset_delta_m() - margin && d_start < law_.onset_delta_m() - margin;
  double delta = 0.0;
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
    const double ub = ub0 + 1.0 * dub, tb = tb0 + 1.0 * dtb;
    delta = g0 + 1.0 * dg - ub * (1.0 + dw_ub_) - tb * (xp_m_ + dw_tb_) - cw_.dot(X_);
  } else {
    // Rate of the kinematic part of the indentation over the sample (linear interpolation).
    const double qdot = (dg - dub * (1.0 + dw_ub_) - dtb * (xp_m_ + dw_tb_)) / dt_;
    const Kin k{ub0, dub, tb0, dtb, g0, dg, qdot};
    switch (nc_) {
      case 2:
        delta = ContactSubsteps<2>(k);
        break;
      case 4:
        delta = ContactSubsteps<4>(k);
        break;
      case 6:
        delta = ContactSubsteps<6>(k);
        break;
      default:
        delta = ContactSubsteps<0>(k);
        break;
    }
  }
  for (int o = 0; o < 5; ++o) holder_[o] = y[o];
  t_ += dt_;
  // Sensors at the end of the sample (the last stage's force is reused only if it was evaluated
  // on this branch at this indentation, to rounding of the state update, 1e-20 m).
  if (!(last_force_.in_contact == cstate_.in_contact && std::fabs(delta - last_delta_) <= 1e-20)) {
    last_force_ = law_.EvaluateBranch(delta, cstate_.in_contact);
    last_delta_ = delta;
  }
  const ContactForce fnow = last_force_;
  const double w = cw_.dot(X_) + dw_ub_ * ub1 + dw_tb_ * tb1;
  const double slope = cs_.dot(X_) + ds_ub_ * ub1 + ds_tb_ * tb1;
  const double twist = ct_.dot(X_) + dt_ub_ * ub1 + dt_tb_ * tb1;
  double psd = p_.psd_V_per_rad * (slope + tb1 + p_.cantilever.twist_coupling * twist);
  if (p_.detector_noise_rms_m > 0) psd += det_noise_.Step(rng_noise_);
  if (!sensor_.empty()) {
    double add = 0.0;
    for (auto& e : sensor_) add += e->Step({u[2], cstate_.in_contact});
    psd += add;
  }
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
