// Probe-sample forces: Maugis-Dugdale solution, tabulated force law, quasi-static force curve.
// Equations: see contact.hpp (thesis 2.2, eq. 2.6-2.11).
#include "afm/physics/contact.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "afm/core/units.hpp"

namespace afm::physics {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

std::string Num(double x) {
  std::ostringstream os;
  os << x;
  return os.str();
}

Status FieldError(const std::string& field, double value, const std::string& allowed) {
  return Status::InvalidArgument(field + ": value " + Num(value) + " out of range " + allowed);
}

// ---- Functions of t = sqrt(m^2 - 1) (arcsec m = atan t) -------------------------------------
// g1 = sqrt(m^2-1) + (m^2-2) arcsec m = t + (t^2-1) atan t
//    = sum_{n>=1} (-1)^(n-1) 4n t^(2n+1) / (4n^2-1)        (series for small t)
// g2 = sqrt(m^2-1) arcsec m - m + 1 = t atan t - t^2 / (1 + sqrt(1+t^2))
// h  = sqrt(m^2-1) + m^2 arcsec m = t + (1+t^2) atan t
struct TFuncs {
  double g1, g1p, g2, g2p, h, hp;
};

inline double G1(double t, double at) {
  if (t < 0.3) {
    const double t2 = t * t;
    double term = t * t2;  // t^(2n+1), n = 1
    double sum = 0.0;
    for (int n = 1; n <= 20; ++n) {
      const double c = 4.0 * n / (4.0 * n * n - 1.0);
      sum += (n % 2 == 1 ? c : -c) * term;
      term *= t2;
    }
    return sum;
  }
  return t + (t * t - 1.0) * at;
}

inline TFuncs Funcs(double t) {
  TFuncs f;
  const double at = std::atan(t);
  const double t2 = t * t;
  const double r = std::sqrt(1.0 + t2);
  f.g1 = G1(t, at);
  f.g1p = 2.0 * t * at + 2.0 * t2 / (1.0 + t2);
  f.g2 = t * at - t2 / (1.0 + r);
  f.g2p = at + t / (1.0 + t2) - t / r;
  f.h = t + (1.0 + t2) * at;
  f.hp = 2.0 + 2.0 * t * at;
  return f;
}

// C = lim_{A->0} m A: (lambda pi/4) C^2 + (2 lambda^2/3)(pi-2) C = 1 (thesis eq. 2.10-2.11),
// written without cancellation for large lambda.
double ContactC(double lambda) {
  const double b = 2.0 * lambda * lambda * (kPi - 2.0);
  const double s = std::sqrt(4.0 * std::pow(lambda, 4) * (kPi - 2.0) * (kPi - 2.0) + 9.0 * kPi * lambda);
  return 6.0 / (s + b);
}

// Root t > 0 of f(t) = alpha g1(t) + beta g2(t) - 1 (strictly increasing, f(0) = -1).
double SolveT(double lambda, double A) {
  const double alpha = 0.5 * lambda * A * A;
  const double beta = 4.0 * lambda * lambda * A / 3.0;
  auto f = [&](double t, double* dfdt) {
    const TFuncs g = Funcs(t);
    *dfdt = alpha * g.g1p + beta * g.g2p;
    return alpha * g.g1 + beta * g.g2 - 1.0;
  };
  // Guess from the large-t asymptote alpha (pi/2) t^2 + beta (pi/2 - 1) t = 1.
  const double qa = alpha * kPi / 2.0, qb = beta * (kPi / 2.0 - 1.0);
  double t = 2.0 / (qb + std::sqrt(qb * qb + 4.0 * qa));
  double d;
  double lo = 0.0, hi = kInf;
  double fv = f(t, &d);
  if (fv > 0) {
    hi = t;
    for (int i = 0; i < 2000 && fv > 0; ++i) {
      t *= 0.25;
      fv = f(t, &d);
      if (fv > 0) hi = t;
    }
    lo = t;
  } else {
    lo = t;
    for (int i = 0; i < 2000 && fv <= 0; ++i) {
      t *= 4.0;
      fv = f(t, &d);
      if (fv <= 0) lo = t;
    }
    hi = t;
  }
  // Safeguarded Newton inside [lo, hi].
  t = 0.5 * (lo + hi);
  for (int it = 0; it < 200; ++it) {
    fv = f(t, &d);
    if (fv == 0.0) return t;
    if (fv < 0)
      lo = t;
    else
      hi = t;
    double tn = t - fv / d;
    if (!(tn > lo && tn < hi)) tn = (lo > 0) ? std::sqrt(lo * hi) : 0.5 * (lo + hi);
    if (std::abs(tn - t) <= 1e-15 * t) return tn;
    t = tn;
    if (hi - lo <= 1e-15 * hi) break;
  }
  return t;
}

// Root of a function with f(lo) <= 0 <= f(hi), by bisection to relative width 1e-15.
template <typename F>
double Bisect(F f, double lo, double hi) {
  for (int it = 0; it < 300; ++it) {
    const double mid = 0.5 * (lo + hi);
    if (mid <= lo || mid >= hi) break;
    if (f(mid) <= 0)
      lo = mid;
    else
      hi = mid;
    if (hi - lo <= 1e-15 * std::max(1.0, std::abs(hi))) break;
  }
  return 0.5 * (lo + hi);
}

// Root of increasing fd(x) -> (value - target, derivative) in [lo, hi] by safeguarded Newton.
template <typename F>
double SolveIncreasing(F fd, double lo, double hi, double x0) {
  double x = (x0 > lo && x0 < hi) ? x0 : 0.5 * (lo + hi);
  for (int it = 0; it < 300; ++it) {
    double d;
    const double v = fd(x, &d);
    if (v == 0.0) return x;
    if (v < 0)
      lo = x;
    else
      hi = x;
    double xn = (d > 0) ? x - v / d : 0.5 * (lo + hi);
    if (!(xn > lo && xn < hi)) xn = 0.5 * (lo + hi);
    if (std::abs(xn - x) <= 1e-15 * std::max(std::abs(x), 1e-300) || hi - lo <= 1e-15 * std::abs(hi)) return xn;
    x = xn;
  }
  return x;
}

// Stable-branch radius with D(A) = target, A >= A_lo (D increasing there), guess A0.
double StableRadius(double lambda, double A_lo, double target, double A0) {
  double A_hi = std::max({2.0 * A_lo, std::sqrt(std::max(target, 0.0)) + 2.0, A0 * 1.5});
  for (int i = 0; i < 200 && MaugisDugdale::SolveNd(lambda, A_hi).D < target; ++i) A_hi *= 2.0;
  auto fd = [&](double A, double* d) {
    const MdPoint p = MaugisDugdale::SolveNd(lambda, A);
    *d = p.dD_dA;
    return p.D - target;
  };
  return SolveIncreasing(fd, A_lo, A_hi, A0);
}

}  // namespace

