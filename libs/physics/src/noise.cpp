#include "afm/physics/noise.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <complex>
#include <sstream>

#include "afm/core/units.hpp"
#include "afm/core/validate.hpp"
#include "afm/physics/cantilever.hpp"

namespace afm::physics {
namespace {

using signal::Mat;

// y = b(a(u)) for SISO blocks.
signal::StateSpace Cascade(const signal::StateSpace& a, const signal::StateSpace& b) {
  const int na = a.states(), nb = b.states();
  signal::StateSpace s;
  s.A = Mat::Zero(na + nb, na + nb);
  s.B = Mat::Zero(na + nb, 1);
  s.C = Mat::Zero(1, na + nb);
  s.D = Mat::Zero(1, 1);
  s.A.topLeftCorner(na, na) = a.A;
  s.A.bottomRightCorner(nb, nb) = b.A;
  s.A.bottomLeftCorner(nb, na) = b.B * a.C;
  s.B.topRows(na) = a.B;
  s.B.bottomRows(nb) = b.B * a.D;
  s.C.leftCols(na) = b.D * a.C;
  s.C.rightCols(nb) = b.C;
  s.D = b.D * a.D;
  return s;
}

signal::StateSpace SecondOrderLowPass(double wn, double zeta) {
  signal::StateSpace s;
  s.A = Mat(2, 2);
  s.A << 0.0, 1.0, -wn * wn, -2.0 * zeta * wn;
  s.B = Mat(2, 1);
  s.B << 0.0, 1.0;
  s.C = Mat(1, 2);
  s.C << wn * wn, 0.0;
  s.D = Mat::Zero(1, 1);
  return s;
}

signal::StateSpace FirstOrderLowPass(double wc) {
  signal::StateSpace s;
  s.A = Mat::Constant(1, 1, -wc);
  s.B = Mat::Constant(1, 1, wc);
  s.C = Mat::Constant(1, 1, 1.0);
  s.D = Mat::Zero(1, 1);
  return s;
}

signal::StateSpace Butterworth(int order, double wc) {
  signal::StateSpace s;
  bool first = true;
  auto add = [&](const signal::StateSpace& sec) {
    s = first ? sec : Cascade(s, sec);
    first = false;
  };
  for (int k = 1; k <= order / 2; ++k) add(SecondOrderLowPass(wc, std::sin((2.0 * k - 1.0) * kPi / (2.0 * order))));
  if (order % 2) add(FirstOrderLowPass(wc));
  return s;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
double StationaryVariance(const Mat& A, const Mat& B, const Mat& C, double D) {
  // Doubling: P_{j+1} = P_j + A_j P_j A_j^T, A_{j+1} = A_j^2, P_0 = B B^T.
  Mat P = B * B.transpose();
  Mat Ak = A;
  for (int it = 0; it < 200; ++it) {
    const Mat add = Ak * P * Ak.transpose();
    P += add;
    Ak = Ak * Ak;
    if (Ak.norm() < 1e-18 || add.norm() <= 1e-18 * P.norm()) break;
  }
  return (C * P * C.transpose())(0, 0) + D * D;
}

Status WhiteNoise::Configure(double psd_one_sided, double sample_rate_hz) {
  if (!(psd_one_sided >= 0 && std::isfinite(psd_one_sided))) return RangeError("white noise", "psd", psd_one_sided, "[0, inf) units^2/Hz");
  if (!(sample_rate_hz > 0 && sample_rate_hz <= 1e9)) return RangeError("white noise", "sample_rate_hz", sample_rate_hz, "(0, 1e9]");
  sigma_ = std::sqrt(psd_one_sided * sample_rate_hz / 2.0);
  return Status::Ok();
}

// ---------------------------------------------------------------------------------------------
Status ShapedNoise::Configure(const signal::StateSpace& proto, double prewarp_hz, double rms, double sample_rate_hz) {
  if (proto.inputs() != 1 || proto.outputs() != 1 || proto.states() < 1)
    return Status::InvalidArgument("shaped noise: prototype must be SISO with at least one state");
  if (!(sample_rate_hz > 0 && sample_rate_hz <= 1e9)) return RangeError("shaped noise", "sample_rate_hz", sample_rate_hz, "(0, 1e9]");
  if (!(prewarp_hz >= 0 && prewarp_hz < sample_rate_hz / 2)) return RangeError("shaped noise", "prewarp_hz", prewarp_hz, "[0, fs/2)");
  if (!(rms >= 0 && std::isfinite(rms))) return RangeError("shaped noise", "rms", rms, "[0, inf)");
  const double T = 1.0 / sample_rate_hz;
  const double ww = TwoPi(prewarp_hz);
  const double alpha = prewarp_hz > 0 ? ww / std::tan(ww * T / 2.0) : 2.0 / T;
  const int n = proto.states();
  const Mat I = Mat::Identity(n, n);
  const Mat M = (alpha * I - proto.A).inverse();
  const Mat Ad = M * (alpha * I + proto.A);
  const Mat Bd = std::sqrt(2.0 * alpha) * M * proto.B;
  const Mat Cd = std::sqrt(2.0 * alpha) * proto.C * M;
  const double Dd = proto.D(0, 0) + (proto.C * M * proto.B)(0, 0);
  Eigen::ComplexEigenSolver<Mat> es(Ad, false);
  for (int i = 0; i < n; ++i)
    if (!(std::abs(es.eigenvalues()(i)) < 1.0)) return Status::InvalidArgument("shaped noise: prototype is not stable");
  const double var = StationaryVariance(Ad, Bd, Cd, Dd);
  if (!(var > 0 && std::isfinite(var))) return Status::InvalidArgument("shaped noise: zero-gain prototype");

  // State covariance for stationary starts: P = sum Ad^k Bd Bd^T Ad^kT.
  Mat P = Bd * Bd.transpose(), Ak = Ad;
  for (int it = 0; it < 200; ++it) {
    const Mat add = Ak * P * Ak.transpose();
    P += add;
    Ak = Ak * Ak;
    if (Ak.norm() < 1e-18 || add.norm() <= 1e-18 * P.norm()) break;
  }
  Eigen::SelfAdjointEigenSolver<Mat> ps(0.5 * (P + P.transpose()));
  const Mat L = ps.eigenvectors() * ps.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();

  n_ = n;
  ad_.assign(n * n, 0.0);
  chol_.assign(n * n, 0.0);
  bd_.assign(n, 0.0);
  cd_.assign(n, 0.0);
  x_.assign(n, 0.0);
  xn_.assign(n, 0.0);
  for (int i = 0; i < n; ++i) {
    bd_[i] = Bd(i, 0);
    cd_[i] = Cd(0, i);
    for (int j = 0; j < n; ++j) {
      ad_[i * n + j] = Ad(i, j);
      chol_[i * n + j] = L(i, j);
    }
  }
  dd_ = Dd;
  rms_ = rms;
  scale_ = rms / std::sqrt(var);
  fs_ = sample_rate_hz;
  return Status::Ok();
}

void ShapedNoise::Reset() { std::fill(x_.begin(), x_.end(), 0.0); }

void ShapedNoise::ResetStationary(Rng& rng) noexcept {
  for (int i = 0; i < n_; ++i) xn_[i] = rng.Normal();
  for (int i = 0; i < n_; ++i) {
    double s = 0.0;
    for (int j = 0; j < n_; ++j) s += chol_[i * n_ + j] * xn_[j];
    x_[i] = s;
  }
}

double ShapedNoise::Step(Rng& rng) noexcept {
  const double w = rng.Normal();
  double y = dd_ * w;
  for (int i = 0; i < n_; ++i) y += cd_[i] * x_[i];
  for (int i = 0; i < n_; ++i) {
    double s = bd_[i] * w;
    for (int j = 0; j < n_; ++j) s += ad_[i * n_ + j] * x_[j];
    xn_[i] = s;
  }
  x_.swap(xn_);
  return scale_ * y;
}

double ShapedNoise::Psd(double f_hz) const {
  using cd = std::complex<double>;
  const cd z = std::exp(cd(0.0, TwoPi(f_hz) / fs_));
  Eigen::MatrixXcd M(n_, n_);
  Eigen::VectorXcd b(n_);
  for (int i = 0; i < n_; ++i) {
    b(i) = bd_[i];
    for (int j = 0; j < n_; ++j) M(i, j) = (i == j ? z : cd(0.0)) - ad_[i * n_ + j];
  }
  const Eigen::VectorXcd v = M.partialPivLu().solve(b);
  cd h = dd_;
  for (int i = 0; i < n_; ++i) h += cd_[i] * v(i);
  return 2.0 / fs_ * scale_ * scale_ * std::norm(h);
}

// ---------------------------------------------------------------------------------------------
Status BandLimitedNoiseParams::Validate() const {
  if (!(rms >= 0 && std::isfinite(rms))) return RangeError("band-limited noise", "rms", rms, "[0, inf)");
  if (!(sample_rate_hz > 0 && sample_rate_hz <= 1e9))
    return RangeError("band-limited noise", "sample_rate_hz", sample_rate_hz, "(0, 1e9] Hz");
  if (!(bandwidth_hz > 0 && bandwidth_hz < sample_rate_hz / 2))
    return RangeError("band-limited noise", "bandwidth_hz", bandwidth_hz,
                      "(0, " + FormatNumber(sample_rate_hz / 2) + ") Hz (below Nyquist)");
  if (!(order >= 1 && order <= 8)) return RangeError("band-limited noise", "order", order, "[1, 8]");
  return Status::Ok();
}

Result<BandLimitedNoiseParams> BandLimitedNoiseParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  BandLimitedNoiseParams p;
  if (r.has("rms") && r.has("peak_to_peak")) r.fail("peak_to_peak", "give either rms or peak_to_peak, not both");
  if (r.has("peak_to_peak"))
    p.rms = RmsFromPeakToPeak(r.number("peak_to_peak", 0, 1e300));
  else
    p.rms = r.number_or("rms", p.rms, 0, 1e300);
  p.bandwidth_hz = r.number_or("bandwidth_hz", p.bandwidth_hz, 1e-9, 1e9);
  p.order = r.integer_or("order", p.order, 1, 8);
  p.sample_rate_hz = r.number_or("sample_rate_hz", p.sample_rate_hz, 1e-9, 1e9);
  return FinishFromJson(r, std::move(p), path);
}

Status BandLimitedNoise::Configure(const BandLimitedNoiseParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  p_ = p;
  return f_.Configure(Butterworth(p.order, TwoPi(p.bandwidth_hz)), p.bandwidth_hz, p.rms > 0 ? p.rms : 1.0, p.sample_rate_hz);
}

// ---------------------------------------------------------------------------------------------
double ThermalForcePsd(double temperature_k, double k, double f0_hz, double q) {
  return 4.0 * kBoltzmann * temperature_k * k / (TwoPi(f0_hz) * q);
}

double ThermalDisplacementPsd(double temperature_k, double k, double f0_hz, double q, double f_hz) {
  const double r = f_hz / f0_hz;
  const double d = (1.0 - r * r) * (1.0 - r * r) + (r / q) * (r / q);
  return ThermalForcePsd(temperature_k, k, f0_hz, q) / (k * k) / d;
}

double ThermalRms(double temperature_k, double k) { return std::sqrt(kBoltzmann * temperature_k / k); }

double ThermalForceSigmaZoh(const ModalOscillator& o, double temperature_k, double dt_s) {
  signal::StateSpace s;
  s.A = Mat(2, 2);
  s.A << 0.0, 1.0, -o.stiffness_n_per_m / o.mass_kg, -o.damping_n_s_per_m / o.mass_kg;
  s.B = Mat(2, 1);
  s.B << 0.0, 1.0 / o.mass_kg;
  s.C = Mat(1, 2);
  s.C << 1.0, 0.0;
  s.D = Mat::Zero(1, 1);
  const signal::DiscreteStateSpace d = signal::ZohDiscretize(s, dt_s);
  const double var_unit = StationaryVariance(d.Ad, d.B0, d.C, 0.0);  // m^2 per N^2
  return std::sqrt(kBoltzmann * temperature_k / o.stiffness_n_per_m / var_unit);
}

Status ThermalForceNoise::Configure(const ModalOscillator& o, double temperature_k, double dt_s) {
  if (!(o.mass_kg > 0)) return RangeError("thermal noise", "mass_kg", o.mass_kg, "(0, inf)");
  if (!(o.stiffness_n_per_m > 0)) return RangeError("thermal noise", "stiffness_n_per_m", o.stiffness_n_per_m, "(0, inf)");
  if (!(o.damping_n_s_per_m > 0))
    return RangeError("thermal noise", "damping_n_s_per_m", o.damping_n_s_per_m, "(0, inf) (needs dissipation)");
  if (!(temperature_k >= 0 && temperature_k < 1e4)) return RangeError("thermal noise", "temperature_k", temperature_k, "[0, 1e4) K");
  if (!(dt_s > 0 && dt_s < 1)) return RangeError("thermal noise", "dt_s", dt_s, "(0, 1) s");
  sigma_ = temperature_k > 0 ? ThermalForceSigmaZoh(o, temperature_k, dt_s) : 0.0;
  return Status::Ok();
}

Status ThermalNoiseBank::Configure(const Cantilever& c, double temperature_k, double dt_s, double contact_stiffness_n_per_m) {
  if (!(contact_stiffness_n_per_m >= 0))
    return RangeError("thermal noise", "contact_stiffness_n_per_m", contact_stiffness_n_per_m, "[0, inf)");
  const Mat C = c.DampingMatrix();
  sigma_.assign(c.modes(), 0.0);
  for (int i = 0; i < c.modes(); ++i) {
    const FlexuralMode& m = c.flexural_modes()[i];
    ModalOscillator o{m.modal_mass_kg, m.modal_stiffness_n_per_m + m.phi_probe * m.phi_probe * contact_stiffness_n_per_m, C(i, i)};
    ThermalForceNoise t;
    Status s = t.Configure(o, temperature_k, dt_s);
    if (!s.ok()) return Status::Make(s.code(), s.message() + " (mode " + std::to_string(i + 1) + ")");
    sigma_[i] = t.sigma_n();
  }
  return Status::Ok();
}

void ThermalNoiseBank::Step(Rng& rng, double* forces_n) noexcept {
  for (size_t i = 0; i < sigma_.size(); ++i) forces_n[i] = sigma_[i] * rng.Normal();
}

// ---------------------------------------------------------------------------------------------
Status OpticalNoiseParams::Validate() const {
  const std::string w = "optical noise";
  if (!(power_on_cantilever_w >= 0 && power_on_cantilever_w <= 1))
    return RangeError(w, "power_on_cantilever_w", power_on_cantilever_w, "[0, 1] W");
  if (!(reflectivity >= 0 && reflectivity <= 1)) return RangeError(w, "reflectivity", reflectivity, "[0, 1]");
  if (!(power_on_detector_w >= 0 && power_on_detector_w <= 1)) return RangeError(w, "power_on_detector_w", power_on_detector_w, "[0, 1] W");
  if (!(wavelength_m > 1e-7 && wavelength_m < 1e-5)) return RangeError(w, "wavelength_m", wavelength_m, "(1e-7, 1e-5) m");
  if (!(rin_per_hz >= 0 && rin_per_hz < 1e-3)) return RangeError(w, "rin_per_hz", rin_per_hz, "[0, 1e-3) 1/Hz");
  if (!(responsivity_a_per_w >= 0 && responsivity_a_per_w <= 2))
    return RangeError(w, "responsivity_a_per_w", responsivity_a_per_w, "[0, 2] A/W");
  if (!(transimpedance_V_per_a > 0 && transimpedance_V_per_a <= 1e12))
    return RangeError(w, "transimpedance_v_per_a", transimpedance_V_per_a, "(0, 1e12] V/A");
  return Status::Ok();
}

Result<OpticalNoiseParams> OpticalNoiseParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  OpticalNoiseParams p;
  p.power_on_cantilever_w = r.number_or("power_on_cantilever_mw", p.power_on_cantilever_w * 1e3, 0, 1000) * 1e-3;
  p.reflectivity = r.number_or("reflectivity", p.reflectivity, 0, 1);
  p.power_on_detector_w = r.number_or("power_on_detector_mw", p.power_on_detector_w * 1e3, 0, 1000) * 1e-3;
  p.wavelength_m = r.number_or("wavelength_nm", p.wavelength_m * 1e9, 100, 10000) * 1e-9;
  p.rin_per_hz = r.number_or("rin_per_hz", p.rin_per_hz, 0, 1e-3);
  p.responsivity_a_per_w = r.number_or("responsivity_a_per_w", p.responsivity_a_per_w, 0, 2);
  p.transimpedance_V_per_a = r.number_or("transimpedance_v_per_a", p.transimpedance_V_per_a, 1e-12, 1e12);
  return FinishFromJson(r, std::move(p), path);
}

double OpticalNoiseParams::ShotCurrentPsd() const { return 2.0 * kElementaryCharge * PhotocurrentA(); }
double OpticalNoiseParams::ShotVoltagePsd() const { return ShotCurrentPsd() * transimpedance_V_per_a * transimpedance_V_per_a; }
double OpticalNoiseParams::BackActionMeanForceN() const { return (1.0 + reflectivity) * power_on_cantilever_w / kSpeedOfLight; }
double OpticalNoiseParams::BackActionForcePsd() const {
  const double hnu = kPlanck * kSpeedOfLight / wavelength_m;
  const double P = power_on_cantilever_w;
  const double g = (1.0 + reflectivity) / kSpeedOfLight;
  return g * g * (rin_per_hz * P * P + 2.0 * hnu * P);
}

// ---------------------------------------------------------------------------------------------
Status FloorVibrationParams::Validate() const {
  const std::string w = "floor vibration";
  if (!(rms_m >= 0 && rms_m < 1e-3)) return RangeError(w, "rms_m", rms_m, "[0, 1e-3) m");
  if (!(sample_rate_hz > 0 && sample_rate_hz <= 1e9)) return RangeError(w, "sample_rate_hz", sample_rate_hz, "(0, 1e9] Hz");
  if (!(f0_hz > 0 && f0_hz < sample_rate_hz / 2)) return RangeError(w, "f0_hz", f0_hz, "(0, " + FormatNumber(sample_rate_hz / 2) + ") Hz");
  if (shape == VibrationShape::kResonant && !(zeta > 0 && zeta <= 2)) return RangeError(w, "zeta", zeta, "(0, 2]");
  return Status::Ok();
}

Result<FloorVibrationParams> FloorVibrationParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  FloorVibrationParams p;
  p.rms_m = r.number_or("rms_nm", p.rms_m * 1e9, 0, 1e6) * 1e-9;
  const std::string s = r.choice_or("shape", "resonant", {"resonant", "one_over_f2"});
  p.shape = s == "one_over_f2" ? VibrationShape::kOneOverF2 : VibrationShape::kResonant;
  p.f0_hz = r.number_or("f0_hz", p.f0_hz, 1e-6, 1e9);
  if (p.shape == VibrationShape::kResonant) p.zeta = r.number_or("zeta", p.zeta, 1e-6, 2);
  p.sample_rate_hz = r.number_or("sample_rate_hz", p.sample_rate_hz, 1e-9, 1e9);
  return FinishFromJson(r, std::move(p), path);
}

