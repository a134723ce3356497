#include "afm/physics/scanner.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "afm/core/units.hpp"

namespace afm::physics {
namespace {

constexpr const char* kElectrodeNames[kScannerElectrodes] = {"vx+", "vx-", "vy+", "vy-", "vz"};
constexpr const char* kOutputNames[kScannerOutputs] = {"x", "y", "z", "theta_x", "theta_y"};

std::string Num(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%g", v);
  return b;
}

Status RangeError(const std::string& field, double v, const std::string& range) {
  return Status::InvalidArgument(field + ": value " + Num(v) + " out of range " + range);
}

bool In(double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v <= hi; }

// Composite Simpson rule on [0, 1] of f(xi), n even.
template <typename F>
double Simpson01(F f, int n = 2000) {
  const double h = 1.0 / n;
  double s = f(0.0) + f(1.0);
  for (int i = 1; i < n; ++i) s += (i % 2 ? 4.0 : 2.0) * f(i * h);
  return s * h / 3.0;
}

// Clamped-free beam mode with a tip mass in xi = z / L, tip-normalised (phi(1) = 1):
// phi = cosh(b xi) - cos(b xi) - sigma (sinh(b xi) - sin(b xi)), sigma from phi''(1) = 0,
// written with exponentials so that no large terms cancel.
class TipMassBeamMode {
 public:
  explicit TipMassBeamMode(double beta) : b_(beta) {
    const double den = std::sinh(b_) + std::sin(b_);
    sigma_ = (std::cosh(b_) + std::cos(b_)) / den;
    // (1 - sigma) e^{b xi} = c_ e^{b (xi - 1)}, c_ = (sin b - cos b - e^{-b}) e^{b} / den.
    c_ = (std::sin(b_) - std::cos(b_) - std::exp(-b_)) / (0.5 * (1.0 - std::exp(-2.0 * b_)) + std::sin(b_) * std::exp(-b_));
    norm_ = 1.0;
    norm_ = 1.0 / Raw(1.0, 0);
  }
  double D(double xi, int k) const { return norm_ * Raw(xi, k); }  // k-th derivative in xi

 private:
  double Raw(double xi, int k) const {
    const double x = b_ * xi;
    const double sgn = (k % 2) ? -1.0 : 1.0;
    double trig;
    switch (k % 4) {  // -cos^(k)(x) + sigma sin^(k)(x)
      case 0:
        trig = -std::cos(x) + sigma_ * std::sin(x);
        break;
      case 1:
        trig = std::sin(x) + sigma_ * std::cos(x);
        break;
      case 2:
        trig = std::cos(x) - sigma_ * std::sin(x);
        break;
      default:
        trig = -std::sin(x) - sigma_ * std::cos(x);
        break;
    }
    const double hyper = sgn * 0.5 * (1.0 + sigma_) * std::exp(-x) + 0.5 * c_ * std::exp(x - b_);
    return std::pow(b_, k) * (hyper + trig);
  }
  double b_, sigma_, c_, norm_;
};

template <typename F>
double Bisect(F f, double lo, double hi) {
  double flo = f(lo);
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    const double fm = f(mid);
    if ((fm < 0) == (flo < 0)) {
      lo = mid;
      flo = fm;
    } else {
      hi = mid;
    }
    if (hi - lo <= 1e-15 * std::max(1.0, std::fabs(hi))) break;
  }
  return 0.5 * (lo + hi);
}

Eigen::Matrix2d Hankel(double L, int p0) {  // [[L^p0/p0, L^(p0+1)/(p0+1)], [.., L^(p0+2)/(p0+2)]]
  Eigen::Matrix2d m;
  m << std::pow(L, p0) / p0, std::pow(L, p0 + 1) / (p0 + 1), std::pow(L, p0 + 1) / (p0 + 1), std::pow(L, p0 + 2) / (p0 + 2);
  return m;
}

struct ModalSolution {
  Eigen::VectorXd w;  // rad/s
  Eigen::MatrixXd V;  // mass-normalised columns
};

Result<ModalSolution> SolveModes(const Eigen::MatrixXd& M, const Eigen::MatrixXd& K, const std::string& what) {
  Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::MatrixXd> es(K, M);
  if (es.info() != Eigen::Success) return Status::InvalidArgument(what + ": eigenproblem failed");
  ModalSolution s;
  s.w = es.eigenvalues();
  for (int i = 0; i < s.w.size(); ++i) {
    if (!(s.w(i) > 0)) return Status::InvalidArgument(what + ": non-positive eigenvalue (mass or stiffness singular)");
    s.w(i) = std::sqrt(s.w(i));
  }
  s.V = es.eigenvectors();
  return s;
}

}  // namespace

const char* ScannerElectrodeName(int j) { return (j >= 0 && j < kScannerElectrodes) ? kElectrodeNames[j] : "?"; }
const char* ScannerOutputName(int o) { return (o >= 0 && o < kScannerOutputs) ? kOutputNames[o] : "?"; }

const char* ScannerModeKindName(ScannerModeKind k) {
  switch (k) {
    case ScannerModeKind::kBending:
      return "bending";
    case ScannerModeKind::kLongitudinal:
      return "longitudinal";
    default:
      return "other";
  }
}

Eigen::MatrixXd ScannerInputMap(ScannerInputSet set) {
  if (set == ScannerInputSet::kElectrodes) return Eigen::MatrixXd::Identity(5, 5);
  Eigen::MatrixXd t = Eigen::MatrixXd::Zero(5, 3);
  t(kVxPlus, 0) = 1.0;
  t(kVxMinus, 0) = -1.0;
  t(kVyPlus, 1) = 1.0;
  t(kVyMinus, 1) = -1.0;
  t(kVz, 2) = 1.0;
  return t;
}

// ------------------------------------------------------------------------------- modal ------

