#include "afm/physics/cantilever.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"

namespace afm::physics {
namespace {

Status Bad(const std::string& field, double value, const std::string& range) {
  return Status::InvalidArgument("cantilever: " + field + " = " + FormatNumber(value) + " out of range " + range);
}

// Gauss-Legendre nodes/weights on [-1, 1] (Newton on P_n).
void GaussLegendre(int n, std::vector<double>& x, std::vector<double>& w) {
  x.assign(n, 0.0);
  w.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    double z = std::cos(kPi * (i + 0.75) / (n + 0.5));
    for (int it = 0; it < 100; ++it) {
      double p0 = 1.0, p1 = z;
      for (int k = 2; k <= n; ++k) {
        const double p2 = ((2.0 * k - 1.0) * z * p1 - (k - 1.0) * p0) / k;
        p0 = p1;
        p1 = p2;
      }
      const double dp = n * (z * p1 - p0) / (z * z - 1.0);
      const double dz = p1 / dp;
      z -= dz;
      if (std::fabs(dz) < 1e-16) {
        x[i] = z;
        w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
        break;
      }
      x[i] = z;
      w[i] = 2.0 / ((1.0 - z * z) * dp * dp);
    }
  }
}

// int_0^1 f(xi) dxi, composite Gauss-Legendre (accurate for modes up to ~50).
struct GaussRule {
  std::vector<double> x, w;
  GaussRule() { GaussLegendre(12, x, w); }
};
const GaussRule& Rule12() {
  static const GaussRule r;
  return r;
}

template <typename F>
double Integrate01(F f) {
  const std::vector<double>& gx = Rule12().x;
  const std::vector<double>& gw = Rule12().w;
  const int panels = 96;
  double s = 0.0;
  for (int p = 0; p < panels; ++p) {
    const double a = static_cast<double>(p) / panels, h = 1.0 / panels;
    for (size_t k = 0; k < gx.size(); ++k) s += 0.5 * h * gw[k] * f(a + 0.5 * h * (gx[k] + 1.0));
  }
  return s;
}

}  // namespace

double EulerBernoulliRoot(int n) {
  if (n < 1) return 0.0 / 0.0;
  double lo = (n - 1) * kPi, hi = n * kPi;
  auto f = [](double x) { return std::cos(x) + 1.0 / std::cosh(x); };
  double flo = f(lo);
  for (int it = 0; it < 200 && hi - lo > 1e-15 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    const double fm = f(mid);
    if ((fm > 0) == (flo > 0)) {
      lo = mid;
      flo = fm;
    } else {
      hi = mid;
    }
  }
  return 0.5 * (lo + hi);
}

// phi(y) = cos y - sigma sin y - [cosh y - sigma sinh y], sigma = (cos bl + cosh bl)/(sin bl + sinh bl)
// rewritten with eps = 1 - sigma = (sin bl - cos bl - e^-bl) / (sin bl + sinh bl):
//   cosh y - sigma sinh y = e^-y + eps sinh y,
//   eps sinh y = num (e^{y - bl} - e^{-y - bl}) / den,  den = 1 - e^{-2 bl} + 2 sin(bl) e^{-bl}.
ClampedFreeMode::ClampedFreeMode(double beta_l) : bl_(beta_l) {
  const double e = std::exp(-bl_);
  num_ = std::sin(bl_) - std::cos(bl_) - e;
  den_ = 1.0 - e * e + 2.0 * std::sin(bl_) * e;
  sigma_ = 1.0 - num_ * 2.0 * e / den_;
  norm_ = 1.0;
  norm_ = Raw(1.0, 0);
}

double ClampedFreeMode::Raw(double xi, int d) const {
  const double y = bl_ * xi;
  const double c = std::cos(y), s = std::sin(y), em = std::exp(-y);
  const double ep = std::exp(y - bl_), en = std::exp(-y - bl_);
  const double sh = num_ * (ep - en) / den_;  // eps sinh y
  const double ch = num_ * (ep + en) / den_;  // eps cosh y
  double v = 0.0;
  switch (d) {
    case 0:
      v = c - sigma_ * s - em - sh;
      break;
    case 1:
      v = bl_ * (-s - sigma_ * c + em - ch);
      break;
    case 2:
      v = bl_ * bl_ * (-c + sigma_ * s - em - sh);
      break;
    default:
      v = bl_ * bl_ * bl_ * (s + sigma_ * c + em - ch);
      break;
  }
  return v / norm_;
}