// =============================================================================================
// MaugisDugdaleParams

MaugisDugdaleParams MaugisDugdaleParams::SoftGlass() {
  MaugisDugdaleParams p;
  p.sample_modulus_pa = 60e6;
  return p;
}

MaugisDugdaleParams MaugisDugdaleParams::Pdms() {
  MaugisDugdaleParams p;
  p.sample_modulus_pa = 2.5e6;
  return p;
}

double MaugisDugdaleParams::ReducedRadius() const { return 1.0 / (1.0 / tip_radius_m + 1.0 / sample_radius_m); }

double MaugisDugdaleParams::ReducedModulus() const {
  return 1.0 / ((1.0 - tip_poisson * tip_poisson) / tip_modulus_pa + (1.0 - sample_poisson * sample_poisson) / sample_modulus_pa);
}

double MaugisDugdaleParams::Lambda() const {
  const double R = ReducedRadius(), k = K();
  return 2.0 * dugdale_stress_pa * std::cbrt(R / (kPi * work_of_adhesion_j_per_m2 * k * k));
}

Status MaugisDugdaleParams::ValidateElastic() const {
  if (!(tip_radius_m > 0 && tip_radius_m <= 1e-3)) return FieldError("tip_radius_m", tip_radius_m, "(0, 1e-3] m");
  if (!(sample_radius_m > 0)) return FieldError("sample_radius_m", sample_radius_m, "(0, inf] m (inf = flat)");
  if (!(tip_modulus_pa > 0)) return FieldError("tip_modulus_pa", tip_modulus_pa, "(0, inf] Pa");
  if (!(sample_modulus_pa > 0)) return FieldError("sample_modulus_pa", sample_modulus_pa, "(0, inf] Pa");
  if (std::isinf(tip_modulus_pa) && std::isinf(sample_modulus_pa))
    return Status::InvalidArgument(
        "sample_modulus_pa: tip_modulus_pa and sample_modulus_pa cannot both be "
        "infinite (rigid-rigid contact)");
  if (!(tip_poisson > -1.0 && tip_poisson <= 0.5)) return FieldError("tip_poisson", tip_poisson, "(-1, 0.5]");
  if (!(sample_poisson > -1.0 && sample_poisson <= 0.5)) return FieldError("sample_poisson", sample_poisson, "(-1, 0.5]");
  return Status::Ok();
}

Status MaugisDugdaleParams::Validate() const {
  AFM_RETURN_IF_ERROR(ValidateElastic());
  if (!(work_of_adhesion_j_per_m2 > 0 && work_of_adhesion_j_per_m2 <= 10))
    return FieldError("work_of_adhesion_j_per_m2", work_of_adhesion_j_per_m2, "(0, 10] J/m^2");
  if (!(dugdale_stress_pa > 0 && dugdale_stress_pa <= 1e12)) return FieldError("dugdale_stress_pa", dugdale_stress_pa, "(0, 1e12] Pa");
  if (!(hamaker_j > 0 && hamaker_j <= 1e-16)) return FieldError("hamaker_j", hamaker_j, "(0, 1e-16] J");
  const double lam = Lambda();
  if (!(lam >= MaugisDugdale::kMinLambda && lam <= MaugisDugdale::kMaxLambda))
    return Status::InvalidArgument("dugdale_stress_pa: gives lambda = " + Num(lam) + ", outside the solved range [" +
                                   Num(MaugisDugdale::kMinLambda) + ", " + Num(MaugisDugdale::kMaxLambda) +
                                   "] (lambda = 2 sigma0 (R/(pi w K^2))^(1/3))");
  return Status::Ok();
}