ScannerModal ScannerModal::ThesisDefault() {
  // Z: 131 nm per control volt through the x20 amplifier (brief / thesis 6.5 k_zp) -> 6.55 nm
  // per electrode volt on Vz; each outer electrode carries a quarter of the wall, so a voltage on
  // one outer electrode moves z by -1/4 of that (the field is V_outer - Vz).
  const double kz = 131e-9 / kHvAmplifierGain;
  // Lateral: 40 um range at +-200 V antisymmetric (Vx+ = +200 V, Vx- = -200 V -> +20 um), so
  // x per Vx+ volt = 20 um / (2 * 200 V) = 50 nm/V.
  const double kx = 20e-6 / (2.0 * 200.0);
  // Holder slope per holder displacement for a static end moment on the piezo tube carrying a
  // rigid extension tube: theta / x = 1 / (Lp/2 + Lm) = 15.0 rad/m (Appendix A lengths).
  const double th_per_x = 1.0 / (0.5 * 44.45e-3 + 44.45e-3);
  // Eccentric coupling (thesis 3.3): 2e-5 rad of bending over 5 um of vertical motion.
  const double kth_z = 2e-5 / 5e-6 * kz;
  // Share of the static gain carried by each measured bending mode, displacement and slope (OUR
  // CHOICE: the geometry model puts 99 % of both into the first mode; the measured 3.4 and
  // 11.8 kHz modes are clearly visible in Fig. 4-3, so they get a few per cent, relatively more
  // of the slope than of the displacement).
  const double bend_hz[3] = {380.0, 3400.0, 11800.0};
  const double bend_x_share[3] = {0.97, 0.025, 0.005};
  const double bend_th_share[3] = {0.90, 0.08, 0.02};
  const double bend_zeta[3] = {0.02, 0.02, 0.02};
  const double long_hz[3] = {4600.0, 8000.0, 21000.0};
  const double long_share[3] = {0.97, 0.02, 0.01};
  const double long_zeta[3] = {0.01, 0.01, 0.01};

  ScannerModal m;
  for (int i = 0; i < 3; ++i) {
    for (int axis = 0; axis < 2; ++axis) {
      ScannerMode md;
      md.kind = ScannerModeKind::kBending;
      md.f_hz = bend_hz[i];
      md.zeta = bend_zeta[i];
      md.label = "bending-" + std::to_string(i + 1) + (axis == 0 ? " x" : " y");
      const int out_d = axis == 0 ? kOutX : kOutY;
      const int out_t = axis == 0 ? kOutThetaY : kOutThetaX;
      const int ep = axis == 0 ? kVxPlus : kVyPlus, em = axis == 0 ? kVxMinus : kVyMinus;
      md.dc_gain(out_d, ep) = kx * bend_x_share[i];
      md.dc_gain(out_d, em) = -kx * bend_x_share[i];
      md.dc_gain(out_t, ep) = kx * th_per_x * bend_th_share[i];
      md.dc_gain(out_t, em) = -kx * th_per_x * bend_th_share[i];
      if (axis == 0) {  // bore shifted towards +x (as in the geometry defaults): Vz bends to -x
        md.dc_gain(kOutThetaY, kVz) = -kth_z * bend_th_share[i];
        md.dc_gain(kOutX, kVz) = -kth_z / th_per_x * bend_x_share[i];
      }
      m.modes.push_back(md);
    }
  }
  for (int i = 0; i < 3; ++i) {
    ScannerMode md;
    md.kind = ScannerModeKind::kLongitudinal;
    md.f_hz = long_hz[i];
    md.zeta = long_zeta[i];
    md.label = "longitudinal-" + std::to_string(i + 1);
    md.dc_gain(kOutZ, kVz) = kz * long_share[i];
    for (int j = 0; j < 4; ++j) md.dc_gain(kOutZ, j) = -0.25 * kz * long_share[i];
    m.modes.push_back(md);
  }
  std::stable_sort(m.modes.begin(), m.modes.end(), [](const ScannerMode& a, const ScannerMode& b) { return a.f_hz < b.f_hz; });
  return m;
}

Status ScannerModal::Validate() const {
  if (modes.empty()) return Status::InvalidArgument("scanner.modes: at least one mode is required");
  for (size_t i = 0; i < modes.size(); ++i) {
    const std::string p = "scanner.modes[" + std::to_string(i) + "]";
    const ScannerMode& m = modes[i];
    if (!In(m.f_hz, 1e-6, 1e7)) return RangeError(p + ".f_hz", m.f_hz, "[1e-6, 1e7] Hz");
    if (!In(m.zeta, 0.0, 100.0)) return RangeError(p + ".zeta", m.zeta, "[0, 100]");
    for (int o = 0; o < kScannerOutputs; ++o)
      for (int j = 0; j < kScannerElectrodes; ++j)
        if (!In(m.dc_gain(o, j), -1.0, 1.0))
          return RangeError(p + ".dc_gain." + kOutputNames[o] + "[" + std::to_string(j) + "]", m.dc_gain(o, j), "[-1, 1] m/V or rad/V");
  }
  return Status::Ok();
}

Result<ScannerModal> ScannerModal::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ScannerModal m;
  const Json* arr = r.array("modes", true);
  if (arr) {
    for (size_t i = 0; i < arr->size(); ++i) {
      const std::string mp = path + ".modes[" + std::to_string(i) + "]";
      JsonReader mr((*arr)[i], mp);
      ScannerMode md;
      md.label = mr.string_or("label", "mode-" + std::to_string(i + 1));
      const std::string kind = mr.choice_or("kind", "other", {"bending", "longitudinal", "other"});
      md.kind = kind == "bending"        ? ScannerModeKind::kBending
                : kind == "longitudinal" ? ScannerModeKind::kLongitudinal
                                         : ScannerModeKind::kOther;
      md.f_hz = mr.number("f_hz", 1e-6, 1e7);
      md.zeta = mr.number("zeta", 0.0, 100.0);
      if (const Json* g = mr.object("dc_gain", false)) {
        JsonReader gr(*g, mp + ".dc_gain");
        for (int o = 0; o < kScannerOutputs; ++o) {
          std::vector<double> row = gr.numbers_or(kOutputNames[o], -1.0, 1.0);
          if (row.empty()) continue;
          if (row.size() != kScannerElectrodes) {
            gr.fail(kOutputNames[o], "needs 5 numbers (vx+, vx-, vy+, vy-, vz), got " + std::to_string(row.size()));
            continue;
          }
          for (int e = 0; e < kScannerElectrodes; ++e) md.dc_gain(o, e) = row[e];
        }
        gr.reject_unknown();
        mr.merge(gr.status());
      }
      mr.reject_unknown();
      r.merge(mr.status());
      m.modes.push_back(md);
    }
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(m.Validate());
  return m;
}