double ClampedFreeMode::Phi(double xi) const { return Raw(xi, 0); }
double ClampedFreeMode::dPhi(double xi) const { return Raw(xi, 1); }
double ClampedFreeMode::d2Phi(double xi) const { return Raw(xi, 2); }
double ClampedFreeMode::d3Phi(double xi) const { return Raw(xi, 3); }

// ---------------------------------------------------------------------------------------------
Status CantileverParams::Validate() const {
  if (!(length_m > 1e-6 && length_m < 1e-2)) return Bad("length_m", length_m, "(1e-6, 1e-2) m");
  if (!(width_m > 1e-7 && width_m < 1e-3)) return Bad("width_m", width_m, "(1e-7, 1e-3) m");
  if (!(thickness_m > 1e-8 && thickness_m < 1e-4)) return Bad("thickness_m", thickness_m, "(1e-8, 1e-4) m");
  if (!(thickness_m <= width_m)) return Bad("thickness_m", thickness_m, "(0, width_m] (t <= w)");
  if (!(youngs_modulus_pa > 1e8 && youngs_modulus_pa < 1e12)) return Bad("youngs_modulus_pa", youngs_modulus_pa, "(1e8, 1e12) Pa");
  if (!(density_kg_m3 > 100 && density_kg_m3 < 30000)) return Bad("density_kg_m3", density_kg_m3, "(100, 30000) kg/m^3");
  if (!(poisson >= 0 && poisson < 0.5)) return Bad("poisson", poisson, "[0, 0.5)");
  const bool gf = given_f1_hz != 0.0, gk = given_stiffness_n_per_m != 0.0;
  if (gf != gk)
    return Status::InvalidArgument(std::string("cantilever: ") + (gf ? "given_stiffness_n_per_m" : "given_f1_hz") +
                                   " must be given together with " + (gf ? "given_f1_hz" : "given_stiffness_n_per_m") +
                                   " (both > 0, or both 0)");
  if (gf && !(given_f1_hz > 1 && given_f1_hz < 1e8)) return Bad("given_f1_hz", given_f1_hz, "(1, 1e8) Hz, or 0");
  if (gk && !(given_stiffness_n_per_m > 1e-6 && given_stiffness_n_per_m < 1e4))
    return Bad("given_stiffness_n_per_m", given_stiffness_n_per_m, "(1e-6, 1e4) N/m, or 0");
  if (!(probe_length_m >= 0 && probe_length_m <= 1e-3)) return Bad("probe_length_m", probe_length_m, "[0, 1e-3] m");
  if (!(probe_position > 0 && probe_position <= 1)) return Bad("probe_position", probe_position, "(0, 1] (fraction of L)");
  if (!(spot_position > 0 && spot_position <= 1)) return Bad("spot_position", spot_position, "(0, 1] (fraction of L)");
  if (!(modes >= 1 && modes <= 50)) return Bad("modes", modes, "[1, 50]");
  if (!(torsion_modes >= 0 && torsion_modes <= 20)) return Bad("torsion_modes", torsion_modes, "[0, 20]");
  if (!(torsion_zeta >= 0 && torsion_zeta <= 2)) return Bad("torsion_zeta", torsion_zeta, "[0, 2]");
  if (!(std::fabs(twist_coupling) <= 100)) return Bad("twist_coupling", twist_coupling, "[-100, 100]");
  if (!(damping.air_zeta1 >= 0 && damping.air_zeta1 <= 2)) return Bad("damping.air_zeta1", damping.air_zeta1, "[0, 2]");
  if (!(damping.material_zeta1 >= 0 && damping.material_zeta1 <= 0.1))
    return Bad("damping.material_zeta1", damping.material_zeta1, "[0, 0.1]");
  if (!(damping.contact_n_s_per_m >= 0 && damping.contact_n_s_per_m <= 1))
    return Bad("damping.contact_n_s_per_m", damping.contact_n_s_per_m, "[0, 1] N s/m");
  if (!damping.zeta.empty() && static_cast<int>(damping.zeta.size()) != modes)
    return Status::InvalidArgument("cantilever: damping.zeta has " + std::to_string(damping.zeta.size()) +
                                   " entries, needs modes = " + std::to_string(modes) + " (or none)");
  for (size_t i = 0; i < damping.zeta.size(); ++i)
    if (!(damping.zeta[i] >= 0 && damping.zeta[i] <= 2)) return Bad("damping.zeta[" + std::to_string(i) + "]", damping.zeta[i], "[0, 2]");
  return Status::Ok();
}