MaugisDugdaleParams MaugisDugdaleParams::Read(JsonReader& r) {
  MaugisDugdaleParams p;
  p.tip_radius_m = r.number_or("tip_radius_m", p.tip_radius_m, 1e-12, 1e-3);
  p.sample_radius_m = r.number_or("sample_radius_m", p.sample_radius_m, 1e-12, 1e300);
  p.tip_modulus_pa = r.number_or("tip_modulus_pa", p.tip_modulus_pa, 1e3, 1e300);
  p.sample_modulus_pa = r.number_or("sample_modulus_pa", p.sample_modulus_pa, 1e3, 1e300);
  p.tip_poisson = r.number_or("tip_poisson", p.tip_poisson, -0.999, 0.5);
  p.sample_poisson = r.number_or("sample_poisson", p.sample_poisson, -0.999, 0.5);
  p.work_of_adhesion_j_per_m2 = r.number_or("work_of_adhesion_j_per_m2", p.work_of_adhesion_j_per_m2, 0.0, 10.0);
  p.dugdale_stress_pa = r.number_or("dugdale_stress_pa", p.dugdale_stress_pa, 0.0, 1e12);
  p.hamaker_j = r.number_or("hamaker_j", p.hamaker_j, 0.0, 1e-16);
  return p;
}

Result<MaugisDugdaleParams> MaugisDugdaleParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  MaugisDugdaleParams p = Read(r);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  Status s = p.Validate();
  if (!s.ok()) return Status::Make(s.code(), path + "." + s.message());
  return p;
}

// =============================================================================================
// MaugisDugdale, non-dimensional

MdPoint MaugisDugdale::PointOfContactNd(double lambda) {
  const double C = ContactC(lambda);
  MdPoint p;
  p.A = 0.0;
  p.m = kInf;
  p.P = -lambda * kPi * C * C / 2.0;
  p.D = -4.0 / 3.0 * lambda * C;
  p.dP_dA = 0.0;
  p.dD_dA = 0.0;
  return p;
}

MdPoint MaugisDugdale::SolveNd(double lambda, double A) {
  if (!(A > 0)) return PointOfContactNd(lambda);
  const double t = SolveT(lambda, A);
  const TFuncs g = Funcs(t);
  const double alpha = 0.5 * lambda * A * A;
  const double beta = 4.0 * lambda * lambda * A / 3.0;
  const double f_t = alpha * g.g1p + beta * g.g2p;
  const double f_A = lambda * A * g.g1 + 4.0 * lambda * lambda / 3.0 * g.g2;
  const double dt_dA = -f_A / f_t;
  MdPoint p;
  p.A = A;
  p.m = std::sqrt(1.0 + t * t);
  p.P = A * A * A - lambda * A * A * g.h;
  p.D = A * A - 4.0 / 3.0 * lambda * A * t;
  p.dP_dA = 3.0 * A * A - 2.0 * lambda * A * g.h - lambda * A * A * g.hp * dt_dA;
  p.dD_dA = 2.0 * A - 4.0 / 3.0 * lambda * (t + A * dt_dA);
  return p;
}

MdKeyPoints MaugisDugdale::KeyPointsNd(double lambda) {
  MdKeyPoints kp;
  kp.lambda = lambda;
  const MdPoint c = PointOfContactNd(lambda);
  kp.contact_D = c.D;
  kp.contact_P = c.P;

  // Log grid in A; extend until both P and D increase at the top.
  constexpr int M = 400;
  const double A_lo = 1e-4;
  double A_hi = 20.0;
  for (int i = 0; i < 20; ++i) {
    const MdPoint top = SolveNd(lambda, A_hi);
    if (top.dD_dA > 0 && top.dP_dA > 0 && top.D > 0) break;
    A_hi *= 2.0;
  }
  std::vector<MdPoint> g(M + 1);
  for (int j = 0; j <= M; ++j) g[j] = SolveNd(lambda, A_lo * std::pow(A_hi / A_lo, double(j) / M));

  // Loss point: going down from the top, the first A where dD/dA stops being positive.
  kp.loss_A = 0.0;
  kp.loss_D = c.D;
  kp.loss_P = c.P;
  for (int j = M - 1; j >= 0; --j) {
    if (g[j].dD_dA <= 0) {
      const double A = Bisect([&](double a) { return SolveNd(lambda, a).dD_dA; }, g[j].A, g[j + 1].A);
      const MdPoint p = SolveNd(lambda, A);
      kp.loss_A = A;
      kp.loss_D = p.D;
      kp.loss_P = p.P;
      break;
    }
  }

  // Pull-off: global minimum of P (interior minima where dP/dA goes - to +, and the A -> 0 end).
  kp.pull_off_P = c.P;
  kp.pull_off_A = 0.0;
  kp.pull_off_D = c.D;
  for (int j = 0; j < M; ++j) {
    if (g[j].dP_dA < 0 && g[j + 1].dP_dA >= 0) {
      const double A = Bisect([&](double a) { return SolveNd(lambda, a).dP_dA; }, g[j].A, g[j + 1].A);
      const MdPoint p = SolveNd(lambda, A);
      if (p.P < kp.pull_off_P) {
        kp.pull_off_P = p.P;
        kp.pull_off_A = A;
        kp.pull_off_D = p.D;
      }
    }
  }

  // Zero deformation: D = 0 on the stable branch (D(loss_A) = loss_D < 0).
  const double A0 = StableRadius(lambda, kp.loss_A, 0.0, std::max(kp.loss_A, 1.0));
  const MdPoint z = SolveNd(lambda, A0);
  kp.zero_def_A = A0;
  kp.zero_def_P = z.P;
  kp.zero_def_ratio = z.P / kp.pull_off_P;
  return kp;
}

double MaugisDugdale::StableRadiusAtNd(double lambda, const MdKeyPoints& kp, double D) {
  if (!(D > kp.loss_D)) return kp.loss_A;
  return StableRadius(lambda, kp.loss_A, D, std::max(kp.loss_A, std::sqrt(std::max(D, 0.0))));
}

// =============================================================================================
// MaugisDugdale, dimensional