Json ScannerModal::ToJson() const {
  Json j;
  j["modes"] = Json::array();
  for (const auto& m : modes) {
    Json g;
    for (int o = 0; o < kScannerOutputs; ++o) {
      std::vector<double> row(kScannerElectrodes);
      for (int e = 0; e < kScannerElectrodes; ++e) row[e] = m.dc_gain(o, e);
      g[kOutputNames[o]] = row;
    }
    j["modes"].push_back({{"label", m.label}, {"kind", ScannerModeKindName(m.kind)}, {"f_hz", m.f_hz}, {"zeta", m.zeta}, {"dc_gain", g}});
  }
  return j;
}

ScannerGainMatrix ScannerModal::StaticGain() const {
  ScannerGainMatrix g = ScannerGainMatrix::Zero();
  for (const auto& m : modes) g += m.dc_gain;
  return g;
}

Eigen::MatrixXcd ScannerModal::Response(double f_hz, const ScannerStateSpaceOptions& opt) const {
  const Eigen::MatrixXd t = ScannerInputMap(opt.inputs) * opt.volts_per_input;
  const signal::cd s(0.0, TwoPi(f_hz));
  Eigen::MatrixXcd h = Eigen::MatrixXcd::Zero(kScannerOutputs, t.cols());
  for (const auto& m : modes) {
    const double w = TwoPi(m.f_hz);
    const signal::cd g = w * w / (s * s + 2.0 * m.zeta * w * s + w * w);
    h += g * (m.dc_gain * t).cast<signal::cd>();
  }
  return h;
}

Result<signal::StateSpace> ScannerModal::ToStateSpace(const ScannerStateSpaceOptions& opt) const {
  AFM_RETURN_IF_ERROR(Validate());
  if (!In(opt.volts_per_input, 1e-9, 1e9)) return RangeError("scanner_state_space.volts_per_input", opt.volts_per_input, "[1e-9, 1e9]");
  if (!In(opt.rank_tolerance, 0.0, 1.0)) return RangeError("scanner_state_space.rank_tolerance", opt.rank_tolerance, "[0, 1]");
  const Eigen::MatrixXd t = ScannerInputMap(opt.inputs) * opt.volts_per_input;
  const int nu = static_cast<int>(t.cols());
  struct Block {
    double w, zeta;
    Eigen::RowVectorXd b;
    Eigen::VectorXd c;
  };
  std::vector<Block> blocks;
  for (const auto& m : modes) {
    const Eigen::MatrixXd g = m.dc_gain * t;  // 5 x nu
    Eigen::JacobiSVD<Eigen::MatrixXd> svd(g, Eigen::ComputeThinU | Eigen::ComputeThinV);
    const auto& sv = svd.singularValues();
    if (sv.size() == 0 || sv(0) <= 0) continue;
    for (int k = 0; k < sv.size(); ++k) {
      if (sv(k) <= opt.rank_tolerance * sv(0) || sv(k) == 0.0) break;
      blocks.push_back({TwoPi(m.f_hz), m.zeta, sv(k) * svd.matrixV().col(k).transpose(), svd.matrixU().col(k)});
    }
  }
  const int n = 2 * static_cast<int>(blocks.size());
  signal::StateSpace ss;
  ss.A = Eigen::MatrixXd::Zero(n, n);
  ss.B = Eigen::MatrixXd::Zero(n, nu);
  ss.C = Eigen::MatrixXd::Zero(kScannerOutputs, n);
  ss.D = Eigen::MatrixXd::Zero(kScannerOutputs, nu);
  for (size_t i = 0; i < blocks.size(); ++i) {
    const int k = 2 * static_cast<int>(i);
    const Block& bl = blocks[i];
    ss.A(k, k + 1) = bl.w;
    ss.A(k + 1, k) = -bl.w;
    ss.A(k + 1, k + 1) = -2.0 * bl.zeta * bl.w;
    ss.B.row(k + 1) = bl.w * bl.b;
    ss.C.col(k) = bl.c;
  }
  return ss;
}

int ScannerModal::DominantMode(ScannerModeKind kind, int output, int electrode) const {
  double fmin = std::numeric_limits<double>::infinity();
  for (const auto& m : modes)
    if (m.kind == kind && m.dc_gain(output, electrode) != 0.0) fmin = std::min(fmin, m.f_hz);
  int best = -1;
  double gbest = 0.0;
  for (size_t i = 0; i < modes.size(); ++i) {
    const auto& m = modes[i];
    if (m.kind != kind || m.f_hz > 1.05 * fmin) continue;
    const double g = std::fabs(m.dc_gain(output, electrode));
    if (g > gbest) {
      gbest = g;
      best = static_cast<int>(i);
    }
  }
  return best;
}

// ---------------------------------------------------------------------------- geometry ------

Status PiezoTubeParams::Validate(const std::string& path) const {
  if (!In(length_m, 1e-6, 1.0)) return RangeError(path + ".length_m", length_m, "[1e-6, 1] m");
  if (!In(outer_radius_m, 1e-6, 0.1)) return RangeError(path + ".outer_radius_m", outer_radius_m, "[1e-6, 0.1] m");
  if (!In(inner_radius_m, 1e-9, outer_radius_m) || inner_radius_m >= outer_radius_m)
    return RangeError(path + ".inner_radius_m", inner_radius_m, "(0, outer_radius_m) m");
  if (!In(density_kg_m3, 1e-3, 3e4)) return RangeError(path + ".density_kg_m3", density_kg_m3, "[1e-3, 3e4] kg/m^3");
  if (!In(s11_m2_per_n, 1e-15, 1e-9)) return RangeError(path + ".s11_m2_per_n", s11_m2_per_n, "[1e-15, 1e-9] m^2/N");
  if (!In(d31_m_per_V, -1e-8, 1e-8) || d31_m_per_V == 0.0)
    return RangeError(path + ".d31_m_per_v", d31_m_per_V, "[-1e-8, 1e-8] m/V, nonzero");
  if (!In(end_mass_kg, 0.0, 100.0)) return RangeError(path + ".end_mass_kg", end_mass_kg, "[0, 100] kg");
  if (!In(b_lateral_kg_m_s, 0.0, 1e8)) return RangeError(path + ".b_lateral_kg_m_s", b_lateral_kg_m_s, "[0, 1e8] kg/(m s)");
  if (!In(b_axial_kg_m_s, 0.0, 1e8)) return RangeError(path + ".b_axial_kg_m_s", b_axial_kg_m_s, "[0, 1e8] kg/(m s)");
  const double wall = outer_radius_m - inner_radius_m;
  if (!In(eccentricity_x_m, -0.9 * wall, 0.9 * wall))
    return RangeError(path + ".eccentricity_x_m", eccentricity_x_m, "|delta| < 0.9 (Ro - Ri)");
  if (!In(eccentricity_y_m, -0.9 * wall, 0.9 * wall))
    return RangeError(path + ".eccentricity_y_m", eccentricity_y_m, "|delta| < 0.9 (Ro - Ri)");
  if (std::hypot(eccentricity_x_m, eccentricity_y_m) >= 0.9 * wall)
    return RangeError(path + ".eccentricity_x_m", std::hypot(eccentricity_x_m, eccentricity_y_m), "|(delta_x, delta_y)| < 0.9 (Ro - Ri)");
  return Status::Ok();
}

