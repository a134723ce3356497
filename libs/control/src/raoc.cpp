// Robust adaptive output controller (thesis 6.8-6.9); equations in raoc.hpp.
#include "afm/control/raoc.hpp"

#include <cmath>
#include <memory>

#include "afm/core/units.hpp"

namespace afm::control {

namespace {

Status ReadRange(JsonReader& r, const std::string& key, double lo, double hi, RaocRange* out) {
  const Json* o = r.object(key, true);
  if (!o) return r.status();
  JsonReader rr(*o, r.path_of(key));
  out->nominal = rr.number("nominal", lo, hi);
  out->min = rr.number("min", lo, hi);
  out->max = rr.number("max", lo, hi);
  rr.reject_unknown();
  if (rr.ok() && !(out->min <= out->nominal && out->nominal <= out->max)) rr.fail("nominal", "must lie within [min, max]");
  return rr.status();
}

Json RangeJson(const RaocRange& r) { return {{"nominal", r.nominal}, {"min", r.min}, {"max", r.max}}; }

}  // namespace

Status RaocParams::Validate(const std::string& path, double dt_s) const {
  auto err = [&](const std::string& f, const std::string& what) { return Status::InvalidArgument(path + "." + f + ": " + what); };
  const double fmax = 0.45 / dt_s;
  auto check_range = [&](const std::string& f, const RaocRange& r, bool positive) -> Status {
    if (!(std::isfinite(r.min) && std::isfinite(r.max) && r.min <= r.nominal && r.nominal <= r.max))
      return err(f, "need finite min <= nominal <= max");
    if (positive ? !(r.min > 0) : !(r.min >= 0)) return err(f + ".min", positive ? "must be > 0" : "must be >= 0");
    return Status::Ok();
  };
  AFM_RETURN_IF_ERROR(check_range("a1", a1, false));
  AFM_RETURN_IF_ERROR(check_range("a0", a0, true));
  AFM_RETURN_IF_ERROR(check_range("b2", b2, true));
  AFM_RETURN_IF_ERROR(check_range("b1", b1, false));
  AFM_RETURN_IF_ERROR(check_range("b0", b0, true));
  if (!(p_hz >= 1.0 && p_hz <= fmax)) return err("p_hz", "must be in [1, 0.45 fs] Hz");
  if (!(observer_hz >= 1.0 && observer_hz <= fmax)) return err("observer_hz", "must be in [1, 0.45 fs] Hz");
  if (!(kz1_per_s > 0 && kz1_per_s <= 1e7)) return err("kz1_per_s", "must be in (0, 1e7] 1/s");
  if (!(g_V_per_s >= 0 && g_V_per_s <= 1e9)) return err("g_V_per_s", "must be in [0, 1e9] V/s");
  if (!(eps1_V2_per_s > 0 && eps1_V2_per_s <= 1e12)) return err("eps1_V2_per_s", "must be in (0, 1e12] V^2/s");
  if (!(eps2_s > 0 && eps2_s <= 1e12)) return err("eps2_s", "must be in (0, 1e12] s");
  for (int i = 0; i < 6; ++i)
    if (!(gamma_theta[i] >= 0 && std::isfinite(gamma_theta[i])))
      return err("gamma_theta[" + std::to_string(i) + "]", "must be finite and >= 0");
  if (!(gamma_rho >= 0 && std::isfinite(gamma_rho))) return err("gamma_rho", "must be finite and >= 0");
  if (!(gamma_d >= 0 && gamma_d <= 1e12)) return err("gamma_d", "must be in [0, 1e12] 1/s^2");
  return Status::Ok();
}

// Reads the design fields from r (shared by FromJson and Configure).
static void ReadRaocFields(JsonReader& r, double dt_s, RaocParams* out) {
  RaocParams& p = *out;
  r.merge(ReadRange(r, "a1", 0.0, 1e9, &p.a1));
  r.merge(ReadRange(r, "a0", 0.0, 1e14, &p.a0));
  r.merge(ReadRange(r, "b2", 0.0, 1e6, &p.b2));
  r.merge(ReadRange(r, "b1", 0.0, 1e12, &p.b1));
  r.merge(ReadRange(r, "b0", 0.0, 1e16, &p.b0));
  const double fmax = 0.45 / dt_s;
  p.p_hz = r.number_or("p_hz", p.p_hz, 1.0, fmax);
  p.observer_hz = r.number_or("observer_hz", p.observer_hz, 1.0, fmax);
  p.kz1_per_s = r.number_or("kz1_per_s", p.kz1_per_s, 1e-6, 1e7);
  p.g_V_per_s = r.number_or("g_V_per_s", p.g_V_per_s, 0.0, 1e9);
  p.eps1_V2_per_s = r.number_or("eps1_V2_per_s", p.eps1_V2_per_s, 1e-12, 1e12);
  p.eps2_s = r.number_or("eps2_s", p.eps2_s, 1e-12, 1e12);
  const std::vector<double> g = r.numbers_or("gamma_theta", 0.0, 1e40);
  if (r.has("gamma_theta") && g.size() != 6) r.fail("gamma_theta", "must list 6 gains (for b'2, b'1, b'0, a'2, a'1, a'0)");
  for (size_t i = 0; i < g.size() && i < 6; ++i) p.gamma_theta[i] = g[i];
  p.gamma_rho = r.number_or("gamma_rho", 0.0, 0.0, 1e40);
  p.gamma_d = r.number_or("gamma_d", 0.0, 0.0, 1e12);
  p.adapt = r.boolean_or("adapt", true);
}

Result<RaocParams> RaocParams::FromJson(const Json& j, const std::string& path, double dt_s) {
  JsonReader r(j, path);
  RaocParams p;
  ReadRaocFields(r, dt_s, &p);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate(path, dt_s));
  return p;
}