Result<MaugisDugdale> MaugisDugdale::Create(const MaugisDugdaleParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  MaugisDugdale md;
  md.p_ = p;
  const double R = p.ReducedRadius(), K = p.K(), w = p.work_of_adhesion_j_per_m2;
  md.lambda_ = p.Lambda();
  md.fs_ = kPi * w * R;
  md.as_ = std::cbrt(kPi * w * R * R / K);
  md.ds_ = md.as_ * md.as_ / R;
  md.kp_ = KeyPointsNd(md.lambda_);
  return md;
}

MdKeyPointsSi MaugisDugdale::KeyPoints() const {
  MdKeyPointsSi k;
  k.lambda = lambda_;
  k.pull_off_force_n = kp_.pull_off_P * fs_;
  k.pull_off_radius_m = kp_.pull_off_A * as_;
  k.pull_off_delta_m = kp_.pull_off_D * ds_;
  k.loss_delta_m = kp_.loss_D * ds_;
  k.loss_force_n = kp_.loss_P * fs_;
  k.loss_radius_m = kp_.loss_A * as_;
  k.contact_delta_m = kp_.contact_D * ds_;
  k.contact_force_n = kp_.contact_P * fs_;
  k.zero_def_force_n = kp_.zero_def_P * fs_;
  k.zero_def_radius_m = kp_.zero_def_A * as_;
  k.zero_def_ratio = kp_.zero_def_ratio;
  return k;
}

MaugisDugdale::Point MaugisDugdale::AtRadius(double a_m) const {
  const MdPoint q = SolveNd(lambda_, a_m / as_);
  Point p;
  p.radius_m = a_m;
  p.force_n = q.P * fs_;
  p.delta_m = q.D * ds_;
  p.dforce_dradius = q.dP_dA * fs_ / as_;
  p.ddelta_dradius = q.dD_dA * ds_ / as_;
  return p;
}

MaugisDugdale::StablePoint MaugisDugdale::StableAtDelta(double delta_m) const {
  StablePoint s;
  const double D = delta_m / ds_;
  if (D < kp_.loss_D - 1e-12 * std::abs(kp_.loss_D)) return s;
  const double A = StableRadiusAtNd(lambda_, kp_, D);
  const MdPoint q = SolveNd(lambda_, A);
  s.ok = true;
  s.force_n = q.P * fs_;
  s.radius_m = A * as_;
  if (A < 1e-4 && kp_.loss_A == 0.0) {
    // Contact-point end of a monotone branch: the gradient limit, taken at A = 1e-4.
    const MdPoint r = SolveNd(lambda_, 1e-4);
    s.dforce_ddelta = r.dP_dA / r.dD_dA * fs_ / ds_;
  } else {
    s.dforce_ddelta = q.dD_dA > 0 ? q.dP_dA / q.dD_dA * fs_ / ds_ : -kInf;
  }
  return s;
}

// =============================================================================================
// ContactLawParams

Status ContactLawParams::Validate() const {
  switch (model) {
    case ContactModel::kMaugisDugdale:
      AFM_RETURN_IF_ERROR(material.Validate());
      break;
    case ContactModel::kDmt:
      AFM_RETURN_IF_ERROR(material.ValidateElastic());
      if (!(material.work_of_adhesion_j_per_m2 > 0 && material.work_of_adhesion_j_per_m2 <= 10))
        return FieldError("work_of_adhesion_j_per_m2", material.work_of_adhesion_j_per_m2, "(0, 10] J/m^2");
      if (!(material.hamaker_j > 0 && material.hamaker_j <= 1e-16)) return FieldError("hamaker_j", material.hamaker_j, "(0, 1e-16] J");
      break;
    case ContactModel::kHertz:
      AFM_RETURN_IF_ERROR(material.ValidateElastic());
      break;
  }
  if (!(friction_g_pa >= 0 && friction_g_pa <= 1e12)) return FieldError("friction_g_pa", friction_g_pa, "[0, 1e12] N/m^2");
  if (!(table_max_force_n >= 1e-10 && table_max_force_n <= 1e-3))
    return FieldError("table_max_force_n", table_max_force_n, "[1e-10, 1e-3] N");
  if (!(table_intervals >= 64 && table_intervals <= (1 << 20))) return FieldError("table_intervals", table_intervals, "[64, 1048576]");
  return Status::Ok();
}

Result<ContactLawParams> ContactLawParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ContactLawParams p;
  const std::string m = r.choice_or("model", "maugis_dugdale", {"maugis_dugdale", "dmt", "hertz"});
  p.model = m == "dmt" ? ContactModel::kDmt : m == "hertz" ? ContactModel::kHertz : ContactModel::kMaugisDugdale;
  p.material = MaugisDugdaleParams::Read(r);
  p.friction_g_pa = r.number_or("friction_g_pa", p.friction_g_pa, 0.0, 1e12);
  p.table_max_force_n = r.number_or("table_max_force_n", p.table_max_force_n, 1e-10, 1e-3);
  p.table_intervals = r.integer_or("table_intervals", p.table_intervals, 64, 1 << 20);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  Status s = p.Validate();
  if (!s.ok()) return Status::Make(s.code(), path + "." + s.message());
  return p;
}

// =============================================================================================
// ContactLaw