Result<PiezoTubeParams> PiezoTubeParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  PiezoTubeParams p, d;
  p.length_m = r.number_or("length_m", d.length_m, 1e-6, 1.0);
  p.outer_radius_m = r.number_or("outer_radius_m", d.outer_radius_m, 1e-6, 0.1);
  p.inner_radius_m = r.number_or("inner_radius_m", d.inner_radius_m, 1e-9, 0.1);
  p.density_kg_m3 = r.number_or("density_kg_m3", d.density_kg_m3, 1e-3, 3e4);
  p.s11_m2_per_n = r.number_or("s11_m2_per_n", d.s11_m2_per_n, 1e-15, 1e-9);
  p.d31_m_per_V = r.number_or("d31_m_per_v", d.d31_m_per_V, -1e-8, 1e-8);
  p.end_mass_kg = r.number_or("end_mass_kg", d.end_mass_kg, 0.0, 100.0);
  p.b_lateral_kg_m_s = r.number_or("b_lateral_kg_m_s", d.b_lateral_kg_m_s, 0.0, 1e8);
  p.b_axial_kg_m_s = r.number_or("b_axial_kg_m_s", d.b_axial_kg_m_s, 0.0, 1e8);
  p.eccentricity_x_m = r.number_or("eccentricity_x_m", d.eccentricity_x_m, -0.1, 0.1);
  p.eccentricity_y_m = r.number_or("eccentricity_y_m", d.eccentricity_y_m, -0.1, 0.1);
  return FinishFromJson(r, std::move(p), path);
}

Json PiezoTubeParams::ToJson() const {
  return {{"length_m", length_m},
          {"outer_radius_m", outer_radius_m},
          {"inner_radius_m", inner_radius_m},
          {"density_kg_m3", density_kg_m3},
          {"s11_m2_per_n", s11_m2_per_n},
          {"d31_m_per_v", d31_m_per_V},
          {"end_mass_kg", end_mass_kg},
          {"b_lateral_kg_m_s", b_lateral_kg_m_s},
          {"b_axial_kg_m_s", b_axial_kg_m_s},
          {"eccentricity_x_m", eccentricity_x_m},
          {"eccentricity_y_m", eccentricity_y_m}};
}

Status ExtensionTubeParams::Validate(const std::string& path) const {
  if (!In(length_m, 1e-6, 1.0)) return RangeError(path + ".length_m", length_m, "[1e-6, 1] m");
  if (!In(outer_radius_m, 1e-6, 0.1)) return RangeError(path + ".outer_radius_m", outer_radius_m, "[1e-6, 0.1] m");
  if (!In(inner_radius_m, 0.0, outer_radius_m) || inner_radius_m >= outer_radius_m)
    return RangeError(path + ".inner_radius_m", inner_radius_m, "[0, outer_radius_m) m");
  if (!In(density_kg_m3, 1e-3, 3e4)) return RangeError(path + ".density_kg_m3", density_kg_m3, "[1e-3, 3e4] kg/m^3");
  if (!In(youngs_modulus_pa, 1e3, 1e12)) return RangeError(path + ".youngs_modulus_pa", youngs_modulus_pa, "[1e3, 1e12] Pa");
  if (!In(tip_mass_kg, 0.0, 100.0)) return RangeError(path + ".tip_mass_kg", tip_mass_kg, "[0, 100] kg");
  if (!In(b_lateral_kg_m_s, 0.0, 1e8)) return RangeError(path + ".b_lateral_kg_m_s", b_lateral_kg_m_s, "[0, 1e8] kg/(m s)");
  if (!In(b_axial_kg_m_s, 0.0, 1e8)) return RangeError(path + ".b_axial_kg_m_s", b_axial_kg_m_s, "[0, 1e8] kg/(m s)");
  return Status::Ok();
}

Result<ExtensionTubeParams> ExtensionTubeParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ExtensionTubeParams p, d;
  p.length_m = r.number_or("length_m", d.length_m, 1e-6, 1.0);
  p.outer_radius_m = r.number_or("outer_radius_m", d.outer_radius_m, 1e-6, 0.1);
  p.inner_radius_m = r.number_or("inner_radius_m", d.inner_radius_m, 0.0, 0.1);
  p.density_kg_m3 = r.number_or("density_kg_m3", d.density_kg_m3, 1e-3, 3e4);
  p.youngs_modulus_pa = r.number_or("youngs_modulus_pa", d.youngs_modulus_pa, 1e3, 1e12);
  p.tip_mass_kg = r.number_or("tip_mass_kg", d.tip_mass_kg, 0.0, 100.0);
  p.b_lateral_kg_m_s = r.number_or("b_lateral_kg_m_s", d.b_lateral_kg_m_s, 0.0, 1e8);
  p.b_axial_kg_m_s = r.number_or("b_axial_kg_m_s", d.b_axial_kg_m_s, 0.0, 1e8);
  return FinishFromJson(r, std::move(p), path);
}

Json ExtensionTubeParams::ToJson() const {
  return {{"length_m", length_m},
          {"outer_radius_m", outer_radius_m},
          {"inner_radius_m", inner_radius_m},
          {"density_kg_m3", density_kg_m3},
          {"youngs_modulus_pa", youngs_modulus_pa},
          {"tip_mass_kg", tip_mass_kg},
          {"b_lateral_kg_m_s", b_lateral_kg_m_s},
          {"b_axial_kg_m_s", b_axial_kg_m_s}};
}