namespace {
// The built-in cantilevers: each one the Appendix A defaults with its own changes.
struct BuiltIn {
  const char* name;
  void (*change)(CantileverParams& p);
};

void SetBeam(CantileverParams& p, double length_m, double width_m, double thickness_m) {
  p.length_m = length_m;
  p.width_m = width_m;
  p.thickness_m = thickness_m;
}

const BuiltIn kBuiltIns[] = {
    {"appendix_a", [](CantileverParams&) {}},
    {"appendix_a_plain", [](CantileverParams& p) { p.convention = ModulusConvention::kPlain; }},
    {"b", [](CantileverParams& p) { SetBeam(p, 450e-6, 50e-6, 2e-6); }},
    {"intro_si3n4",
     [](CantileverParams& p) {
       SetBeam(p, 200e-6, 20e-6, 0.6e-6);
       p.youngs_modulus_pa = 250e9;
       p.density_kg_m3 = 3100;
       p.poisson = 0.25;
       p.given_f1_hz = 13e3;
       p.given_stiffness_n_per_m = 0.2;
     }},
    {"piezoresistive_ch3", [](CantileverParams& p) { SetBeam(p, 600e-6, 50e-6, 0.2e-6); }},
};
}  // namespace

std::vector<std::string> BuiltInCantileverNames() {
  std::vector<std::string> names;
  for (const BuiltIn& b : kBuiltIns) names.push_back(b.name);
  return names;
}

Result<CantileverParams> BuiltInCantilever(const std::string& name) {
  for (const BuiltIn& b : kBuiltIns) {
    if (name != b.name) continue;
    CantileverParams p;  // defaults are the Appendix A cantilever
    p.name = name;
    b.change(p);
    return p;
  }
  std::string all;
  for (const auto& n : BuiltInCantileverNames()) all += (all.empty() ? "" : ", ") + n;
  return Status::InvalidArgument("cantilever: unknown built-in \"" + name + "\" (one of " + all + ")");
}

Result<CantileverParams> CantileverParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  CantileverParams p;
  if (r.has("builtin")) {
    auto b = BuiltInCantilever(r.string("builtin"));
    if (!b.ok()) {
      r.fail("builtin", b.message());
      return r.status();
    }
    p = *b;
  }
  p.name = r.string_or("name", p.name);
  p.length_m = r.number_or("length_um", p.length_m * 1e6, 1, 1e4) * 1e-6;
  p.width_m = r.number_or("width_um", p.width_m * 1e6, 0.1, 1e3) * 1e-6;
  p.thickness_m = r.number_or("thickness_um", p.thickness_m * 1e6, 0.01, 100) * 1e-6;
  p.youngs_modulus_pa = r.number_or("youngs_modulus_gpa", p.youngs_modulus_pa * 1e-9, 0.1, 1000) * 1e9;
  p.density_kg_m3 = r.number_or("density_kg_m3", p.density_kg_m3, 100, 30000);
  p.poisson = r.number_or("poisson", p.poisson, 0, 0.4999);
  const std::string conv = r.choice_or("modulus", p.convention == ModulusConvention::kPlate ? "plate" : "plain", {"plate", "plain"});
  p.convention = conv == "plain" ? ModulusConvention::kPlain : ModulusConvention::kPlate;
  p.given_f1_hz = r.number_or("given_f1_hz", p.given_f1_hz, 0, 1e8);
  p.given_stiffness_n_per_m = r.number_or("given_stiffness_n_per_m", p.given_stiffness_n_per_m, 0, 1e4);
  p.probe_length_m = r.number_or("probe_length_um", p.probe_length_m * 1e6, 0, 1000) * 1e-6;
  p.probe_position = r.number_or("probe_position", p.probe_position, 1e-6, 1);
  p.spot_position = r.number_or("spot_position", p.spot_position, 1e-6, 1);
  p.modes = r.integer_or("modes", p.modes, 1, 50);
  p.torsion_modes = r.integer_or("torsion_modes", p.torsion_modes, 0, 20);
  p.torsion_zeta = r.number_or("torsion_zeta", p.torsion_zeta, 0, 2);
  p.twist_coupling = r.number_or("twist_coupling", p.twist_coupling, -100, 100);
  if (const Json* d = r.object("damping", false)) {
    JsonReader dr(*d, r.path_of("damping"));
    p.damping.air_zeta1 = dr.number_or("air_zeta1", p.damping.air_zeta1, 0, 2);
    p.damping.material_zeta1 = dr.number_or("material_zeta1", p.damping.material_zeta1, 0, 0.1);
    p.damping.contact_n_s_per_m = dr.number_or("contact_n_s_per_m", p.damping.contact_n_s_per_m, 0, 1);
    if (dr.has("zeta")) p.damping.zeta = dr.numbers_or("zeta", 0, 2);
    dr.reject_unknown();
    r.merge(dr.status());
  }
  return FinishFromJson(r, std::move(p), path);
}