Json RaocParams::ToJson() const {
  Json j;
  j["a1"] = RangeJson(a1);
  j["a0"] = RangeJson(a0);
  j["b2"] = RangeJson(b2);
  j["b1"] = RangeJson(b1);
  j["b0"] = RangeJson(b0);
  j["p_hz"] = p_hz;
  j["observer_hz"] = observer_hz;
  j["kz1_per_s"] = kz1_per_s;
  j["g_V_per_s"] = g_V_per_s;
  j["eps1_V2_per_s"] = eps1_V2_per_s;
  j["eps2_s"] = eps2_s;
  j["gamma_theta"] = std::vector<double>(gamma_theta.begin(), gamma_theta.end());
  j["gamma_rho"] = gamma_rho;
  j["gamma_d"] = gamma_d;
  j["adapt"] = adapt;
  return j;
}

Result<Json> RaocDesignFromCharacteristics(const RaocCharacteristics& c, const RaocBoundWidths& w, const RaocTuning& t) {
  auto bad = [](const std::string& f, const std::string& what) { return Status::InvalidArgument("raoc_design." + f + ": " + what); };
  if (!(c.dc_gain_V_per_V > 0 && c.dc_gain_V_per_V < 1e6))
    return bad("dc_gain_V_per_V", "must be in (0, 1e6) V/V (sign convention: +Vz raises the PSD signal)");
  if (!(c.f_r1_hz > 0 && c.f_r1_hz < 1e6)) return bad("f_r1_hz", "must be in (0, 1e6) Hz");
  if (!(c.f_z1_hz > 0 && c.f_z1_hz < 1e6)) return bad("f_z1_hz", "must be in (0, 1e6) Hz");
  if (!(c.zeta_r1 >= 0 && c.zeta_r1 < 1)) return bad("zeta_r1", "must be in [0, 1)");
  if (!(c.zeta_z1 >= 0 && c.zeta_z1 < 1)) return bad("zeta_z1", "must be in [0, 1)");
  if (!(w.freq_factor >= 1 && w.freq_factor <= 10)) return bad("freq_factor", "must be in [1, 10]");
  if (!(w.dc_gain_factor >= 1 && w.dc_gain_factor <= 100)) return bad("dc_gain_factor", "must be in [1, 100]");
  if (!(w.zeta_min > 0 && w.zeta_min <= w.zeta_max && w.zeta_max < 1)) return bad("zeta_min", "need 0 < zeta_min <= zeta_max < 1");
  if (!(w.b2_low_factor >= 1 && w.b2_low_factor <= 100)) return bad("b2_low_factor", "must be in [1, 100]");
  if (!(t.p_over_fr1 > 0 && t.observer_over_fr1 > 0 && t.rate_over_wr1 > 0))
    return bad("tuning", "p_over_fr1, observer_over_fr1 and rate_over_wr1 must be > 0");
  if (!(t.robust_share >= 0 && t.robust_share < 0.99)) return bad("robust_share", "must be in [0, 0.99)");
  if (!(t.integral_ratio >= 0 && t.adaptation_rate_over_wr1 >= 0 && t.y_ref_V > 0 && t.g_over_wr1_V > 0))
    return bad("tuning", "integral_ratio, adaptation_rate_over_wr1 >= 0; y_ref_V, g_over_wr1_V > 0");

  const double G = c.dc_gain_V_per_V, wr = TwoPi(c.f_r1_hz), wz = TwoPi(c.f_z1_hz);
  const double ff = w.freq_factor, gf = w.dc_gain_factor;
  RaocParams p;
  // 6.9.1: a0 = w_r1^2, a1 = 2 zeta w_r1, b0 = G(0) a0, b2 = G(0) (w_r1/w_z1)^2, b1 = 2 zeta_z w_z b2.
  p.a0 = {wr * wr, wr * wr / (ff * ff), wr * wr * ff * ff};
  p.a1 = {0, 2 * w.zeta_min * wr / ff, 2 * w.zeta_max * wr * ff};
  p.a1.nominal = Clamp(2 * c.zeta_r1 * wr, p.a1.min, p.a1.max);
  p.b0 = {G * wr * wr, G / gf * p.a0.min, G * gf * p.a0.max};
  const double b2 = G * (wr / wz) * (wr / wz);
  p.b2 = {b2, b2 / w.b2_low_factor, b2 * gf * std::pow(ff, 4)};
  p.b1 = {0, 2 * w.zeta_min * (wz / ff) * p.b2.min, 2 * w.zeta_max * wz * ff * p.b2.max};
  p.b1.nominal = Clamp(2 * c.zeta_z1 * wz * b2, p.b1.min, p.b1.max);
  p.p_hz = t.p_over_fr1 * c.f_r1_hz;
  p.observer_hz = t.observer_over_fr1 * c.f_r1_hz;
  // Damping: alpha2 = -k_tot z1 / b'_2min gives the nominal decay rate k_tot b2/b2min = rate.
  const double rate = t.rate_over_wr1 * wr;
  const double k_tot = rate * p.b2.min / p.b2.nominal;
  const double eps2_share = 1e-3;
  p.kz1_per_s = k_tot * (1.0 - t.robust_share - eps2_share);
  p.eps2_s = 1.0 / (4.0 * eps2_share * k_tot);
  if (t.robust_share > 0) {
    p.g_V_per_s = t.g_over_wr1_V * wr;
    p.eps1_V2_per_s = p.g_V_per_s * p.g_V_per_s / (4.0 * t.robust_share * k_tot);
  } else {
    p.g_V_per_s = 0;
  }
  // Integral action: d_hat' = gamma_d z1 with z1' ~ -rate z1 - d_tilde: s^2 + rate s + gamma_d.
  p.gamma_d = std::pow(t.integral_ratio * rate, 2);
  // Adaptation gains normalised so that each relative estimate theta_i/theta_i,nom moves at
  // adaptation_rate_over_wr1 * w_r1 when its share of y' is y_ref w_r1 and z1 = y_ref:
  // gamma_i = (rate_ad / y_ref^2) theta_i,nom^2 (the same for rho).
  const double pw = TwoPi(p.p_hz);
  const std::array<double, 6> th = {
      pw * p.b2.nominal, pw * p.b1.nominal, pw * p.b0.nominal, p.a1.nominal + pw, p.a0.nominal + pw * p.a1.nominal, pw * p.a0.nominal};
  const double cg = t.adaptation_rate_over_wr1 / (t.y_ref_V * t.y_ref_V);
  for (int i = 0; i < 6; ++i) p.gamma_theta[i] = cg * th[i] * th[i];
  p.gamma_rho = cg / (th[0] * th[0]);
  p.adapt = true;
  return p.ToJson();
}