Status ScannerGeometryParams::Validate() const {
  AFM_RETURN_IF_ERROR(piezo.Validate("scanner_geometry.piezo"));
  AFM_RETURN_IF_ERROR(extension.Validate("scanner_geometry.extension"));
  if (extension_lateral_modes < 0 || extension_lateral_modes > 12)
    return RangeError("scanner_geometry.extension_lateral_modes", extension_lateral_modes, "[0, 12]");
  if (piezo_axial_modes < 1 || piezo_axial_modes > 40)
    return RangeError("scanner_geometry.piezo_axial_modes", piezo_axial_modes, "[1, 40]");
  if (extension_axial_modes < 0 || extension_axial_modes > 40)
    return RangeError("scanner_geometry.extension_axial_modes", extension_axial_modes, "[0, 40]");
  if (section_points < 64 || section_points > (1 << 20) || section_points % 8 != 0)
    return RangeError("scanner_geometry.section_points", section_points, "[64, 1048576], multiple of 8");
  return Status::Ok();
}

Result<ScannerGeometryParams> ScannerGeometryParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  ScannerGeometryParams p;
  if (const Json* pj = r.object("piezo", false)) {
    auto v = PiezoTubeParams::FromJson(*pj, path + ".piezo");
    if (!v.ok()) return v.status();
    p.piezo = *v;
  }
  if (const Json* ej = r.object("extension", false)) {
    auto v = ExtensionTubeParams::FromJson(*ej, path + ".extension");
    if (!v.ok()) return v.status();
    p.extension = *v;
  }
  p.extension_lateral_modes = r.integer_or("extension_lateral_modes", p.extension_lateral_modes, 0, 12);
  p.piezo_axial_modes = r.integer_or("piezo_axial_modes", p.piezo_axial_modes, 1, 40);
  p.extension_axial_modes = r.integer_or("extension_axial_modes", p.extension_axial_modes, 0, 40);
  p.section_points = r.integer_or("section_points", p.section_points, 64, 1 << 20);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  AFM_RETURN_IF_ERROR(p.Validate());
  return p;
}

Json ScannerGeometryParams::ToJson() const {
  return {{"piezo", piezo.ToJson()},
          {"extension", extension.ToJson()},
          {"extension_lateral_modes", extension_lateral_modes},
          {"piezo_axial_modes", piezo_axial_modes},
          {"extension_axial_modes", extension_axial_modes},
          {"section_points", section_points}};
}

TubeCrossSection AnalyzeTubeCrossSection(const PiezoTubeParams& p, int points) {
  const double Ro = p.outer_radius_m, Ri = p.inner_radius_m;
  const double dx = p.eccentricity_x_m, dy = p.eccentricity_y_m;
  const int n = std::max(8, points - points % 8);
  const double h = 2.0 * kPi / n;
  // Electrode of the outer surface at angle theta (quadrants centred on +x, +y, -x, -y).
  auto electrode = [](double th) {
    const double q = std::fmod(th + 0.25 * kPi, 2.0 * kPi);
    const int k = static_cast<int>(q / (0.5 * kPi));
    static constexpr int map[4] = {kVxPlus, kVyPlus, kVxMinus, kVyMinus};
    return map[std::clamp(k, 0, 3)];
  };
  struct Pt {
    double th, rho_i, t, c, s;
    int e;
  };
  std::vector<Pt> pts(n);
  for (int i = 0; i < n; ++i) {
    const double th = (i + 0.5) * h;  // midpoints: quadrant edges at multiples of pi/4 are cell edges
    const double c = std::cos(th), s = std::sin(th);
    const double along = dx * c + dy * s, across = -dx * s + dy * c;
    const double rho_i = along + std::sqrt(Ri * Ri - across * across);
    pts[i] = {th, rho_i, Ro - rho_i, c, s, electrode(th)};
  }
  TubeCrossSection cs;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  for (const Pt& q : pts) {
    const double a2 = 0.5 * (Ro * Ro - q.rho_i * q.rho_i);
    const double a3 = (Ro * Ro * Ro - q.rho_i * q.rho_i * q.rho_i) / 3.0;
    const double a4 = 0.25 * (Ro * Ro * Ro * Ro - std::pow(q.rho_i, 4));
    cs.area_m2 += a2 * h;
    sx += a3 * q.c * h;
    sy += a3 * q.s * h;
    sxx += a4 * q.c * q.c * h;
    syy += a4 * q.s * q.s * h;
    sxy += a4 * q.c * q.s * h;
  }
  cs.centroid_x_m = sx / cs.area_m2;
  cs.centroid_y_m = sy / cs.area_m2;
  cs.jxx_m4 = sxx - cs.area_m2 * cs.centroid_x_m * cs.centroid_x_m;
  cs.jyy_m4 = syy - cs.area_m2 * cs.centroid_y_m * cs.centroid_y_m;
  cs.jxy_m4 = sxy - cs.area_m2 * cs.centroid_x_m * cs.centroid_y_m;
  const double mean = 0.5 * (cs.jxx_m4 + cs.jyy_m4);
  const double rad = std::hypot(0.5 * (cs.jxx_m4 - cs.jyy_m4), cs.jxy_m4);
  cs.i1_m4 = mean + rad;
  cs.i2_m4 = mean - rad;
  cs.principal_angle_rad = 0.5 * std::atan2(2.0 * cs.jxy_m4, cs.jxx_m4 - cs.jyy_m4);
  // Gamma integrals: the field under electrode j (unit volt) is +1/t for an outer electrode and
  // -1/t everywhere for the inner one.
  for (const Pt& q : pts) {
    const double a2 = 0.5 * (Ro * Ro - q.rho_i * q.rho_i);
    const double a3 = (Ro * Ro * Ro - q.rho_i * q.rho_i * q.rho_i) / 3.0;
    const double gx = (a3 * q.c - cs.centroid_x_m * a2) / q.t * h;
    const double gy = (a3 * q.s - cs.centroid_y_m * a2) / q.t * h;
    const double g3 = a2 / q.t * h;
    cs.gamma_x[q.e] += gx;
    cs.gamma_y[q.e] += gy;
    cs.gamma_3[q.e] += g3;
    cs.gamma_x[kVz] -= gx;
    cs.gamma_y[kVz] -= gy;
    cs.gamma_3[kVz] -= g3;
  }
  const double k = p.d31_m_per_V / p.s11_m2_per_n;
  for (int j = 0; j < kScannerElectrodes; ++j) {
    cs.moment_x_per_V[j] = k * cs.gamma_x[j];
    cs.moment_y_per_V[j] = k * cs.gamma_y[j];
    cs.axial_force_per_V[j] = k * cs.gamma_3[j];
  }
  return cs;
}