Status FloorVibration::Configure(const FloorVibrationParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  p_ = p;
  const double w0 = TwoPi(p.f0_hz);
  const signal::StateSpace proto = p.shape == VibrationShape::kResonant ? SecondOrderLowPass(w0, p.zeta) : FirstOrderLowPass(w0);
  return f_.Configure(proto, p.f0_hz, p.rms_m > 0 ? p.rms_m : 1.0, p.sample_rate_hz);
}

// ---------------------------------------------------------------------------------------------
Status PinkNoiseParams::Validate() const {
  const std::string w = "1/f noise";
  if (!(psd_at_1hz >= 0 && std::isfinite(psd_at_1hz))) return RangeError(w, "psd_at_1hz", psd_at_1hz, "[0, inf)");
  if (!(sample_rate_hz > 0 && sample_rate_hz <= 1e9)) return RangeError(w, "sample_rate_hz", sample_rate_hz, "(0, 1e9] Hz");
  if (!(f_max_hz > 0 && f_max_hz < sample_rate_hz / 2))
    return RangeError(w, "f_max_hz", f_max_hz, "(0, " + FormatNumber(sample_rate_hz / 2) + ") Hz");
  if (!(f_min_hz > 0 && f_min_hz < f_max_hz)) return RangeError(w, "f_min_hz", f_min_hz, "(0, f_max_hz)");
  if (!(f_max_hz / f_min_hz <= 1e9)) return RangeError(w, "f_min_hz", f_min_hz, "f_max_hz / f_min_hz <= 1e9");
  if (!(sections_per_decade >= 1 && sections_per_decade <= 10)) return RangeError(w, "sections_per_decade", sections_per_decade, "[1, 10]");
  return Status::Ok();
}