// ---- controller ------------------------------------------------------------------------------

Status RaocController::DoConfigure(JsonReader& r, const ControllerContext& ctx) {
  // The design fields live in the same object as the common fields.
  RaocParams p;
  const double dt = ctx.sample_period_s;
  ReadRaocFields(r, dt, &p);
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate(ctx.path, dt));
  p_ = p;

  pw_ = TwoPi(p.p_hz);
  // K-filters in scaled coordinates eta~ = S eta, S = diag(wo^3, wo^2, wo) (all components of
  // the order of the input); A0~ = S A0 S^-1 = wo [[-3, 1, 0], [-3, 0, 1], [-1, 0, 0]] for
  // A0 with k = [3 wo, 3 wo^2, wo^3] ((s + wo)^3), input S e3 = wo e3. Then
  // (A0^j eta)_2 = (A0~^j eta~)_2 / wo^2. Unscaled, e^{A0 T} mixes entries from 1e-12 to 1 and
  // A0^3 amplifies their rounding errors beyond use.
  wo_ = TwoPi(p.observer_hz);
  A0_ << -3 * wo_, wo_, 0, -3 * wo_, 0, wo_, -wo_, 0, 0;
  signal::Mat M = signal::Mat::Zero(4, 4);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) M(i, j) = A0_(i, j) * dt;
  M(2, 3) = wo_ * dt;
  const signal::Mat E = signal::Expm(M);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) Phi_(i, j) = E(i, j);
    Gam_(i) = E(i, 3);
  }
  // Exact fixed point of the discrete filter for a unit constant input.
  dc_ = (M3::Identity() - Phi_).inverse() * Gam_;
  ap_ = std::exp(-pw_ * dt);
  auto theta = [&](double b2, double b1, double b0, double a1, double a0) {
    return std::array<double, 6>{pw_ * b2, pw_ * b1, pw_ * b0, a1 + pw_, a0 + pw_ * a1, pw_ * a0};
  };
  th0_ = theta(p.b2.nominal, p.b1.nominal, p.b0.nominal, p.a1.nominal, p.a0.nominal);
  th_min_ = theta(p.b2.min, p.b1.min, p.b0.min, p.a1.min, p.a0.min);
  th_max_ = theta(p.b2.max, p.b1.max, p.b0.max, p.a1.max, p.a0.max);
  rho0_ = 1.0 / th0_[0];
  rho_min_ = 1.0 / th_max_[0];
  rho_max_ = 1.0 / th_min_[0];
  const double robust = p.g_V_per_s > 0 ? p.g_V_per_s * p.g_V_per_s / (4.0 * p.eps1_V2_per_s) : 0.0;
  kgain_ = (p.kz1_per_s + robust + 1.0 / (4.0 * p.eps2_s)) / th_min_[0];
  return Status::Ok();
}