std::vector<double> RodTipMassRoots(double mu, int count) {
  std::vector<double> r;
  for (int n = 1; n <= count; ++n) {
    const double lo = (n - 1) * kPi, hi = lo + 0.5 * kPi;
    if (!(mu < std::numeric_limits<double>::infinity())) {
      r.push_back(hi);
      continue;
    }
    // h(x) = x sin x - mu cos x: sign(h(lo)) = -sign(cos lo), sign(h(hi)) = sign(sin hi).
    r.push_back(Bisect([mu](double x) { return x * std::sin(x) - mu * std::cos(x); }, lo, hi));
  }
  return r;
}

std::vector<double> BeamTipMassRoots(double R, int count) {
  // g(b) = (1 + cos b cosh b + R b (cos b sinh b - sin b cosh b)) / cosh b, smooth; scanned for
  // sign changes.
  auto g = [R](double b) { return 1.0 / std::cosh(b) + std::cos(b) + R * b * (std::cos(b) * std::tanh(b) - std::sin(b)); };
  std::vector<double> r;
  const double step = 1e-3;
  double b0 = 1e-6, g0 = g(b0);
  while (static_cast<int>(r.size()) < count && b0 < 1e4) {
    const double b1 = b0 + step;
    const double g1 = g(b1);
    if ((g0 < 0) != (g1 < 0)) r.push_back(Bisect(g, b0, b1));
    b0 = b1;
    g0 = g1;
  }
  return r;
}

RayleighRitz2 RayleighRitzLateral(double rho_a, double L, double m0, double ei, double b) {
  RayleighRitz2 rr;
  Eigen::Matrix2d tip;
  tip << std::pow(L, 4), std::pow(L, 5), std::pow(L, 5), std::pow(L, 6);
  rr.M = rho_a * Hankel(L, 5) + m0 * tip;
  Eigen::Matrix2d k;
  k << 4.0 * L, 6.0 * L * L, 6.0 * L * L, 12.0 * L * L * L;
  rr.K = ei * k;
  rr.C = b * Hankel(L, 5);
  return rr;
}