Status PinkNoise::Configure(const PinkNoiseParams& p) {
  AFM_RETURN_IF_ERROR(p.Validate());
  p_ = p;
  const double T = 1.0 / p.sample_rate_hz;
  const double flo = p.f_min_hz / 10.0, fhi = std::min(10.0 * p.f_max_hz, p.sample_rate_hz / 4.0);
  const double step = std::pow(10.0, 1.0 / p.sections_per_decade);
  const double dln = std::log(step);
  a_.clear();
  b_.clear();
  for (double fk = flo; fk <= fhi * 1.0000001; fk *= step) {
    const double a = std::exp(-TwoPi(fk) * T);
    const double dc = (2.0 / kPi) * dln / fk;  // section DC PSD for a unit c (continuum limit)
    a_.push_back(a);
    b_.push_back((1.0 - a) * std::sqrt(dc / (2.0 * T)));
  }
  x_.assign(a_.size(), 0.0);
  gain_ = 1.0;
  const double fc = std::sqrt(p.f_min_hz * p.f_max_hz);
  const double raw = Psd(fc);
  gain_ = p.psd_at_1hz > 0 ? std::sqrt(p.psd_at_1hz / fc / raw) : 0.0;
  return Status::Ok();
}

double PinkNoise::Step(Rng& rng) noexcept {
  double y = 0.0;
  for (size_t k = 0; k < a_.size(); ++k) {
    y += x_[k];
    x_[k] = a_[k] * x_[k] + b_[k] * rng.Normal();
  }
  return gain_ * y;
}