Result<ContactLaw> ContactLaw::Create(const ContactLawParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  ContactLaw law;
  law.p_ = p;
  const MaugisDugdaleParams& mp = p.material;
  const double R = mp.ReducedRadius(), K = mp.K();
  law.radius_ = R;
  law.kh_ = K * std::sqrt(R);

  if (p.model == ContactModel::kHertz) {
    law.lambda_ = kInf;
    law.onset_delta_ = law.loss_delta_ = 0.0;
    law.pull_off_force_ = 0.0;
    law.f_adh_ = 0.0;
    law.hr6_ = 0.0;
    law.onset_slope_out_ = 0.0;
  } else if (p.model == ContactModel::kDmt) {
    const double w = mp.work_of_adhesion_j_per_m2;
    law.lambda_ = 0.0;
    law.f_adh_ = -2.0 * kPi * w * R;
    law.onset_delta_ = law.loss_delta_ = 0.0;
    law.pull_off_force_ = law.f_adh_;
    law.hr6_ = mp.hamaker_j * R / 6.0;
    const double d0 = std::sqrt(mp.hamaker_j / (12.0 * kPi * w));
    law.s0_ = d0;
    law.onset_slope_out_ = -2.0 * law.hr6_ / (d0 * d0 * d0);
  } else {
    Result<MaugisDugdale> mdr = MaugisDugdale::Create(mp);
    if (!mdr.ok()) return mdr.status();
    const MaugisDugdale& md = *mdr;
    const MdKeyPoints& kp = md.key_points_nd();
    const double lam = md.lambda(), fs = md.force_scale_n(), as = md.radius_scale_m(), ds = md.delta_scale_m();
    law.lambda_ = lam;
    law.onset_delta_ = kp.contact_D * ds;
    law.loss_delta_ = kp.loss_D * ds;
    const double F0 = kp.contact_P * fs;
    law.hr6_ = mp.hamaker_j * R / 6.0;
    const double d0 = std::sqrt(law.hr6_ / std::abs(F0));
    law.s0_ = law.onset_delta_ + d0;
    law.onset_slope_out_ = -2.0 * law.hr6_ / (d0 * d0 * d0);
    law.pull_off_force_ = (kp.pull_off_A >= kp.loss_A ? kp.pull_off_P : kp.loss_P) * fs;

    // Table top: P(A_top) = P_max on the rising part of the stable branch.
    const double Pmax = p.table_max_force_n / fs;
    const double A_start = std::max(kp.pull_off_A, kp.loss_A);
    const double P_start = A_start > 0 ? MaugisDugdale::SolveNd(lam, A_start).P : kp.contact_P;
    if (!(Pmax > P_start))
      return Status::InvalidArgument("table_max_force_n: " + Num(p.table_max_force_n) +
                                     " N is below the pull-off region of the contact branch");
    double A_hi = std::max(2.0 * A_start, std::cbrt(Pmax) + 2.0);
    for (int i = 0; i < 200 && MaugisDugdale::SolveNd(lam, A_hi).P < Pmax; ++i) A_hi *= 2.0;
    const double A_top = SolveIncreasing(
        [&](double A, double* d) {
          const MdPoint q = MaugisDugdale::SolveNd(lam, A);
          *d = q.dP_dA;
          return q.P - Pmax;
        },
        A_start, A_hi, std::cbrt(Pmax));
    const MdPoint top = MaugisDugdale::SolveNd(lam, A_top);
    const int N = p.table_intervals;
    const double u_max = std::sqrt(top.D - kp.loss_D);
    const double h = u_max / N;
    law.n_ = N;
    law.inv_h_ = 1.0 / h;
    law.inv_ds_ = 1.0 / ds;
    // Nodes u_i = i hh, i = 0..n, of one uniform table.
    auto build = [&](int n, double hh, std::vector<Node>& nodes) {
      nodes.resize(n + 1);
      // Node 0: the loss point; du-derivatives by a one-sided 2nd-order difference.
      const double eps = 0.1 * hh;
      const double A1 = StableRadius(lam, kp.loss_A, kp.loss_D + eps * eps, kp.loss_A + eps);
      const double A2 = StableRadius(lam, kp.loss_A, kp.loss_D + 4 * eps * eps, A1);
      const double P1 = MaugisDugdale::SolveNd(lam, A1).P, P2 = MaugisDugdale::SolveNd(lam, A2).P;
      const double dPdu = (4.0 * P1 - P2 - 3.0 * kp.loss_P) / (2.0 * eps);
      const double a0 = kp.loss_A * kp.loss_A;
      const double da2du = (4.0 * A1 * A1 - A2 * A2 - 3.0 * a0) / (2.0 * eps);
      nodes[0] = Node{kp.loss_P * fs, hh * dPdu * fs, a0 * as * as, hh * da2du * as * as};
      double A_prev = kp.loss_A;
      for (int i = 1; i <= n; ++i) {
        const double u = i * hh;
        const bool last = (&nodes == &law.nodes_ && i == n);
        const double A = last ? A_top : StableRadius(lam, kp.loss_A, kp.loss_D + u * u, A_prev);
        const MdPoint q = last ? top : MaugisDugdale::SolveNd(lam, A);
        const double dAdu = 2.0 * u / q.dD_dA;
        nodes[i] = Node{q.P * fs, hh * q.dP_dA * dAdu * fs, A * A * as * as, hh * 2.0 * A * dAdu * as * as};
        A_prev = A;
      }
    };
    build(N, h, law.nodes_);
    const double u_fine = kFineIntervals * h;
    const double hf = h / kFineRefine;
    build(kFineIntervals * kFineRefine, hf, law.fine_);
    law.fine_end_u_ = u_fine;
    law.inv_hf_ = 1.0 / hf;
    law.table_end_delta_ = law.loss_delta_ + u_max * u_max * ds;

    // Continuation beyond the table, matched in F and dF/ddelta at the table end.
    const double F_end = top.P * fs;
    const double k_end = top.dP_dA / top.dD_dA * fs / ds;
    const double r = k_end / (1.5 * law.kh_);
    const double span = r * r;  // delta_end - d1
    law.ext_d1_ = law.table_end_delta_ - span;
    law.ext_c0_ = F_end - law.kh_ * span * std::sqrt(span);
    law.ext_a2_end_ = A_top * A_top * as * as;
    law.ext_a2_slope_ = 2.0 * A_top / top.dD_dA * R;  // d(a^2)/ddelta = 2 A (dA/dD) a_s^2/d_s

    // Accuracy of the table at the interval midpoints against the direct solution.
    double ef = 0, ea = 0;
    auto check = [&](double u, double* A_prev) {
      const double A = StableRadius(lam, kp.loss_A, kp.loss_D + u * u, *A_prev);
      const MdPoint q = MaugisDugdale::SolveNd(lam, A);
      const ContactForce cf = law.ContactBranch(law.loss_delta_ + u * u * ds);
      ef = std::max(ef, std::abs(cf.force_n - q.P * fs));
      ea = std::max(ea, std::abs(cf.contact_radius_m - A * as));
      *A_prev = A;
    };
    double A_prev = kp.loss_A;
    for (int i = 0; i < kFineIntervals * kFineRefine; ++i) check((i + 0.5) * hf, &A_prev);
    for (int i = kFineIntervals; i < N; ++i) check((i + 0.5) * h, &A_prev);
    law.table_force_err_ = ef;
    law.table_radius_err_ = ea;
  }

  law.onset_force_in_ = law.ContactBranch(law.onset_delta_).force_n;
  law.loss_force_in_ = law.ContactBranch(law.loss_delta_).force_n;
  law.onset_force_out_ = law.OutBranch(law.onset_delta_).force_n;
  law.loss_force_out_ = law.OutBranch(law.loss_delta_).force_n;
  return law;
}

