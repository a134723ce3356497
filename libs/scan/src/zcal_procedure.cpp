// Full-range vertical calibration (thesis Ch. 3); contract in zcal_procedure.hpp.
#include "afm/scan/zcal_procedure.hpp"

#include <Eigen/Dense>
#include <cmath>
#include <complex>

#include "afm/core/units.hpp"
#include "afm/physics/modal_plant.hpp"
#include "afm/physics/zcal_cantilever.hpp"

namespace afm::scan {

namespace {

// The bridge of a plant driven by Vz = A sin(2 pi f t) after settle_s; the fundamental's amplitude
// of its record over `periods` (least squares on 1, sin, cos). Advances *t_s by the run.
double DriveFundamental(physics::ModalPlant& p, double a_V, double f_hz, const ZCalOptions& o, double* t_s) {
  const double dt = p.sample_period_s();
  const long settle = static_cast<long>(std::llround(o.settle_s / dt));
  const long n = static_cast<long>(std::llround(o.periods / f_hz / dt));
  physics::PlantInput in;
  physics::PlantOutput out;
  Eigen::Matrix3d N = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (long k = 0; k < settle + n; ++k) {
    // z_p(t_{k+1}) follows the command held over [t_k, t_{k+1}): the phase of sample k + 1.
    in.vz_V = std::clamp(a_V * std::sin(TwoPi(f_hz) * static_cast<double>(k) * dt), -10.0, 10.0);
    p.Step(in, &out);
    if (k < settle) continue;
    const double ph = TwoPi(f_hz) * static_cast<double>(k + 1) * dt;
    const Eigen::Vector3d r(1.0, std::sin(ph), std::cos(ph));
    N += r * r.transpose();
    b += r * out.zcal_V;
  }
  *t_s += static_cast<double>(settle + n) * dt;
  const Eigen::Vector3d c = N.ldlt().solve(b);
  return std::hypot(c[1], c[2]);
}

double RestMean(physics::ModalPlant& p, double rest_s, double* t_s) {
  const double dt = p.sample_period_s();
  const long n = static_cast<long>(std::llround(rest_s / dt));
  physics::PlantInput in;
  physics::PlantOutput out;
  double s = 0;
  for (long k = 0; k < n; ++k) {
    p.Step(in, &out);
    s += out.zcal_V;
  }
  *t_s += static_cast<double>(n) * dt;
  return s / static_cast<double>(n);
}

// The cantilever's response shape w^2 / |w_c^2 - w^2 + j w w_c / Q| (3.1).
double Shape(double f_hz, double fc_hz, double q) {
  const double r = f_hz / fc_hz;
  return r * r / std::hypot(1 - r * r, r / q);
}

// Fundamental coefficient of sin^k (k odd): C(k, (k-1)/2) / 2^(k-1).
double SinPowerFundamental(int k) {
  double c = 1;
  const int m = (k - 1) / 2;
  for (int i = 1; i <= m; ++i) c = c * (k - m + i) / i;
  return c / std::ldexp(1.0, k - 1);
}

}  // namespace

bool ZCalOptions::IsValid(std::string* why) const {
  auto bad = [&](const char* f, const char* range) {
    if (why) *why = std::string(f) + ": out of range (allowed " + range + ")";
    return false;
  };
  if (!(coarse_retract_um >= 2 && coarse_retract_um <= 1000)) return bad("coarse_retract_um", "[2, 1000] um");
  if (!(rest_s >= 0.05 && rest_s <= 60)) return bad("rest_s", "[0.05, 60] s");
  if (!(sweep_amplitude_V > 0 && sweep_amplitude_V <= 10)) return bad("sweep_amplitude_V", "(0, 10] V");
  if (!(sweep_f_min_hz > 0 && sweep_f_min_hz < sweep_f_max_hz)) return bad("sweep_f_min_hz", "(0, sweep_f_max_hz)");
  if (!(sweep_f_max_hz <= 1e5)) return bad("sweep_f_max_hz", "(sweep_f_min_hz, fs / 4]");
  if (sweep_points < 4 || sweep_points > 100) return bad("sweep_points", "[4, 100]");
  if (!(drive_hz > 0 && drive_hz <= 1e5)) return bad("drive_hz", "(0, fs / 20]");
  if (amplitudes_V.size() < 3 || amplitudes_V.size() > 200) return bad("amplitudes_V", "3 to 200 amplitudes, each (0, 10] V");
  for (double a : amplitudes_V)
    if (!(a > 0 && a <= 10)) return bad("amplitudes_V", "3 to 200 amplitudes, each (0, 10] V");
  if (!(periods >= 4 && periods <= 1e5)) return bad("periods", "[4, 1e5]");
  if (!(settle_s >= 0 && settle_s <= 10)) return bad("settle_s", "[0, 10] s");
  if (poly_degree < 1 || poly_degree > 11 || poly_degree % 2 == 0) return bad("poly_degree", "odd, [1, 11]");
  if (!(small_range_fraction > 0 && small_range_fraction <= 1)) return bad("small_range_fraction", "(0, 1]");
  return true;
}

double ZCalResult::Map(double v) const {
  double z = 0, p = v;
  for (double c : coeff) {
    z += c * p;
    p *= v * v;
  }
  return z;
}

Json ZCalResult::ToJson() const {
  return Json{{"schema", "afm-zcal/1"},
              {"accel_sensitivity_V_per_m_s2", accel_sensitivity_V_per_m_s2},
              {"rest", {{"v_up_V", v_up_V}, {"v_down_V", v_down_V}}},
              {"cantilever", {{"f_c_hz", f_c_hz}, {"q", q}}},
              {"sweep", {{"f_hz", sweep_f_hz}, {"ratio_V_per_V", sweep_ratio}}},
              {"amplitude_sweep", {{"amplitude_V", amplitude_V}, {"fundamental_m", fundamental_m}}},
              {"map", {{"form", "z_p(Vz) = sum c_k Vz^k, k odd"}, {"coeff_m_per_V_k", coeff}}},
              {"k_conventional_m_per_V", k_conventional_m_per_V},
              {"k_small_range_m_per_V", k_small_range_m_per_V},
              {"instrument_s", instrument_s}};
}

Result<ZCalResult> RunZCalibration(const physics::Profile& profile, const ZCalOptions& o) {
  if (std::string why; !o.IsValid(&why)) return Status::InvalidArgument("zcal." + why);
  if (profile.kind != "modal" || !profile.modal.has_zcal)
    return Status::FailedPrecondition("zcal: profile '" + profile.name +
                                      "' has no calibration cantilever (a modal profile with a \"zcal\" section, e.g. thesis-rig-zcal)");
  physics::ModalPlantParams up = profile.modal;
  up.gap0_m += o.coarse_retract_um * 1e-6;  // step 0: far from the sample
  physics::ModalPlantParams down = up;
  down.zcal.orientation = -up.zcal.orientation;
  auto pu = physics::ModalPlant::Create(up, nullptr);
  if (!pu.ok()) return pu.status();
  auto pd = physics::ModalPlant::Create(down, nullptr);
  if (!pd.ok()) return pd.status();
  physics::ModalPlant& plant = **pu;
  const double fs = 1.0 / plant.sample_period_s();
  if (!(o.sweep_f_max_hz <= fs / 4)) return Status::InvalidArgument("zcal.sweep_f_max_hz: above fs / 4 (" + FormatNumber(fs / 4) + " Hz)");
  if (!(o.drive_hz <= fs / 20)) return Status::InvalidArgument("zcal.drive_hz: above fs / 20 (" + FormatNumber(fs / 20) + " Hz)");
  plant.Reset(o.seed);
  (*pd)->Reset(o.seed + 1);
  ZCalResult r;
  double t = 0;
  // Step 1.
  r.v_up_V = RestMean(plant, o.rest_s, &t);
  r.v_down_V = RestMean(**pd, o.rest_s, &t);
  r.accel_sensitivity_V_per_m_s2 = (r.v_down_V - r.v_up_V) / (2.0 * up.zcal.orientation * physics::ZCalCantileverParams::kGravity_m_s2);
  if (!(r.accel_sensitivity_V_per_m_s2 > 0))
    return Status::FailedPrecondition("zcal: the flip did not change the bridge's output (" + FormatNumber(r.v_up_V) + " V / " +
                                      FormatNumber(r.v_down_V) + " V): no acceleration sensitivity");
  // Step 2.
  for (int i = 0; i < o.sweep_points; ++i) {
    const double f = o.sweep_f_min_hz * std::pow(o.sweep_f_max_hz / o.sweep_f_min_hz, static_cast<double>(i) / (o.sweep_points - 1));
    r.sweep_f_hz.push_back(f);
    r.sweep_ratio.push_back(DriveFundamental(plant, o.sweep_amplitude_V, f, o, &t) / o.sweep_amplitude_V);
  }
  auto cost = [&](double fc, double q) {
    double s1 = 0, s2 = 0;
    for (size_t i = 0; i < r.sweep_f_hz.size(); ++i) {
      const double g = Shape(r.sweep_f_hz[i], fc, q) / r.sweep_ratio[i];
      s1 += g;
      s2 += g * g;
    }
    const double K = s1 / s2;  // minimises sum (1 - g / (R / K))^2 over 1/K
    double c = 0;
    for (size_t i = 0; i < r.sweep_f_hz.size(); ++i) c += std::pow(1.0 - K * Shape(r.sweep_f_hz[i], fc, q) / r.sweep_ratio[i], 2);
    return c;
  };
  double lf0 = std::log(o.sweep_f_min_hz), lf1 = std::log(o.sweep_f_max_hz), lq0 = std::log(0.5), lq1 = std::log(1e3);
  double best = INFINITY, bf = 0, bq = 0;
  for (int pass = 0; pass < 4; ++pass) {
    const int nf = 200, nq = 200;
    for (int i = 0; i <= nf; ++i)
      for (int j = 0; j <= nq; ++j) {
        const double lf = lf0 + (lf1 - lf0) * i / nf, lq = lq0 + (lq1 - lq0) * j / nq;
        const double c = cost(std::exp(lf), std::exp(lq));
        if (c < best) best = c, bf = lf, bq = lq;
      }
    const double wf = 3 * (lf1 - lf0) / nf, wq = 3 * (lq1 - lq0) / nq;
    lf0 = bf - wf, lf1 = bf + wf, lq0 = bq - wq, lq1 = bq + wq;
  }
  r.f_c_hz = std::exp(bf);
  r.q = std::exp(bq);
  // Step 3.
  const double w = TwoPi(o.drive_hz), rr = o.drive_hz / r.f_c_hz;
  const double gain = std::hypot(1 - rr * rr, rr / r.q) / (r.accel_sensitivity_V_per_m_s2 * w * w);
  for (double a : o.amplitudes_V) {
    r.amplitude_V.push_back(a);
    r.fundamental_m.push_back(DriveFundamental(plant, a, o.drive_hz, o, &t) * gain);
  }
  // Step 4: F(A) = sum c_k b_k A^k, least squares in F (the bridge's noise gives every F the
  // same absolute error, about 2.4 nm on thesis-rig-zcal's defaults: weighting by 1 / F would
  // hand the map to the noisiest, smallest amplitudes).
  const int nc = (o.poly_degree + 1) / 2;
  if (static_cast<int>(r.amplitude_V.size()) < nc)
    return Status::InvalidArgument("zcal.amplitudes_V: fewer amplitudes than the map's coefficients (" + std::to_string(nc) + ")");
  Eigen::MatrixXd X(r.amplitude_V.size(), nc);
  Eigen::VectorXd y(static_cast<Eigen::Index>(r.amplitude_V.size()));
  for (size_t i = 0; i < r.amplitude_V.size(); ++i) {
    y[static_cast<Eigen::Index>(i)] = r.fundamental_m[i];
    for (int k = 0; k < nc; ++k) {
      const int deg = 2 * k + 1;
      X(static_cast<Eigen::Index>(i), k) = SinPowerFundamental(deg) * std::pow(r.amplitude_V[i], deg);
    }
  }
  const Eigen::VectorXd c = X.colPivHouseholderQr().solve(y);
  r.coeff.assign(c.data(), c.data() + nc);
  // Step 5.
  double amax = 0;
  for (double a : r.amplitude_V) amax = std::max(amax, a);
  double sxy = 0, sxx = 0;
  for (size_t i = 0; i < r.amplitude_V.size(); ++i)
    if (r.amplitude_V[i] <= o.small_range_fraction * amax + 1e-12) {
      sxy += r.amplitude_V[i] * r.fundamental_m[i];
      sxx += r.amplitude_V[i] * r.amplitude_V[i];
    }
  if (!(sxx > 0))
    return Status::InvalidArgument("zcal.small_range_fraction: no amplitude at or below " + FormatNumber(o.small_range_fraction) +
                                   " of the largest");
  r.k_small_range_m_per_V = sxy / sxx;
  r.k_conventional_m_per_V = plant.k_zp_m_per_V();
  r.instrument_s = t;
  return r;
}

}  // namespace afm::scan