void PinkNoise::ResetStationary(Rng& rng) noexcept {
  for (size_t k = 0; k < a_.size(); ++k) x_[k] = b_[k] / std::sqrt(1.0 - a_[k] * a_[k]) * rng.Normal();
}

double PinkNoise::Psd(double f_hz) const {
  const double T = 1.0 / p_.sample_rate_hz;
  const double th = TwoPi(f_hz) * T;
  double s = 0.0;
  for (size_t k = 0; k < a_.size(); ++k) {
    const double d = 1.0 - 2.0 * a_[k] * std::cos(th) + a_[k] * a_[k];  // |1 - a e^{-j th}|^2
    s += 2.0 * T * b_[k] * b_[k] / d;
  }
  return gain_ * gain_ * s;
}

double PinkNoise::Variance() const {
  double s = 0.0;
  for (size_t k = 0; k < a_.size(); ++k) s += b_[k] * b_[k] / (1.0 - a_[k] * a_[k]);
  return gain_ * gain_ * s;
}

// ---------------------------------------------------------------------------------------------
Status PiezoresistorParams::Validate() const {
  const std::string w = "piezoresistor";
  if (!(temperature_k > 0 && temperature_k < 2000)) return RangeError(w, "temperature_k", temperature_k, "(0, 2000) K");
  if (!(bias_V >= 0 && bias_V <= 100)) return RangeError(w, "bias_v", bias_V, "[0, 100] V");
  if (!(hooge_alpha >= 0 && hooge_alpha < 1)) return RangeError(w, "hooge_alpha", hooge_alpha, "[0, 1)");
  if (!(doping_m3 > 1e18 && doping_m3 < 1e28)) return RangeError(w, "doping_m3", doping_m3, "(1e18, 1e28) m^-3");
  if (!(mobility_m2_per_V_s > 1e-5 && mobility_m2_per_V_s < 1))
    return RangeError(w, "mobility_m2_per_v_s", mobility_m2_per_V_s, "(1e-5, 1) m^2/(V s)");
  if (!(length_m > 1e-6 && length_m < 1e-2)) return RangeError(w, "length_m", length_m, "(1e-6, 1e-2) m");
  if (!(leg_length_m > 0 && leg_length_m <= length_m)) return RangeError(w, "leg_length_m", leg_length_m, "(0, length_m]");
  if (!(thickness_m > 1e-9 && thickness_m < 1e-4)) return RangeError(w, "thickness_m", thickness_m, "(1e-9, 1e-4) m");
  if (!(doped_thickness_m > 0 && doped_thickness_m <= thickness_m))
    return RangeError(w, "doped_thickness_m", doped_thickness_m, "(0, thickness_m]");
  if (!(width_m > 1e-7 && width_m < 1e-3)) return RangeError(w, "width_m", width_m, "(1e-7, 1e-3) m");
  if (!(youngs_modulus_pa > 1e8 && youngs_modulus_pa < 1e12))
    return RangeError(w, "youngs_modulus_pa", youngs_modulus_pa, "(1e8, 1e12) Pa");
  if (!(piezo_coefficient_per_pa > 0 && piezo_coefficient_per_pa < 1e-7))
    return RangeError(w, "piezo_coefficient_per_pa", piezo_coefficient_per_pa, "(0, 1e-7) 1/Pa");
  return Status::Ok();
}