ContactForce ContactLaw::ContactBranch(double delta) const noexcept {
  ContactForce r;
  r.in_contact = true;
  if (p_.model != ContactModel::kMaugisDugdale) {
    const double x = delta > 0 ? delta : 0.0;
    const double sx = std::sqrt(x);
    r.force_n = kh_ * x * sx + f_adh_;
    r.dforce_ddelta_n_per_m = 1.5 * kh_ * sx;
    r.contact_radius_m = std::sqrt(radius_) * sx;
    r.friction_n = p_.friction_g_pa * r.contact_radius_m * r.contact_radius_m;
    return r;
  }
  double x = (delta - loss_delta_) * inv_ds_;
  const bool below = x < 0;  // off-branch: hold the loss-point values
  if (below) x = 0;
  const double u = std::sqrt(x);
  double s, ih;
  const Node* nodes;
  int i;
  if (u < fine_end_u_) {
    s = u * inv_hf_;
    ih = inv_hf_;
    nodes = fine_.data();
    i = static_cast<int>(s);
    if (i >= kFineIntervals * kFineRefine) i = kFineIntervals * kFineRefine - 1;
  } else {
    s = u * inv_h_;
    ih = inv_h_;
    nodes = nodes_.data();
    i = s < static_cast<double>(n_) ? static_cast<int>(s) : -1;  // NaN and beyond: continuation
  }
  if (i >= 0) {
    const double t = s - i;
    const Node& n0 = nodes[i];
    const Node& n1 = nodes[i + 1];
    const double t2 = t * t, omt = 1.0 - t;
    const double h00 = (1.0 + 2.0 * t) * omt * omt, h10 = t * omt * omt;
    const double h01 = t2 * (3.0 - 2.0 * t), h11 = t2 * (t - 1.0);
    const double d00 = 6.0 * t * (t - 1.0), d10 = 1.0 - 4.0 * t + 3.0 * t2, d11 = 3.0 * t2 - 2.0 * t;
    r.force_n = h00 * n0.f + h10 * n0.hdf + h01 * n1.f + h11 * n1.hdf;
    const double dfdu = (d00 * (n0.f - n1.f) + d10 * n0.hdf + d11 * n1.hdf) * ih;
    const double a2 = h00 * n0.a2 + h10 * n0.hda2 + h01 * n1.a2 + h11 * n1.hda2;
    r.contact_radius_m = a2 > 0 ? std::sqrt(a2) : 0.0;
    r.friction_n = a2 > 0 ? p_.friction_g_pa * a2 : 0.0;
    r.dforce_ddelta_n_per_m = below ? 0.0 : dfdu / (2.0 * (u > 1e-6 ? u : 1e-6)) * inv_ds_;
  } else {
    const double y = delta - ext_d1_;
    const double sy = std::sqrt(y);
    r.force_n = ext_c0_ + kh_ * y * sy;
    r.dforce_ddelta_n_per_m = 1.5 * kh_ * sy;
    const double a2 = ext_a2_end_ + ext_a2_slope_ * (delta - table_end_delta_);
    r.contact_radius_m = std::sqrt(a2);
    r.friction_n = p_.friction_g_pa * a2;
  }
  return r;
}

ContactForce ContactLaw::OutBranch(double delta) const noexcept {
  ContactForce r;
  r.in_contact = false;
  if (p_.model == ContactModel::kHertz) return r;
  if (delta > onset_delta_) {
    r.force_n = onset_force_out_ + onset_slope_out_ * (delta - onset_delta_);
    r.dforce_ddelta_n_per_m = onset_slope_out_;
    return r;
  }
  const double iq = 1.0 / (s0_ - delta);
  r.force_n = -hr6_ * iq * iq;
  r.dforce_ddelta_n_per_m = -2.0 * hr6_ * iq * iq * iq;
  return r;
}