Result<ScannerGeometryModel> BuildScannerGeometry(const ScannerGeometryParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  ScannerGeometryModel g;
  g.params = p;
  const auto& pz = p.piezo;
  const auto& ex = p.extension;
  g.section = AnalyzeTubeCrossSection(pz, p.section_points);
  const TubeCrossSection& cs = g.section;
  const double Lp = pz.length_m, Lm = ex.length_m;
  const double rho_a_p = pz.density_kg_m3 * cs.area_m2;
  const double area_m = kPi * (ex.outer_radius_m * ex.outer_radius_m - ex.inner_radius_m * ex.inner_radius_m);
  const double rho_a_m = ex.density_kg_m3 * area_m;
  const double ei_m = ex.youngs_modulus_pa * 0.25 * kPi * (std::pow(ex.outer_radius_m, 4) - std::pow(ex.inner_radius_m, 4));
  const double msh = ex.tip_mass_kg, m0 = pz.end_mass_kg;

  // ---- lateral -------------------------------------------------------------------------
  const int ne = p.extension_lateral_modes, nd = 2 + ne, nl = 2 * nd;
  const double beam_R = msh / (rho_a_m * Lm);
  const std::vector<double> betas = BeamTipMassRoots(beam_R, ne);
  if (static_cast<int>(betas.size()) != ne) return Status::Internal("scanner geometry: extension lateral roots not found");
  std::vector<TipMassBeamMode> phis;
  for (double b : betas) phis.emplace_back(b);
  for (double b : betas) g.extension_lateral_uncoupled_hz.push_back(b * b * std::sqrt(ei_m / (rho_a_m * std::pow(Lm, 4))) / (2 * kPi));

  Eigen::Vector2d a(Lp * Lp, Lp * Lp * Lp), bvec(2.0 * Lp, 3.0 * Lp * Lp);
  const RayleighRitz2 rr = RayleighRitzLateral(rho_a_p, Lp, m0, 1.0, pz.b_lateral_kg_m_s);
  Eigen::Matrix2d Krr = rr.K;  // geometric part, times (1/s11) J below
  Eigen::MatrixXd Md = Eigen::MatrixXd::Zero(nd, nd), Cd = Eigen::MatrixXd::Zero(nd, nd), Kd_e = Eigen::MatrixXd::Zero(nd, nd);
  const Eigen::Vector2d aLb = a + Lm * bvec;
  Md.topLeftCorner(2, 2) = rr.M +
                           rho_a_m * (Lm * a * a.transpose() + 0.5 * Lm * Lm * (a * bvec.transpose() + bvec * a.transpose()) +
                                      Lm * Lm * Lm / 3.0 * bvec * bvec.transpose()) +
                           msh * aLb * aLb.transpose();
  Cd.topLeftCorner(2, 2) = rr.C;
  for (int i = 0; i < ne; ++i) {
    const auto& fi = phis[i];
    const double i0 = Lm * Simpson01([&](double x) { return fi.D(x, 0); });
    const double i1 = Lm * Lm * Simpson01([&](double x) { return x * fi.D(x, 0); });
    const Eigen::Vector2d c = rho_a_m * (a * i0 + bvec * i1) + msh * aLb * fi.D(1.0, 0);
    Md.block(0, 2 + i, 2, 1) = c;
    Md.block(2 + i, 0, 1, 2) = c.transpose();
    for (int k = 0; k <= i; ++k) {
      const auto& fk = phis[k];
      const double mm = rho_a_m * Lm * Simpson01([&](double x) { return fi.D(x, 0) * fk.D(x, 0); }) + msh * fi.D(1.0, 0) * fk.D(1.0, 0);
      const double kk = ei_m / std::pow(Lm, 3) * Simpson01([&](double x) { return fi.D(x, 2) * fk.D(x, 2); });
      const double cc = ex.b_lateral_kg_m_s * Lm * Simpson01([&](double x) { return fi.D(x, 0) * fk.D(x, 0); });
      Md(2 + i, 2 + k) = Md(2 + k, 2 + i) = mm;
      Kd_e(2 + i, 2 + k) = Kd_e(2 + k, 2 + i) = kk;
      Cd(2 + i, 2 + k) = Cd(2 + k, 2 + i) = cc;
    }
  }
  g.lateral_M = Eigen::MatrixXd::Zero(nl, nl);
  g.lateral_K = Eigen::MatrixXd::Zero(nl, nl);
  g.lateral_C = Eigen::MatrixXd::Zero(nl, nl);
  g.lateral_M.topLeftCorner(nd, nd) = Md;
  g.lateral_M.bottomRightCorner(nd, nd) = Md;
  g.lateral_C.topLeftCorner(nd, nd) = Cd;
  g.lateral_C.bottomRightCorner(nd, nd) = Cd;
  g.lateral_K.topLeftCorner(nd, nd) = Kd_e;
  g.lateral_K.bottomRightCorner(nd, nd) = Kd_e;
  const double is11 = 1.0 / pz.s11_m2_per_n;
  g.lateral_K.block(0, 0, 2, 2) = is11 * cs.jxx_m4 * Krr;
  g.lateral_K.block(nd, nd, 2, 2) = is11 * cs.jyy_m4 * Krr;
  g.lateral_K.block(0, nd, 2, 2) = is11 * cs.jxy_m4 * Krr;
  g.lateral_K.block(nd, 0, 2, 2) = is11 * cs.jxy_m4 * Krr;
  g.lateral_B = Eigen::MatrixXd::Zero(nl, kScannerElectrodes);
  for (int j = 0; j < kScannerElectrodes; ++j) {
    g.lateral_B.block(0, j, 2, 1) = -cs.moment_x_per_V[j] * bvec;
    g.lateral_B.block(nd, j, 2, 1) = -cs.moment_y_per_V[j] * bvec;
  }
  g.lateral_Cout = Eigen::MatrixXd::Zero(kScannerOutputs, nl);
  for (int d = 0; d < 2; ++d) {
    const int o = d * nd;
    const int out_u = d == 0 ? kOutX : kOutY, out_t = d == 0 ? kOutThetaY : kOutThetaX;
    g.lateral_Cout.block(out_u, o, 1, 2) = aLb.transpose();
    g.lateral_Cout.block(out_t, o, 1, 2) = bvec.transpose();
    g.lateral_Cout.block(kOutZ, o, 1, 2) = (d == 0 ? cs.centroid_x_m : cs.centroid_y_m) * bvec.transpose();
    for (int i = 0; i < ne; ++i) {
      g.lateral_Cout(out_u, o + 2 + i) = phis[i].D(1.0, 0);
      g.lateral_Cout(out_t, o + 2 + i) = phis[i].D(1.0, 1) / Lm;
    }
  }
  {  // uncoupled piezo lateral (Rayleigh-Ritz, m0 only, principal axis 1)
    const RayleighRitz2 r1 = RayleighRitzLateral(rho_a_p, Lp, m0, cs.i1_m4 * is11, 0.0);
    Eigen::GeneralizedSelfAdjointEigenSolver<Eigen::Matrix2d> es(r1.K, r1.M);
    for (int i = 0; i < 2; ++i) g.piezo_lateral_uncoupled_hz.push_back(std::sqrt(es.eigenvalues()(i)) / (2 * kPi));
  }

  // ---- axial ---------------------------------------------------------------------------
  const int np = p.piezo_axial_modes, nm = p.extension_axial_modes, na = np + nm;
  const double ea_p = cs.area_m2 * is11, ea_m = ex.youngs_modulus_pa * area_m;
  const double mu_p = m0 > 0 ? rho_a_p * Lp / m0 : std::numeric_limits<double>::infinity();
  const double mu_m = msh > 0 ? rho_a_m * Lm / msh : std::numeric_limits<double>::infinity();
  const std::vector<double> xp = RodTipMassRoots(mu_p, np), xm = RodTipMassRoots(mu_m, nm);
  const double cp = std::sqrt(is11 / pz.density_kg_m3), cm = std::sqrt(ex.youngs_modulus_pa / ex.density_kg_m3);
  for (double x : xp) g.piezo_axial_uncoupled_hz.push_back(x * cp / Lp / (2 * kPi));
  for (double x : xm) g.extension_axial_uncoupled_hz.push_back(x * cm / Lm / (2 * kPi));
  g.axial_M = Eigen::MatrixXd::Zero(na, na);
  g.axial_K = Eigen::MatrixXd::Zero(na, na);
  g.axial_C = Eigen::MatrixXd::Zero(na, na);
  auto ssint = [](double u, double v) {  // int_0^1 sin(u x) sin(v x) dx
    return Simpson01([&](double x) { return std::sin(u * x) * std::sin(v * x); });
  };
  auto ccint = [](double u, double v) { return Simpson01([&](double x) { return std::cos(u * x) * std::cos(v * x); }); };
  const double carried = rho_a_m * Lm + msh;  // extension tube and holder ride on the piezo end
  for (int n = 0; n < np; ++n) {
    for (int k = 0; k <= n; ++k) {
      const double s = ssint(xp[n], xp[k]);
      const double ends = std::sin(xp[n]) * std::sin(xp[k]);
      g.axial_M(n, k) = g.axial_M(k, n) = rho_a_p * Lp * s + (m0 + carried) * ends;
      g.axial_K(n, k) = g.axial_K(k, n) = ea_p / Lp * xp[n] * xp[k] * ccint(xp[n], xp[k]);
      g.axial_C(n, k) = g.axial_C(k, n) = pz.b_axial_kg_m_s * Lp * s;
    }
    for (int i = 0; i < nm; ++i) {
      const double c = std::sin(xp[n]) * (rho_a_m * Lm * Simpson01([&](double x) { return std::sin(xm[i] * x); }) + msh * std::sin(xm[i]));
      g.axial_M(n, np + i) = g.axial_M(np + i, n) = c;
    }
  }
  for (int i = 0; i < nm; ++i) {
    for (int k = 0; k <= i; ++k) {
      const double s = ssint(xm[i], xm[k]);
      g.axial_M(np + i, np + k) = g.axial_M(np + k, np + i) = rho_a_m * Lm * s + msh * std::sin(xm[i]) * std::sin(xm[k]);
      g.axial_K(np + i, np + k) = g.axial_K(np + k, np + i) = ea_m / Lm * xm[i] * xm[k] * ccint(xm[i], xm[k]);
      g.axial_C(np + i, np + k) = g.axial_C(np + k, np + i) = ex.b_axial_kg_m_s * Lm * s;
    }
  }
  g.axial_B = Eigen::MatrixXd::Zero(na, kScannerElectrodes);
  g.axial_Cout = Eigen::MatrixXd::Zero(kScannerOutputs, na);
  for (int n = 0; n < np; ++n) {
    for (int j = 0; j < kScannerElectrodes; ++j) g.axial_B(n, j) = cs.axial_force_per_V[j] * std::sin(xp[n]);
    g.axial_Cout(kOutZ, n) = std::sin(xp[n]);
  }
  for (int i = 0; i < nm; ++i) g.axial_Cout(kOutZ, np + i) = std::sin(xm[i]);

  // ---- modes ---------------------------------------------------------------------------
  auto lat = SolveModes(g.lateral_M, g.lateral_K, "scanner geometry (lateral)");
  if (!lat.ok()) return lat.status();
  auto ax = SolveModes(g.axial_M, g.axial_K, "scanner geometry (axial)");
  if (!ax.ok()) return ax.status();
  int nb = 0;
  for (int i = 0; i < lat->w.size(); ++i) {
    const Eigen::VectorXd v = lat->V.col(i);
    const double w = lat->w(i);
    ScannerMode m;
    m.kind = ScannerModeKind::kBending;
    m.f_hz = w / (2 * kPi);
    m.zeta = v.dot(g.lateral_C * v) / (2.0 * w);
    m.dc_gain = (g.lateral_Cout * v) * (v.transpose() * g.lateral_B) / (w * w);
    const double ux = (g.lateral_Cout.row(kOutX) * v)(0), uy = (g.lateral_Cout.row(kOutY) * v)(0);
    char lab[64];
    std::snprintf(lab, sizeof lab, "bending-%d (axis %.1f deg)", ++nb, std::atan(uy / ux) * 180.0 / kPi);
    m.label = lab;
    g.modal.modes.push_back(m);
  }
  for (int i = 0; i < ax->w.size(); ++i) {
    const Eigen::VectorXd v = ax->V.col(i);
    const double w = ax->w(i);
    ScannerMode m;
    m.kind = ScannerModeKind::kLongitudinal;
    m.f_hz = w / (2 * kPi);
    m.zeta = v.dot(g.axial_C * v) / (2.0 * w);
    m.dc_gain = (g.axial_Cout * v) * (v.transpose() * g.axial_B) / (w * w);
    m.label = "longitudinal-" + std::to_string(i + 1);
    g.modal.modes.push_back(m);
  }
  AFM_RETURN_IF_ERROR(g.modal.Validate());
  return g;
}