Result<PiezoresistorParams> PiezoresistorParams::FromJson(const Json& j, const std::string& path) {
  JsonReader r(j, path);
  PiezoresistorParams p;
  p.temperature_k = r.number_or("temperature_k", p.temperature_k, 1e-3, 2000);
  p.bias_V = r.number_or("bias_v", p.bias_V, 0, 100);
  p.hooge_alpha = r.number_or("hooge_alpha", p.hooge_alpha, 0, 1);
  p.doping_m3 = r.number_or("doping_cm3", p.doping_m3 * 1e-6, 1e12, 1e22) * 1e6;
  p.mobility_m2_per_V_s = r.number_or("mobility_cm2_per_v_s", p.mobility_m2_per_V_s * 1e4, 0.1, 1e4) * 1e-4;
  p.leg_length_m = r.number_or("leg_length_um", p.leg_length_m * 1e6, 1e-3, 1e4) * 1e-6;
  p.doped_thickness_m = r.number_or("doped_thickness_um", p.doped_thickness_m * 1e6, 1e-4, 100) * 1e-6;
  p.width_m = r.number_or("width_um", p.width_m * 1e6, 0.1, 1e3) * 1e-6;
  p.thickness_m = r.number_or("thickness_um", p.thickness_m * 1e6, 1e-3, 100) * 1e-6;
  p.length_m = r.number_or("length_um", p.length_m * 1e6, 1, 1e4) * 1e-6;
  p.youngs_modulus_pa = r.number_or("youngs_modulus_gpa", p.youngs_modulus_pa * 1e-9, 0.1, 1000) * 1e9;
  p.piezo_coefficient_per_pa = r.number_or("piezo_coefficient_per_pa", p.piezo_coefficient_per_pa, 1e-15, 1e-7);
  return FinishFromJson(r, std::move(p), path);
}