// ---------------------------------------------------------------------------------------------
Result<Cantilever> Cantilever::Create(const CantileverParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  Cantilever c;
  c.p_ = p;
  const double L = p.length_m, w = p.width_m, t = p.thickness_m;
  const double xp = p.probe_position * L;
  c.i_ = w * t * t * t / 12.0;
  const double b1 = EulerBernoulliRoot(1);
  if (p.given_f1_hz > 0) {
    c.ei_ = p.given_stiffness_n_per_m * xp * xp * xp / 3.0;
    const double w1 = TwoPi(p.given_f1_hz);
    c.rho_a_ = std::pow(b1, 4) * c.ei_ / (w1 * w1 * std::pow(L, 4));
  } else {
    const double e = p.convention == ModulusConvention::kPlate ? p.youngs_modulus_pa / (1.0 - p.poisson * p.poisson) : p.youngs_modulus_pa;
    c.ei_ = e * c.i_;
    c.rho_a_ = p.density_kg_m3 * w * t;
  }
  const double r = t / w;
  c.jt_ = w * t * t * t * (1.0 / 3.0 - 0.21 * r * (1.0 - std::pow(r, 4) / 12.0));
  c.ip_ = w * t * (w * w + t * t) / 12.0;

  const double base_w = std::sqrt(c.ei_ / (c.rho_a_ * std::pow(L, 4)));
  c.shapes_.clear();
  c.modes_.clear();
  for (int i = 1; i <= p.modes; ++i) {
    ClampedFreeMode sh(EulerBernoulliRoot(i));
    FlexuralMode m;
    m.beta_l = sh.beta_l();
    m.omega_rad_s = m.beta_l * m.beta_l * base_w;
    m.f_hz = m.omega_rad_s / (2.0 * kPi);
    m.int_phi2 = Integrate01([&](double x) {
      const double v = sh.Phi(x);
      return v * v;
    });
    m.int_phi = Integrate01([&](double x) { return sh.Phi(x); });
    m.int_phi_xi = Integrate01([&](double x) { return sh.Phi(x) * x; });
    m.modal_mass_kg = c.rho_a_ * L * m.int_phi2;
    m.modal_stiffness_n_per_m = m.modal_mass_kg * m.omega_rad_s * m.omega_rad_s;
    m.phi_probe = sh.Phi(p.probe_position);
    m.slope_spot_per_m = sh.dPhi(p.spot_position) / L;
    c.shapes_.push_back(sh);
    c.modes_.push_back(m);
  }
  // Damping coefficients: b_a = 2 zeta_a1 rho A w_1 (uniform viscous), c_m = 2 zeta_m1 / w_1.
  const double w1 = c.modes_[0].omega_rad_s;
  if (p.damping.zeta.empty()) {
    c.b_air_ = 2.0 * p.damping.air_zeta1 * c.rho_a_ * w1;
    c.c_mat_ = 2.0 * p.damping.material_zeta1 / w1;
  }
  const signal::Mat C = c.DampingMatrix();
  for (int i = 0; i < p.modes; ++i) c.modes_[i].zeta = C(i, i) / (2.0 * c.modes_[i].modal_mass_kg * c.modes_[i].omega_rad_s);
  return c;
}

double Cantilever::static_stiffness_n_per_m() const {
  const double xp = p_.probe_position * p_.length_m;
  return 3.0 * ei_ / (xp * xp * xp);
}