ContactForce ContactLaw::EvaluateBranch(double delta_m, bool in_contact) const noexcept {
  return in_contact ? ContactBranch(delta_m) : OutBranch(delta_m);
}

// =============================================================================================
// Force curve

Status ForceCurveParams::Validate() const {
  if (!(kc_n_per_m > 0 && kc_n_per_m <= 1e3)) return FieldError("kc_n_per_m", kc_n_per_m, "(0, 1e3] N/m");
  if (!(start_gap_m > 0 && start_gap_m <= 1e-5)) return FieldError("start_gap_m", start_gap_m, "(0, 1e-5] m");
  if (!(max_force_n > 0 && max_force_n <= 1e-3)) return FieldError("max_force_n", max_force_n, "(0, 1e-3] N");
  if (!(points >= 10 && points <= 10000000)) return FieldError("points", points, "[10, 1e7]");
  return Status::Ok();
}

Result<ForceCurveParams> ForceCurveParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ForceCurveParams p;
  p.kc_n_per_m = r.number_or("kc_n_per_m", p.kc_n_per_m, 1e-12, 1e3);
  p.start_gap_m = r.number_or("start_gap_m", p.start_gap_m, 1e-15, 1e-5);
  p.max_force_n = r.number_or("max_force_n", p.max_force_n, 1e-15, 1e-3);
  p.points = r.integer_or("points", p.points, 10, 10000000);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  Status s = p.Validate();
  if (!s.ok()) return Status::Make(s.code(), path + "." + s.message());
  return p;
}

namespace {

struct BranchEq {
  const ContactLaw* law;
  bool in;
  double kc;
  double F(double d) const { return law->EvaluateBranch(d, in).force_n; }
  // z(delta) = delta + F/kc and its derivative 1 + F'/kc (> 0: stable).
  double Z(double d, double* dz) const {
    const ContactForce c = law->EvaluateBranch(d, in);
    if (dz) *dz = 1.0 + c.dforce_ddelta_n_per_m / kc;
    return d + c.force_n / kc;
  }
  double Stability(double d) const {
    double dz;
    Z(d, &dz);
    return dz;
  }
  // Equilibrium delta at base position z on a stable (increasing) segment [lo, hi].
  double Solve(double z, double lo, double hi, double guess) const {
    return SolveIncreasing([&](double d, double* dz) { return Z(d, dz) - z; }, lo, hi, guess);
  }
};

// First point, scanning from `from` towards `to` on a grid geometric in |delta - to| (ending at
// `to` exactly), where the stability 1 + F'/kc drops to <= 0; returns `to` if none. *fold tells
// whether a sign change was found.
double FirstUnstable(const BranchEq& b, double from, double to, bool* fold) {
  constexpr int K = 4000;
  const double span = std::abs(from - to), dir = (to > from) ? 1.0 : -1.0;
  const double gmin = std::max(span * 1e-12, 1e-18);
  double prev = from;
  *fold = false;
  for (int k = 1; k <= K; ++k) {
    const double d = (k == K) ? to : to - dir * span * std::pow(gmin / span, double(k) / (K - 1));
    if (b.Stability(d) <= 0) {
      *fold = true;
      // Bisection between the stable prev and the unstable d.
      double s = prev, u = d;
      for (int it = 0; it < 200; ++it) {
        const double mid = 0.5 * (s + u);
        if (mid == s || mid == u) break;
        if (b.Stability(mid) > 0)
          s = mid;
        else
          u = mid;
      }
      return s;
    }
    prev = d;
  }
  return to;
}

void Push(ForceCurveBranch& br, double z, double delta, double f, double kc, bool in) {
  br.z_m.push_back(z);
  br.delta_m.push_back(delta);
  br.force_n.push_back(f);
  br.deflection_m.push_back(f / kc);
  br.in_contact.push_back(in ? 1 : 0);
}

// Integral of F(delta) over [a, b] on one branch: 5-point Gauss-Legendre on 400 subintervals
// clustered at both ends (smoothstep map), so square-root behaviour at an end costs no accuracy.
double IntegrateForce(const BranchEq& br, double a, double b) {
  static constexpr double x5[5] = {-0.9061798459386640, -0.5384693101056831, 0.0, 0.5384693101056831, 0.9061798459386640};
  static constexpr double w5[5] = {0.2369268850561891, 0.4786286704993665, 0.5688888888888889, 0.4786286704993665, 0.2369268850561891};
  constexpr int N = 400;
  auto g = [](double s) { return s * s * (3.0 - 2.0 * s); };
  double sum = 0;
  for (int k = 0; k < N; ++k) {
    const double lo = a + (b - a) * g(double(k) / N), hi = a + (b - a) * g(double(k + 1) / N);
    const double c = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
    for (int q = 0; q < 5; ++q) sum += h * w5[q] * br.F(c + h * x5[q]);
  }
  return sum;
}

}  // namespace

