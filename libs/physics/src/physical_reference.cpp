// CVODE reference of the physical plant (see physical_plant.hpp). Every SUNDIALS return code is
// checked; a failure is reported through PhysicalReference::error().
#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <algorithm>
#include <cmath>

#include "afm/physics/physical_plant.hpp"

namespace afm::physics {

struct PhysicalReference::Impl {
  PhysicalPlantParams p;
  const Topography* topo = nullptr;
  std::unique_ptr<ContactLaw> law;
  std::unique_ptr<Cantilever> cant;
  double dt = 0, rtol = 1e-10;
  Dac dac{14, 10};
  Adc adc{16, 10};
  // Mechanics: x_m' = Am x_m + Bm u (u: 3 control volts, held), holder y = Cm x_m.
  Eigen::MatrixXd Am, Bm, Cm;
  // Cantilever: X' = Ac X + Bc uc; [0] free, [1] in contact (contact damper).
  Eigen::MatrixXd Ac[2], Bc[2];
  Eigen::RowVectorXd cw, cs, ct;
  double dw_ub = 0, dw_tb = 0, ds_ub = 0, ds_tb = 0, dt_ub = 0, dt_tb = 0, xp = 0;
  int nm = 0, nc = 0;
  // Held over the current sample.
  Eigen::Vector3d u = Eigen::Vector3d::Zero();
  double mb = 0, mt = 0;
  bool in_contact = false;
  double t = 0;
  // SUNDIALS objects.
  SUNContext ctx = nullptr;
  void* mem = nullptr;
  N_Vector y = nullptr, atol = nullptr;
  SUNMatrix A = nullptr;
  SUNLinearSolver LS = nullptr;

  ~Impl() {
    if (LS) SUNLinSolFree(LS);
    if (A) SUNMatDestroy(A);
    if (y) N_VDestroy(y);
    if (atol) N_VDestroy(atol);
    if (mem) CVodeFree(&mem);
    if (ctx) SUNContext_Free(&ctx);
  }

  // Holder outputs, indentation and the contact force at (state).
  void Holder(const double* s, double* hold) const {
    Eigen::Map<const Eigen::VectorXd> xm(s, nm);
    for (int o = 0; o < 5; ++o) hold[o] = Cm.row(o).dot(xm);
  }
  double Delta(const double* s, const double* hold) const {
    Eigen::Map<const Eigen::VectorXd> X(s + nm, nc);
    const double ub = -hold[kOutZ], tb = hold[kOutThetaY];
    const double h = topo ? topo->Height(hold[kOutX], hold[kOutY]) : 0.0;
    return h - p.gap0_m - ub * (1.0 + dw_ub) - tb * (xp + dw_tb) - cw.dot(X);
  }

  static int Rhs(sunrealtype, N_Vector yv, N_Vector ydot, void* ud) {
    auto* self = static_cast<Impl*>(ud);
    const double* s = N_VGetArrayPointer(yv);
    double* d = N_VGetArrayPointer(ydot);
    const int nm = self->nm, nc = self->nc;
    Eigen::Map<const Eigen::VectorXd> xm(s, nm), X(s + nm, nc);
    Eigen::Map<Eigen::VectorXd> dxm(d, nm), dX(d + nm, nc);
    dxm.noalias() = self->Am * xm + self->Bm * self->u;
    double hold[5];
    self->Holder(s, hold);
    const double delta = self->Delta(s, hold);
    const ContactForce f = self->law->EvaluateBranch(delta, self->in_contact);
    const int mi = self->in_contact ? 1 : 0;
    Eigen::VectorXd uc = Eigen::VectorXd::Zero(self->Bc[mi].cols());
    uc(cantilever_io::kBaseDisplacement) = -hold[kOutZ];
    uc(cantilever_io::kBaseRotation) = hold[kOutThetaY];
    double ft = f.force_n;
    if (self->in_contact && self->p.contact_damping_n_s_per_m > 0) {
      // Contact damper on the indentation rate: d' = q' - cw X' (cw Bf = 0: the force does not
      // move the deflection instantly), q' from the holder velocity (exact) and the
      // topography's rate along the scan (central difference).
      Eigen::VectorXd vm = self->Am * xm + self->Bm * self->u;
      double vel[5];
      for (int o = 0; o < 5; ++o) vel[o] = self->Cm.row(o).dot(vm);
      double hdot = 0.0;
      if (self->topo) {
        const double tau = 1e-7;
        hdot = (self->topo->Height(hold[kOutX] + vel[kOutX] * tau, hold[kOutY] + vel[kOutY] * tau) -
                self->topo->Height(hold[kOutX] - vel[kOutX] * tau, hold[kOutY] - vel[kOutY] * tau)) /
               (2 * tau);
      }
      const double qdot = hdot + vel[kOutZ] * (1.0 + self->dw_ub) - vel[kOutThetaY] * (self->xp + self->dw_tb);
      Eigen::VectorXd xdot = self->Ac[mi] * X + self->Bc[mi] * uc;
      // Feedthrough of the base rates into the deflection: d/dt (dw_ub u_b + dw_tb th_b) is in qdot.
      const double ddelta = qdot - self->cw.dot(xdot);
      ft += self->p.contact_damping_n_s_per_m * ddelta;
    }
    uc(cantilever_io::kForce) = ft;
    uc(cantilever_io::kBendingMoment) = self->mb;
    uc(cantilever_io::kTwistingMoment) = self->mt;
    dX.noalias() = self->Ac[mi] * X + self->Bc[mi] * uc;
    return 0;
  }