void RaocController::DoReset() {
  eta_.setZero();
  lam_.setZero();
  th_ = th0_;
  rho_ = rho0_;
  d_ = 0.0;
  v_ = Clamp(0.0, lo_, hi_);
  z1_ = u_ = alpha1_ = 0.0;
  omega_.fill(0.0);
}

double RaocController::Alpha1WithoutD(double y, std::array<double, 6>* omega, double* xi2) const noexcept {
  const V3 a1e = A0_ * eta_, a2e = A0_ * a1e, a3e = A0_ * a2e;
  const V3 a1l = A0_ * lam_, a2l = A0_ * a1l;
  const double s = 1.0 / (wo_ * wo_);  // second component back to unscaled coordinates
  *xi2 = -a3e(1) * s;
  auto& w = *omega;
  w[0] = a2l(1) * s;
  w[1] = a1l(1) * s;
  w[2] = lam_(1) * s;
  w[3] = -a2e(1) * s - y;
  w[4] = -a1e(1) * s;
  w[5] = -eta_(1) * s;
  double sum = 0.0;
  for (int i = 0; i < 6; ++i) sum += w[i] * th_[i];
  return -*xi2 - sum;
}

void RaocController::DoPreset(double u, double psd, double sp) {
  eta_ = dc_ * psd;
  lam_ = dc_ * u;
  v_ = u;
  double xi2 = 0;
  const double a = Alpha1WithoutD(psd, &omega_, &xi2);
  z1_ = psd - sp;
  // u = rho (a - d) - K z1  =>  d = a - (u + K z1) / rho.
  d_ = a - (u + kgain_ * z1_) / rho_;
  u_ = u;
  alpha1_ = a - d_;
}

void RaocController::DoShift(double delta) noexcept {
  // Superpose the steady state of a constant extra control delta on the u-driven states
  // (lambda, V) and move the integrator so that u itself is larger by delta.
  std::array<double, 6> w{};
  double xi2 = 0;
  const double before = Alpha1WithoutD(0.0, &w, &xi2);
  lam_ += dc_ * delta;
  const double after = Alpha1WithoutD(0.0, &w, &xi2);
  // u = rho (alpha1' - d) - K z1: keep u + delta  =>  d += (after - before) - delta / rho.
  d_ += (after - before) - delta / rho_;
  v_ += delta;
  u_ += delta;
}