Result<ForceCurveResult> ComputeForceCurve(const ContactLaw& law, const ForceCurveParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  const double kc = p.kc_n_per_m;
  const BranchEq out{&law, false, kc}, con{&law, true, kc};
  const double onset = law.onset_delta_m(), loss = law.loss_delta_m();
  const double z_start = -p.start_gap_m;
  if (!(z_start < onset))
    return Status::InvalidArgument("start_gap_m: the approach must start out of contact (gap > " + Num(-onset) + " m)");

  // Contact branch: delta where F reaches max_force (F < max_force at the loss point).
  double d_top_hi = std::max(onset, loss) + 1e-9;
  for (int i = 0; i < 200 && con.F(d_top_hi) < p.max_force_n; ++i) d_top_hi = loss + 2.0 * (d_top_hi - loss);
  if (!(con.F(loss) < p.max_force_n))
    return Status::InvalidArgument("max_force_n: must exceed the contact force at the loss point (" + Num(con.F(loss)) + " N)");
  const double d_top = Bisect([&](double d) { return con.F(d) - p.max_force_n; }, loss, d_top_hi);
  if (!(con.Stability(d_top) > 0)) return Status::InvalidArgument("max_force_n: contact branch unstable at the turn-around force");

  // Stable ends of both branches.
  if (!(out.Stability(z_start) > 0))
    return Status::InvalidArgument(
        "start_gap_m: out-of-contact equilibrium unstable at the start (force "
        "gradient exceeds kc_n_per_m there)");
  bool in_fold = false, off_fold = false;
  const double d_out_end = FirstUnstable(out, z_start, onset, &in_fold);
  const double d_con_end = FirstUnstable(con, d_top, loss, &off_fold);
  const double z_pi = out.Z(d_out_end, nullptr);
  const double z_po = con.Z(d_con_end, nullptr);
  const double z_turn = con.Z(d_top, nullptr);
  if (!(z_po <= z_pi)) return Status::InvalidArgument("kc_n_per_m: no consistent hysteresis loop (pull-off z above pull-in z)");
  if (!(z_turn > z_pi))
    return Status::InvalidArgument("max_force_n: at or below the force right after pull-in (" +
                                   Num(con.F(con.Solve(z_pi, d_con_end, d_top, d_con_end))) + " N)");

  ForceCurveResult res;
  res.turn_z_m = z_turn;
  const double d_pi_after = con.Solve(z_pi, d_con_end, d_top, 0.5 * (d_con_end + d_top));
  const double d_po_after = out.Solve(z_po, std::min(z_po, d_out_end), d_out_end, z_po);
  auto fill = [&](ForceCurveJump& j, bool inst, double z, double db, double da, double fb, double fa) {
    j.instability = inst;
    j.z_m = z;
    j.delta_before_m = db;
    j.delta_after_m = da;
    j.force_before_n = fb;
    j.force_after_n = fa;
    j.deflection_before_m = fb / kc;
    j.deflection_after_m = fa / kc;
  };
  fill(res.pull_in, in_fold, z_pi, d_out_end, d_pi_after, out.F(d_out_end), con.F(d_pi_after));
  fill(res.pull_off, off_fold, z_po, d_con_end, d_po_after, con.F(d_con_end), out.F(d_po_after));
  res.pull_off_force_n = res.pull_off.force_before_n;
  res.hysteresis_z_m = z_pi - z_po;

  // Both directions span [z_lo, z_turn]; z_lo reaches past the pull-off jump if needed.
  const double z_lo = std::min(z_start, z_po - 0.05 * (z_turn - z_po));
  if (!(out.Stability(z_lo) > 0)) return Status::InvalidArgument("kc_n_per_m: out-of-contact equilibrium unstable at z = " + Num(z_lo));
  const int N = p.points;
  res.approach = ForceCurveBranch{};
  res.retract = ForceCurveBranch{};
  bool jumped = false;
  double guess = z_lo;
  for (int k = 0; k < N; ++k) {
    const double z = z_lo + (z_turn - z_lo) * k / (N - 1);
    if (z <= z_pi) {
      const double d = out.Solve(z, std::min(z, d_out_end), d_out_end, guess);
      Push(res.approach, z, d, out.F(d), kc, false);
      guess = d;
    } else {
      if (!jumped) {
        Push(res.approach, z_pi, d_out_end, out.F(d_out_end), kc, false);
        Push(res.approach, z_pi, d_pi_after, con.F(d_pi_after), kc, true);
        jumped = true;
        guess = d_pi_after;
      }
      const double d = (k == N - 1) ? d_top : con.Solve(z, d_con_end, d_top, guess);
      Push(res.approach, z, d, con.F(d), kc, true);
      guess = d;
    }
  }
  jumped = false;
  guess = d_top;
  for (int k = 0; k < N; ++k) {
    const double z = z_turn - (z_turn - z_lo) * k / (N - 1);
    if (z >= z_po) {
      const double d = (k == 0) ? d_top : con.Solve(z, d_con_end, d_top, guess);
      Push(res.retract, z, d, con.F(d), kc, true);
      guess = d;
    } else {
      if (!jumped) {
        Push(res.retract, z_po, d_con_end, con.F(d_con_end), kc, true);
        Push(res.retract, z_po, d_po_after, out.F(d_po_after), kc, false);
        jumped = true;
        guess = d_po_after;
      }
      const double d = out.Solve(z, std::min(z, d_out_end), d_out_end, guess);
      Push(res.retract, z, d, out.F(d), kc, false);
      guess = d;
    }
  }
  // Loop work: along a stable branch z = delta + F/kc, so int F dz = int F ddelta + [F^2/(2 kc)];
  // the jumps are at constant z and the two out-of-contact pieces share their far end.
  const double fa = con.F(d_pi_after), fb = con.F(d_con_end), fc = out.F(d_out_end), fd = out.F(d_po_after);
  res.hysteresis_energy_j = IntegrateForce(out, d_po_after, d_out_end) + IntegrateForce(con, d_pi_after, d_con_end) +
                            (fb * fb - fa * fa + fc * fc - fd * fd) / (2.0 * kc);
  return res;
}

}  // namespace afm::physics