double Cantilever::StaticSlopePerDeflection() const {
  // Point load F at x_p: w(x_p) = F x_p^3 / (3 EI); w'(x) = F (x_p x - x^2/2) / EI for x <= x_p,
  // F x_p^2 / (2 EI) beyond.
  const double xp = p_.probe_position * p_.length_m, xs = p_.spot_position * p_.length_m;
  const double slope = xs <= xp ? (xp * xs - 0.5 * xs * xs) : 0.5 * xp * xp;
  return 3.0 * slope / (xp * xp * xp);
}

double Cantilever::ModalSlopePerDeflection(int i) const { return modes_[i].slope_spot_per_m / modes_[i].phi_probe; }

double Cantilever::ModalStaticCompliance() const {
  double s = 0.0;
  for (const auto& m : modes_) s += m.phi_probe * m.phi_probe / m.modal_stiffness_n_per_m;
  return s;
}

double Cantilever::shear_modulus_pa() const { return p_.youngs_modulus_pa / (2.0 * (1.0 + p_.poisson)); }

double Cantilever::twist_stiffness_n_m_per_rad() const { return shear_modulus_pa() * jt_ / p_.length_m; }

TorsionalMode Cantilever::Torsion(int n) const {
  TorsionalMode t;
  const double L = p_.length_m;
  t.omega_rad_s = (2.0 * n - 1.0) * kPi / (2.0 * L) * std::sqrt(shear_modulus_pa() * jt_ / (p_.density_kg_m3 * ip_));
  t.f_hz = t.omega_rad_s / (2.0 * kPi);
  t.modal_inertia_kg_m2 = p_.density_kg_m3 * ip_ * L / 2.0;
  t.modal_stiffness_n_m_per_rad = t.modal_inertia_kg_m2 * t.omega_rad_s * t.omega_rad_s;
  return t;
}

FrictionMoments Cantilever::MomentsFromFriction(double f_along_n, double f_across_n) const {
  const double arm = p_.probe_length_m + 0.5 * p_.thickness_m;
  return {arm * f_along_n, arm * f_across_n};
}

signal::Mat Cantilever::DampingMatrix() const {
  const int n = modes();
  const double L = p_.length_m;
  signal::Mat C = signal::Mat::Zero(n, n);
  for (int i = 0; i < n; ++i) {
    const auto& m = modes_[i];
    if (!p_.damping.zeta.empty()) {
      C(i, i) += 2.0 * p_.damping.zeta[i] * m.modal_mass_kg * m.omega_rad_s;
    } else {
      // Off-diagonal air terms vanish by orthogonality of the modes.
      C(i, i) += b_air_ * L * m.int_phi2 + c_mat_ * m.modal_stiffness_n_per_m;
    }
    for (int j = 0; j < n; ++j) C(i, j) += p_.damping.contact_n_s_per_m * m.phi_probe * modes_[j].phi_probe;
  }
  return C;
}