double RaocController::Step(const Measurement& m) noexcept {
  const double T = dt();
  const double y = m.psd_V;
  const double z1 = y - m.setpoint_V;
  double xi2 = 0.0;
  const double alpha1 = Alpha1WithoutD(y, &omega_, &xi2) - d_;
  const double u = rho_ * alpha1 - kgain_ * z1;
  const double us = Clamp(u, lo_, hi_);
  if (u >= hi_) raise(kSaturatedHigh);
  if (u <= lo_) raise(kSaturatedLow);
  bool on_bound = false;
  if (p_.adapt) {
    for (int i = 0; i < 6; ++i) {
      double t = th_[i] + T * p_.gamma_theta[i] * omega_[i] * z1;
      if (t <= th_min_[i]) {
        t = th_min_[i];
        on_bound = true;
      }
      if (t >= th_max_[i]) {
        t = th_max_[i];
        on_bound = true;
      }
      th_[i] = t;
    }
    double rn = rho_ - T * p_.gamma_rho * z1 * alpha1;
    if (rn <= rho_min_) {
      rn = rho_min_;
      on_bound = true;
    }
    if (rn >= rho_max_) {
      rn = rho_max_;
      on_bound = true;
    }
    rho_ = rn;
  }
  // Integral action with anti-windup: u falls as d_hat rises.
  double dd = T * p_.gamma_d * z1;
  if ((u > hi_ && dd < 0) || (u < lo_ && dd > 0)) dd = 0.0;
  d_ = Clamp(d_ + dd, -hi_ / rho_, -lo_ / rho_);
  eta_ = Phi_ * eta_ + Gam_ * y;
  lam_ = Phi_ * lam_ + Gam_ * us;
  v_ = ap_ * v_ + (1.0 - ap_) * us;
  z1_ = z1;
  u_ = us;
  alpha1_ = alpha1;
  if (on_bound) raise(kProjectionActive);
  return v_;
}

RaocController::Estimates RaocController::estimates() const {
  Estimates e;
  e.theta = th_;
  e.rho = rho_;
  e.d = d_;
  e.b2 = th_[0] / pw_;
  e.b1 = th_[1] / pw_;
  e.b0 = th_[2] / pw_;
  e.a1 = th_[3] - pw_;
  e.a0 = th_[5] / pw_;
  return e;
}

Result<ControllerLti> RaocController::Linearize() const {
  using signal::Mat;
  // u = c_eta eta + c_lam lambda + c_d d + c_y y   (theta, rho frozen), y = -e (set-point 0).
  const M3 I = M3::Identity();
  const M3 A2 = A0_ * A0_, A3 = A2 * A0_;
  const Eigen::RowVector3d e2(0, 1.0 / (wo_ * wo_), 0);  // scaled coordinates (see Configure)
  const Eigen::RowVector3d c_eta = rho_ * e2 * (A3 + th_[3] * A2 + th_[4] * A0_ + th_[5] * I);
  const Eigen::RowVector3d c_lam = -rho_ * e2 * (th_[0] * A2 + th_[1] * A0_ + th_[2] * I);
  const double c_d = -rho_;
  const double c_y = rho_ * th_[3] - kgain_;
  const double T = dt();
  // State s = [eta(3), lambda(3), d, V]; input y.
  Mat A = Mat::Zero(8, 8), By = Mat::Zero(8, 1), C = Mat::Zero(1, 8), Dy = Mat::Zero(1, 1);
  Eigen::Matrix<double, 1, 8> U;  // u as a row over the state
  U << c_eta, c_lam, c_d, 0.0;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) {
      A(i, j) = Phi_(i, j);
      A(3 + i, 3 + j) = Phi_(i, j);
    }
  for (int i = 0; i < 3; ++i) {
    By(i, 0) = Gam_(i);
    for (int j = 0; j < 8; ++j) A(3 + i, j) += Gam_(i) * U(j);
    By(3 + i, 0) = Gam_(i) * c_y;
  }
  A(6, 6) = 1.0;
  By(6, 0) = T * p_.gamma_d;
  for (int j = 0; j < 8; ++j) A(7, j) = (1.0 - ap_) * U(j);
  A(7, 7) += ap_;
  By(7, 0) = (1.0 - ap_) * c_y;
  for (int j = 0; j < 8; ++j) C(0, j) = A(7, j);
  Dy(0, 0) = By(7, 0);
  return MakeLti(A, -By, C, -Dy, T);
}

std::vector<std::pair<std::string, double>> RaocController::Internals() const {
  const Estimates e = estimates();
  return {{"z1_V", z1_},
          {"u_V", u_},
          {"command_V", v_},
          {"alpha1", alpha1_},
          {"d_hat", d_},
          {"rho_hat", rho_},
          {"integral_share_V", -rho_ * d_},
          {"b2_hat", e.b2},
          {"b1_hat", e.b1},
          {"b0_hat", e.b0},
          {"a1_hat", e.a1},
          {"a0_hat", e.a0},
          {"theta0_hat", th_[0]},
          {"theta1_hat", th_[1]},
          {"theta2_hat", th_[2]},
          {"theta3_hat", th_[3]},
          {"theta4_hat", th_[4]},
          {"theta5_hat", th_[5]},
          {"damping_gain", kgain_}};
}

std::unique_ptr<Controller> NewRaocController() { return std::make_unique<RaocController>(); }

}  // namespace afm::control