const char* ScannerModelDiscrepancyNote() {
  return "PREDICTED VS MEASURED SCANNER MODES (thesis Fig. 4-3: bending 380 Hz, 3.4 kHz, 11.8 kHz;\n"
         "longitudinal 4.6, 8, 21 kHz; `afm scanner-modes` prints the table).\n"
         "With the Appendix A values as printed (m0 = 140 g, m_sh = 120 g) the geometry model gives\n"
         "bending 140 Hz, 1.05 kHz, 20 kHz and longitudinal 1.55, 5.6, 33 kHz: the first modes lie 2.7x\n"
         "(bending) and 3.0x (longitudinal) below the measurements. The masses are the reason: 260 g on\n"
         "a 12.7 mm tube with 0.51 mm walls (axial stiffness E A / L = 2.8e7 N/m, bending stiffness seen\n"
         "at the holder 1.1e5 N/m) cannot resonate at 4.6 kHz or 380 Hz. Masses ten times smaller\n"
         "(m0 = 14 g, m_sh = 12 g; we suspect a decimal lost in the OCR - a lens or a holder of about\n"
         "10 g is typical) give bending 405 Hz, 2.97 kHz, 21 kHz and longitudinal 4.39, 16.5, 34 kHz:\n"
         "first bending +7 %, second bending -13 %, first longitudinal -5 % from the measurements.\n"
         "What still differs, and why:\n"
         " - the 11.8 kHz bending and the 8 and 21 kHz longitudinal modes have no close counterpart.\n"
         "   The model's higher modes are the piezo tube's second Ritz mode and the extension tube's own\n"
         "   modes; the two-term Ritz basis (z^2, z^3) overestimates the former, and the rotatory\n"
         "   inertia of the lens and the holder (neglected, as in the thesis) would lower both;\n"
         " - joints (glue, base clamp) are taken as rigid, and the charge measurements of Fig. 4-3 also\n"
         "   see modes of the mount; the 540 Hz peak the thesis could not explain is not reproduced\n"
         "   (the eccentricity splits the x and y bending frequencies by far less than 1 Hz);\n"
         " - damping: b_m1 = 3e4 kg/(m s) on the extension tube's bending gives the second bending mode\n"
         "   a damping ratio of 0.14 (0.39 with the masses / 10) and the modes above 20 kHz ratios of\n"
         "   about one or more, so they show no sharp peaks (the measured ones are sharp);\n"
         " - static sensitivities: thin-wall free-strain theory gives Vz -> z = -d31 L / t = 15.1 nm/V\n"
         "   (302 nm per control volt; the thesis uses 131) and a 59 um lateral range at +-200 V (40 um\n"
         "   measured); real tubes are less sensitive (electrode gaps, end clamping, small-signal d31);\n"
         " - eccentric coupling: delta = (4.5, -0.1) um gives theta_y/z = 1.45 rad/m (7e-6 rad over\n"
         "   5 um of z) against the thesis's 2e-5 rad over 5 um (3.3, itself a maximum of a measurement\n"
         "   and a model 30 % apart); delta_x of about 12 um would match it.\n"
         "The modal path (ScannerModal::ThesisDefault) carries the measured frequencies and\n"
         "sensitivities; the geometry path explains the couplings (eccentricity -> Vz bending, principal\n"
         "axes, holder slope per displacement) but is not a substitute for identification.\n";
}

}  // namespace afm::physics