double PiezoresistorParams::ResistanceOhm() const {
  return 4.0 * leg_length_m / (kElementaryCharge * mobility_m2_per_V_s * doping_m3 * doped_thickness_m * width_m);
}
double PiezoresistorParams::Carriers() const { return doping_m3 * leg_length_m * doped_thickness_m * width_m; }
double PiezoresistorParams::JohnsonPsd() const { return 4.0 * kBoltzmann * temperature_k * ResistanceOhm(); }
double PiezoresistorParams::JohnsonRms(double fmin, double fmax) const { return std::sqrt(JohnsonPsd() * (fmax - fmin)); }
double PiezoresistorParams::HoogePsd(double f) const { return hooge_alpha * bias_V * bias_V / (Carriers() * f); }
double PiezoresistorParams::HoogeRms(double fmin, double fmax) const {
  return std::sqrt(hooge_alpha * bias_V * bias_V / Carriers() * std::log(fmax / fmin));
}
double PiezoresistorParams::SensitivityVPerM() const {
  const double dr_per_z = 3.0 * piezo_coefficient_per_pa * youngs_modulus_pa * thickness_m * (length_m - leg_length_m / 2.0) /
                          (2.0 * length_m * length_m * length_m);
  return bias_V / 4.0 * dr_per_z;
}
double PiezoresistorParams::ThermomechanicalRms(double k, double f0, double q, double fmin, double fmax) const {
  return std::sqrt(4.0 * kBoltzmann * temperature_k * (fmax - fmin) / (k * TwoPi(f0) * q));
}
double PiezoresistorParams::MinimumDetectableDisplacement(double k, double f0, double q, double fmin, double fmax) const {
  const double v2 = JohnsonPsd() * (fmax - fmin) + hooge_alpha * bias_V * bias_V / Carriers() * std::log(fmax / fmin);
  const double s = SensitivityVPerM();
  const double zt = ThermomechanicalRms(k, f0, q, fmin, fmax);
  return std::sqrt(v2 / (s * s) + zt * zt);
}

Status PiezoresistorNoise::Configure(const PiezoresistorParams& p, double fmin, double fmax, double fs) {
  AFM_RETURN_IF_ERROR(p.Validate());
  AFM_RETURN_IF_ERROR(johnson_.Configure(p.JohnsonPsd(), fs));
  PinkNoiseParams pp;
  pp.psd_at_1hz = p.hooge_alpha * p.bias_V * p.bias_V / p.Carriers();
  pp.f_min_hz = fmin;
  pp.f_max_hz = fmax;
  pp.sample_rate_hz = fs;
  return hooge_.Configure(pp);
}

}  // namespace afm::physics