  static int Root(sunrealtype, N_Vector yv, sunrealtype* g, void* ud) {
    auto* self = static_cast<Impl*>(ud);
    const double* s = N_VGetArrayPointer(yv);
    double hold[5];
    self->Holder(s, hold);
    const double delta = self->Delta(s, hold);
    g[0] = self->in_contact ? delta - self->law->loss_delta_m() : delta - self->law->onset_delta_m();
    return 0;
  }
};

PhysicalReference::~PhysicalReference() = default;

Result<std::unique_ptr<PhysicalReference>> PhysicalReference::Create(const PhysicalPlantParams& p, const Topography* topo, double rtol) {
  AFM_RETURN_IF_ERROR(p.Validate());
  if (p.creep.enabled() || !p.voltage_effects.empty() || !p.sensor_effects.empty() || p.detector_noise_rms_m > 0 || p.thermal_noise ||
      p.contact.friction_g_pa > 0)
    return Status::Unimplemented("physical reference: creep, effects, noise and friction are not supported (it checks the integrator)");
  if (!(rtol >= 1e-14 && rtol <= 1e-3)) return Status::InvalidArgument("physical reference: rtol out of range [1e-14, 1e-3]");
  std::unique_ptr<PhysicalReference> r(new PhysicalReference());
  r->impl_ = std::make_unique<Impl>();
  Impl& m = *r->impl_;
  m.p = p;
  m.topo = topo;
  m.rtol = rtol;
  m.dt = 1.0 / p.sample_rate_hz;
  m.dac = Dac(p.dac.bits, p.dac.full_scale_V);
  m.adc = Adc(p.adc.bits, p.adc.full_scale_V);
  auto law = ContactLaw::Create(p.contact);
  if (!law.ok()) return law.status();
  m.law = std::make_unique<ContactLaw>(std::move(*law));
  auto cant = Cantilever::Create(p.cantilever);
  if (!cant.ok()) return cant.status();
  m.cant = std::make_unique<Cantilever>(std::move(*cant));
  // Mechanics: amplifier (3) -> electrode split -> scanner.
  const signal::StateSpace amp3 = signal::BlockDiag({HvAmpStateSpace(p.amp_xy), HvAmpStateSpace(p.amp_xy), HvAmpStateSpace(p.amp_z)});
  const signal::StateSpace split = signal::Gain(ScannerInputMap(ScannerInputSet::kAxes));
  ScannerStateSpaceOptions so;
  auto scan = p.scanner.ToStateSpace(so);
  if (!scan.ok()) return scan.status();
  const signal::StateSpace mech = signal::Series(signal::Series(amp3, split), *scan);
  m.Am = mech.A;
  m.Bm = mech.B;
  m.Cm = mech.C;
  m.nm = mech.states();
  const signal::StateSpace cs = m.cant->StateSpace();
  const signal::StateSpace& cs1 = cs;
  m.nc = cs.states();
  m.Ac[0] = cs.A;
  m.Bc[0] = cs.B;
  m.Ac[1] = cs1.A;
  m.Bc[1] = cs1.B;
  m.cw = cs.C.row(cantilever_io::kDeflection);
  m.cs = cs.C.row(cantilever_io::kSlope);
  m.ct = cs.C.row(cantilever_io::kTwist);
  m.dw_ub = cs.D(cantilever_io::kDeflection, cantilever_io::kBaseDisplacement);
  m.dw_tb = cs.D(cantilever_io::kDeflection, cantilever_io::kBaseRotation);
  m.ds_ub = cs.D(cantilever_io::kSlope, cantilever_io::kBaseDisplacement);
  m.ds_tb = cs.D(cantilever_io::kSlope, cantilever_io::kBaseRotation);
  m.dt_ub = cs.D(cantilever_io::kTwist, cantilever_io::kBaseDisplacement);
  m.dt_tb = cs.D(cantilever_io::kTwist, cantilever_io::kBaseRotation);
  m.xp = p.cantilever.probe_position * p.cantilever.length_m;

  const int n = m.nm + m.nc;
  if (SUNContext_Create(nullptr, &m.ctx) != 0) return Status::Internal("SUNContext_Create failed");
  m.y = N_VNew_Serial(n, m.ctx);
  m.atol = N_VNew_Serial(n, m.ctx);
  if (!m.y || !m.atol) return Status::Internal("N_VNew_Serial failed");
  // Absolute tolerances from each state's scale: mechanics under a 1 V input on every channel,
  // the cantilever under a 10 nN tip force (static responses, plus the oscillator partners).
  {
    Eigen::VectorXd xs = -m.Am.partialPivLu().solve(m.Bm * Eigen::Vector3d::Ones());
    Eigen::VectorXd xc = -m.Ac[0].partialPivLu().solve(m.Bc[0].col(cantilever_io::kForce) * 10e-9);
    double* a = N_VGetArrayPointer(m.atol);
    const double mx = std::max(xs.cwiseAbs().maxCoeff(), 1e-300);
    const double cx = std::max(xc.cwiseAbs().maxCoeff(), 1e-300);
    for (int i = 0; i < m.nm; ++i) a[i] = rtol * 1e-2 * std::max(std::fabs(xs(i)), 1e-3 * mx);
    for (int i = 0; i < m.nc; ++i) a[m.nm + i] = rtol * 1e-2 * std::max(std::fabs(xc(i)), 1e-3 * cx);
  }
  N_VConst(0.0, m.y);
  m.mem = CVodeCreate(CV_BDF, m.ctx);
  if (!m.mem) return Status::Internal("CVodeCreate failed");
  if (CVodeInit(m.mem, Impl::Rhs, 0.0, m.y) != CV_SUCCESS) return Status::Internal("CVodeInit failed");
  if (CVodeSVtolerances(m.mem, rtol, m.atol) != CV_SUCCESS) return Status::Internal("CVodeSVtolerances failed");
  if (CVodeSetUserData(m.mem, &m) != CV_SUCCESS) return Status::Internal("CVodeSetUserData failed");
  m.A = SUNDenseMatrix(n, n, m.ctx);
  m.LS = SUNLinSol_Dense(m.y, m.A, m.ctx);
  if (!m.A || !m.LS) return Status::Internal("dense matrix / linear solver creation failed");
  if (CVodeSetLinearSolver(m.mem, m.LS, m.A) != CVLS_SUCCESS) return Status::Internal("CVodeSetLinearSolver failed");
  if (CVodeRootInit(m.mem, 1, Impl::Root) != CV_SUCCESS) return Status::Internal("CVodeRootInit failed");
  if (CVodeSetMaxNumSteps(m.mem, 200000) != CV_SUCCESS) return Status::Internal("CVodeSetMaxNumSteps failed");
  if (CVodeSetNoInactiveRootWarn(m.mem) != CV_SUCCESS) return Status::Internal("CVodeSetNoInactiveRootWarn failed");
  r->Reset();
  return r;
}

void PhysicalReference::Reset() {
  Impl& m = *impl_;
  N_VConst(0.0, m.y);
  double* s = N_VGetArrayPointer(m.y);
  const double h0 = m.topo ? m.topo->Height(0, 0) : 0.0;
  const Eigen::VectorXd xs = -m.Ac[0].partialPivLu().solve(m.Bc[0].col(cantilever_io::kForce));
  const double d0 = EquilibriumIndentation(*m.law, m.cw.dot(xs), h0 - m.p.gap0_m, &m.in_contact);
  const ContactForce f = m.law->EvaluateBranch(d0, m.in_contact);
  for (int i = 0; i < m.nc; ++i) s[m.nm + i] = xs(i) * f.force_n;
  m.t = 0;
  m.u.setZero();
  m.mb = m.mt = 0;
  diag_ = {};
  steps_ = 0;
  error_.clear();
}

bool PhysicalReference::Step(const PlantInput& in, PlantOutput* out) {
  Impl& m = *impl_;
  double u[3] = {in.vx_V, in.vy_V, in.vz_V};
  for (int i = 0; i < 3; ++i) {
    double v = std::isfinite(u[i]) ? u[i] : 0.0;
    m.u(i) = m.p.quantize ? m.dac.Convert(v) : std::clamp(v, -m.p.dac.full_scale_V, m.p.dac.full_scale_V);
  }
  const double t_end = m.t + m.dt;
  if (CVodeReInit(m.mem, m.t, m.y) != CV_SUCCESS) {
    error_ = "CVodeReInit failed";
    return false;
  }
  if (CVodeSetStopTime(m.mem, t_end) != CV_SUCCESS) {
    error_ = "CVodeSetStopTime failed";
    return false;
  }
  double t = m.t;
  for (int guard = 0; guard < 100 && t < t_end; ++guard) {
    const int flag = CVode(m.mem, t_end, m.y, &t, CV_NORMAL);
    long ns = 0;
    CVodeGetNumSteps(m.mem, &ns);
    steps_ += ns;
    if (flag == CV_ROOT_RETURN) {
      m.in_contact = !m.in_contact;
      ++diag_.events;
      diag_.last_event_time_s = t;
      diag_.last_event_onset = m.in_contact;
      if (CVodeReInit(m.mem, t, m.y) != CV_SUCCESS || CVodeSetStopTime(m.mem, t_end) != CV_SUCCESS) {
        error_ = "CVodeReInit after a contact event failed";
        return false;
      }
      continue;
    }
    if (flag < 0) {
      error_ = "CVode failed with flag " + std::to_string(flag) + " at t = " + std::to_string(t);
      return false;
    }
  }
  m.t = t_end;
  const double* s = N_VGetArrayPointer(m.y);
  double hold[5];
  m.Holder(s, hold);
  const double delta = m.Delta(s, hold);
  const ContactForce f = m.law->EvaluateBranch(delta, m.in_contact);
  Eigen::Map<const Eigen::VectorXd> X(s + m.nm, m.nc);
  const double ub = -hold[kOutZ], tb = hold[kOutThetaY];
  const double w = m.cw.dot(X) + m.dw_ub * ub + m.dw_tb * tb;
  const double slope = m.cs.dot(X) + m.ds_ub * ub + m.ds_tb * tb;
  const double twist = m.ct.dot(X) + m.dt_ub * ub + m.dt_tb * tb;
  double psd = m.p.psd_V_per_rad * (slope + tb + m.p.cantilever.twist_coupling * twist);
  double lat = m.p.lateral_psd_V_per_rad * twist;
  if (m.p.quantize) {
    psd = m.adc.Convert(psd);
    lat = m.adc.Convert(lat);
  }
  out->psd_V = psd;
  out->lateral_psd_V = lat;
  out->x_m = hold[kOutX];
  out->y_m = hold[kOutY];
  out->z_m = hold[kOutZ];
  out->deflection_m = w;
  out->force_N = f.force_n;
  out->height_m = m.topo ? m.topo->Height(hold[kOutX], hold[kOutY]) : 0.0;
  out->in_contact = m.in_contact;
  diag_.indentation_m = delta;
  diag_.contact_radius_m = f.contact_radius_m;
  diag_.friction_n = f.friction_n;
  return true;
}

}  // namespace afm::physics