// Realisation with base displacements r = [u_b, th_b] as inputs (see the header):
//   q = xi + G r,  G = -M^-1 Mb;   xi' = eta + H r,  H = -M^-1 (Cb + C G);
//   M eta' = -C eta - K xi - (C H + K G) r + Bf f,
// which reproduces M q'' + C q' + K q = Bf f - Cb r' - Mb r'' exactly.
signal::StateSpace Cantilever::StateSpace() const {
  using signal::Mat;
  const int n = modes(), nt = p_.torsion_modes;
  const int ns = 2 * n + 2 * nt, ni = 5 + n, no = 4;
  const double L = p_.length_m, xp = p_.probe_position * L;
  Mat Minv = Mat::Zero(n, n), K = Mat::Zero(n, n);
  Mat Mb(n, 2), Cb(n, 2), Bf = Mat::Zero(n, ni);
  for (int i = 0; i < n; ++i) {
    const auto& m = modes_[i];
    Minv(i, i) = 1.0 / m.modal_mass_kg;
    K(i, i) = m.modal_stiffness_n_per_m;
    Mb(i, 0) = rho_a_ * L * m.int_phi;
    Mb(i, 1) = rho_a_ * L * L * m.int_phi_xi;
    const double air = p_.damping.zeta.empty() ? b_air_ : 0.0;
    Cb(i, 0) = air * L * m.int_phi + p_.damping.contact_n_s_per_m * m.phi_probe;
    Cb(i, 1) = air * L * L * m.int_phi_xi + p_.damping.contact_n_s_per_m * m.phi_probe * xp;
    Bf(i, cantilever_io::kForce) = m.phi_probe;
    Bf(i, cantilever_io::kBendingMoment) = shapes_[i].dPhi(p_.probe_position) / L;
    Bf(i, cantilever_io::kModalForce0 + i) = 1.0;
  }
  const Mat C = DampingMatrix();
  const Mat G = -Minv * Mb;
  const Mat H = -Minv * (Cb + C * G);
  const Mat R = -Minv * (C * H + K * G);  // eta' contribution per unit r

  signal::StateSpace ss;
  ss.A = Mat::Zero(ns, ns);
  ss.B = Mat::Zero(ns, ni);
  ss.C = Mat::Zero(no, ns);
  ss.D = Mat::Zero(no, ni);
  const int rcol[2] = {cantilever_io::kBaseDisplacement, cantilever_io::kBaseRotation};
  ss.A.block(0, n, n, n) = Mat::Identity(n, n);
  ss.A.block(n, 0, n, n) = -Minv * K;
  ss.A.block(n, n, n, n) = -Minv * C;
  ss.B.block(n, 0, n, ni) = Minv * Bf;
  for (int c = 0; c < 2; ++c) {
    ss.B.block(0, rcol[c], n, 1) = H.col(c);
    ss.B.block(n, rcol[c], n, 1) = R.col(c);
  }
  // Outputs: w(x_p) = phi_p^T q, w'(x_s) = s^T q with q = xi + G r.
  for (int i = 0; i < n; ++i) {
    const double ph = modes_[i].phi_probe, sl = modes_[i].slope_spot_per_m;
    ss.C(cantilever_io::kDeflection, i) = ph;
    ss.C(cantilever_io::kSlope, i) = sl;
    ss.C(cantilever_io::kPsdSlope, i) = -sl;
    for (int c = 0; c < 2; ++c) {
      ss.D(cantilever_io::kDeflection, rcol[c]) += ph * G(i, c);
      ss.D(cantilever_io::kSlope, rcol[c]) += sl * G(i, c);
      ss.D(cantilever_io::kPsdSlope, rcol[c]) -= sl * G(i, c);
    }
  }
  // Torsion.
  const double kxc = p_.twist_coupling;
  if (nt == 0) {
    const double xs = p_.spot_position * L;
    const double comp = std::min(xs, xp) / (shear_modulus_pa() * jt_);
    ss.D(cantilever_io::kTwist, cantilever_io::kTwistingMoment) = comp;
    ss.D(cantilever_io::kPsdSlope, cantilever_io::kTwistingMoment) = kxc * comp;
  } else {
    for (int k = 0; k < nt; ++k) {
      const TorsionalMode tm = Torsion(k + 1);
      const double a = (2.0 * (k + 1) - 1.0) * kPi / 2.0;
      const double norm = std::sin(a);  // psi(1) = +-1
      const double psi_p = std::sin(a * p_.probe_position) / norm;
      const double psi_s = std::sin(a * p_.spot_position) / norm;
      const int ia = 2 * n + k, ir = 2 * n + nt + k;
      ss.A(ia, ir) = 1.0;
      ss.A(ir, ia) = -tm.omega_rad_s * tm.omega_rad_s;
      ss.A(ir, ir) = -2.0 * p_.torsion_zeta * tm.omega_rad_s;
      ss.B(ir, cantilever_io::kTwistingMoment) = psi_p / tm.modal_inertia_kg_m2;
      ss.C(cantilever_io::kTwist, ia) = psi_s;
      ss.C(cantilever_io::kPsdSlope, ia) = kxc * psi_s;
    }
  }
  return ss;
}

double Cantilever::ThermalDeflectionRms(double temperature_k, double k_extra_n_per_m) const {
  return std::sqrt(kBoltzmann * temperature_k / (static_stiffness_n_per_m() + k_extra_n_per_m));
}

double Cantilever::ModeThermalRms(int i, double temperature_k) const {
  return std::fabs(modes_[i].phi_probe) * std::sqrt(kBoltzmann * temperature_k / modes_[i].modal_stiffness_n_per_m);
}

}  // namespace afm::physics
