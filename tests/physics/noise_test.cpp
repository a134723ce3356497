// Noise generators (thesis 2.5, Ch. 3, 6.9.2): thermal noise through an exact ZOH simulation
// reproduces <z^2> = kB T / k within statistical error (tolerance from the number of independent
// samples), the held thermal force tends to the 4 kB T b PSD, band-limited noise has its RMS and
// -3 dB bandwidth, the p-p = 6 RMS convention holds for the Gaussian samples, 1/f noise follows c/f,
// floor vibration has its RMS and spectral shape, and the Ch. 3 formulas are self-consistent.
#include <gtest/gtest.h>

#include <cmath>
#include <unsupported/Eigen/FFT>
#include <vector>

#include "afm/core/units.hpp"
#include "afm/physics/cantilever.hpp"
#include "afm/physics/noise.hpp"

using namespace afm;
using namespace afm::physics;

namespace {

// Welch estimate (Hann, 50 % overlap, linear detrend) of the one-sided PSD; bin k at k fs / nseg.
std::vector<double> Welch(const std::vector<double>& x, int nseg, double fs) {
  Eigen::FFT<double> fft;
  std::vector<double> w(nseg), seg(nseg), psd(nseg / 2 + 1, 0.0);
  double wss = 0;
  for (int i = 0; i < nseg; ++i) {
    w[i] = 0.5 - 0.5 * std::cos(2 * kPi * i / nseg);
    wss += w[i] * w[i];
  }
  int count = 0;
  std::vector<std::complex<double>> X;
  for (size_t start = 0; start + nseg <= x.size(); start += nseg / 2) {
    // Linear detrend of each segment (keeps slow 1/f components out of the window's sidelobes).
    double sx = 0, sxy = 0, sy = 0, sxx = 0;
    for (int i = 0; i < nseg; ++i) {
      sx += i;
      sy += x[start + i];
      sxy += i * x[start + i];
      sxx += double(i) * i;
    }
    const double slope = (nseg * sxy - sx * sy) / (nseg * sxx - sx * sx), icpt = (sy - slope * sx) / nseg;
    for (int i = 0; i < nseg; ++i) seg[i] = (x[start + i] - icpt - slope * i) * w[i];
    fft.fwd(X, seg);
    for (int k = 0; k <= nseg / 2; ++k) psd[k] += std::norm(X[k]);
    ++count;
  }
  for (int k = 0; k <= nseg / 2; ++k) psd[k] *= (k == 0 || k == nseg / 2 ? 1.0 : 2.0) / (fs * wss * count);
  return psd;
}

double Variance(const std::vector<double>& x) {
  double m = 0, s = 0;
  for (double v : x) m += v;
  m /= x.size();
  for (double v : x) s += (v - m) * (v - m);
  return s / x.size();
}

}  // namespace

TEST(ThermalNoise, ZohSimulatedModeHasEquipartitionVariance) {
  // Appendix A cantilever, mode 1 (11.5 kHz, zeta = 0.0101), 60 kHz sampling.
  auto c = *Cantilever::Create(*BuiltInCantilever("appendix_a"));
  const FlexuralMode& m = c.flexural_modes()[0];
  const double T = 295.0, dt = 1.0 / 60e3;
  const double b = c.DampingMatrix()(0, 0);
  ModalOscillator o{m.modal_mass_kg, m.modal_stiffness_n_per_m, b};
  ThermalForceNoise gen;
  ASSERT_TRUE(gen.Configure(o, T, dt).ok());

  signal::StateSpace s;
  s.A = signal::Mat(2, 2);
  s.A << 0, 1, -o.stiffness_n_per_m / o.mass_kg, -b / o.mass_kg;
  s.B = signal::Mat(2, 1);
  s.B << 0, 1 / o.mass_kg;
  s.C = signal::Mat(1, 2);
  s.C << 1, 0;
  s.D = signal::Mat::Zero(1, 1);
  signal::LtiStepper st(signal::ZohDiscretize(s, dt));
  Rng rng(42, "thermal");
  const int warm = 60000, N = 3000000;  // 50 s
  double acc = 0;
  for (int k = 0; k < warm + N; ++k) {
    const double z = st.Step(gen.Step(rng));
    if (k >= warm) acc += z * z;
  }
  const double var = acc / N, expect = kBoltzmann * T / o.stiffness_n_per_m;
  // Relative standard deviation of a variance estimate of an oscillator's output over a record of
  // duration D: sqrt(1 / (zeta w0 D)) (correlation time 1/(zeta w0); D zeta w0 = 36600 "independent
  // samples" here). Tolerance: 4 standard deviations (2.1 % in variance, 1.0 % in RMS).
  const double rel_sd = 1.0 / std::sqrt(m.zeta * m.omega_rad_s * N * dt);
  EXPECT_NEAR(var / expect, 1.0, 4 * rel_sd) << "rel sd " << rel_sd;
  std::printf("thermal: measured RMS %.4g m, sqrt(kB T/k) %.4g m, ratio %.5f (4 sd = %.4f)\n", std::sqrt(var), std::sqrt(expect),
              std::sqrt(var / expect), 2 * rel_sd);
}

TEST(ThermalNoise, HeldForceTendsToTheFluctuationDissipationPsd) {
  // S_F = 4 kB T b one-sided; a white held sequence of that PSD has sigma^2 = S_F / (2 dt).
  const double T = 300, m = 1e-11, k = 0.04, b = 2 * 0.01 * std::sqrt(k * m);
  ModalOscillator o{m, k, b};
  const double f0 = std::sqrt(k / m) / (2 * kPi), q = 1 / (2 * 0.01);
  EXPECT_NEAR(ThermalForcePsd(T, k, f0, q), 4 * kBoltzmann * T * b, 1e-12 * 4 * kBoltzmann * T * b);
  for (double f0dt : {1e-3, 1e-2}) {
    const double dt = f0dt / f0;
    const double ideal = std::sqrt(4 * kBoltzmann * T * b / (2 * dt));
    EXPECT_NEAR(ThermalForceSigmaZoh(o, T, dt) / ideal, 1.0, 20 * f0dt * f0dt + 1e-4) << f0dt;
  }
  // The thesis rig (11.5 kHz at 60 kHz): the ZOH needs a stronger held force (droop at f0).
  const double dt = 1 / 60e3, mm = 0.038 * 1.03 / std::pow(2 * kPi * 11.5e3, 2);
  ModalOscillator r{mm, 0.038 * 1.03, 2 * 0.0101 * std::sqrt(0.038 * 1.03 * mm)};
  const double ratio = ThermalForceSigmaZoh(r, T, dt) / std::sqrt(4 * kBoltzmann * T * r.damping_n_s_per_m / (2 * dt));
  std::printf("ZOH held-force sigma / sqrt(S_F/(2 dt)) at 11.5 kHz, 60 kHz: %.4f\n", ratio);
  EXPECT_GT(ratio, 1.0);
  EXPECT_LT(ratio, 1.15);
  // Spectrum: Eq. 3.8 below resonance, Q^2 times it at resonance.
  EXPECT_NEAR(ThermalDisplacementPsd(T, k, f0, q, 1e-6 * f0) / (4 * kBoltzmann * T / (k * 2 * kPi * f0 * q)), 1.0, 1e-9);
  EXPECT_NEAR(ThermalDisplacementPsd(T, k, f0, q, f0) / (4 * kBoltzmann * T * q / (k * 2 * kPi * f0)), 1.0, 1e-9);
}

TEST(ThermalNoise, BankOnAllModesGivesKbTOverKcAtTheTip) {
  // Three modes (11.5, 72, 202 kHz; the upper two above Nyquist but exactly ZOH-discretised);
  // the summed tip variance is kB T sum 1/k_i (-> kB T / kc).
  auto c = *Cantilever::Create(*BuiltInCantilever("appendix_a"));
  const double T = 295, dt = 1 / 60e3;
  ThermalNoiseBank bank;
  ASSERT_TRUE(bank.Configure(c, T, dt).ok());
  const signal::StateSpace ss = c.StateSpace();
  signal::LtiStepper st(signal::ZohDiscretize(ss, dt));
  std::vector<double> u(ss.inputs(), 0.0), y(ss.outputs(), 0.0);
  Rng rng(7, "bank");
  const int warm = 60000, N = 1500000;
  double acc = 0;
  for (int k = 0; k < warm + N; ++k) {
    bank.Step(rng, u.data() + cantilever_io::kModalForce0);
    st.Step(u.data(), y.data());
    if (k >= warm) acc += y[0] * y[0];
  }
  const double expect = kBoltzmann * T * c.ModalStaticCompliance();
  const double rel_sd = 1.0 / std::sqrt(c.flexural_modes()[0].zeta * c.flexural_modes()[0].omega_rad_s * N * dt);
  EXPECT_NEAR(acc / N / expect, 1.0, 4 * rel_sd);
  EXPECT_NEAR(expect * c.static_stiffness_n_per_m() / (kBoltzmann * T), 1.0, 0.03);  // 3 modes: -2.4 %
}

TEST(BandLimitedNoise, RmsBandwidthAndPeakToPeakConvention) {
  // Thesis 6.9.2: 2 A p-p within 10 kHz at 60 kHz: 0.33 A RMS with p-p = 6 RMS.
  EXPECT_NEAR(PeakToPeakFromRms(RmsFromPeakToPeak(2.0 * kAngstrom)), 2.0 * kAngstrom, 1e-24);
  BandLimitedNoiseParams p;
  p.rms = RmsFromPeakToPeak(2.0 * kAngstrom);
  EXPECT_NEAR(p.rms / kAngstrom, 0.3333, 1e-3);
  p.bandwidth_hz = 10e3;
  p.sample_rate_hz = 60e3;
  p.order = 2;
  BandLimitedNoise n;
  ASSERT_TRUE(n.Configure(p).ok());
  // The discrete PSD integrates to the variance, and is -3 dB at the bandwidth.
  double integ = 0;
  const int K = 200000;
  for (int k = 0; k < K; ++k) integ += n.Psd((k + 0.5) * 30e3 / K) * 30e3 / K;
  EXPECT_NEAR(integ / (p.rms * p.rms), 1.0, 1e-6);
  EXPECT_NEAR(n.Psd(10e3) / n.Psd(0.0), 0.5, 1e-9);

  Rng rng(3, "blwn");
  n.ResetStationary(rng);
  const int N = 1 << 21;
  std::vector<double> x(N);
  int inside = 0;
  for (int k = 0; k < N; ++k) {
    x[k] = n.Step(rng);
    inside += std::fabs(x[k]) <= kCrestFactor * p.rms;
  }
  // Independent-sample count from the PSD: var(sigma^2 estimate)/sigma^4 = 2 sum rho_k^2 / N,
  // sum rho_k^2 = (fs/2) int S^2 df / sigma^4.
  double s2 = 0;
  for (int k = 0; k < K; ++k) s2 += std::pow(n.Psd((k + 0.5) * 30e3 / K), 2) * 30e3 / K;
  const double sum_rho2 = 30e3 * s2 / std::pow(p.rms, 4);
  const double rel_sd = std::sqrt(2 * sum_rho2 / N);
  EXPECT_NEAR(Variance(x) / (p.rms * p.rms), 1.0, 4 * rel_sd);
  // Crest-factor convention: 99.73 % of Gaussian samples within +-3 RMS (4 sd of a binomial count
  // with the same correlation inflation).
  const double frac = static_cast<double>(inside) / N;
  EXPECT_NEAR(frac, 0.9973, 4 * std::sqrt(0.0027 * 0.9973 * sum_rho2 / N) + 1e-4);
  // Measured spectrum: Welch, 2048-point segments (about 2000 averages, 2.2 % per bin).
  const int nseg = 2048;
  const std::vector<double> S = Welch(x, nseg, 60e3);
  auto band = [&](double f) {  // average of 5 bins around f
    const int k0 = static_cast<int>(std::lround(f * nseg / 60e3));
    double a = 0;
    for (int k = k0 - 2; k <= k0 + 2; ++k) a += S[k];
    return a / 5;
  };
  double low = 0;
  for (int k = 2; k < 30; ++k) low += S[k] / 28;
  EXPECT_NEAR(band(10e3) / low, 0.5, 0.03);  // -3 dB at the bandwidth
  for (double f : {2e3, 8e3, 12e3, 20e3}) EXPECT_NEAR(band(f) / n.Psd(f), 1.0, 0.05) << f;
  std::printf("band-limited: RMS %.4g A (target %.4g), in +-3 RMS %.4f %%, PSD(10k)/PSD(low) %.3f, ENBW %.0f Hz\n",
              std::sqrt(Variance(x)) / kAngstrom, p.rms / kAngstrom, 100 * frac, band(10e3) / low, n.EquivalentNoiseBandwidthHz());
}

TEST(BandLimitedNoise, ValidateNamesTheField) {
  BandLimitedNoiseParams p;
  p.bandwidth_hz = 40e3;
  EXPECT_NE(p.Validate().message().find("bandwidth_hz"), std::string::npos);
  auto r = BandLimitedNoiseParams::FromJson(Json::parse(R"({"peak_to_peak": 2e-10, "rms": 1e-10})"), "noise");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("noise.peak_to_peak"), std::string::npos) << r.message();
  r = BandLimitedNoiseParams::FromJson(Json::parse(R"({"peak_to_peak": 2e-10, "bandwith_hz": 1})"), "noise");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("noise.bandwith_hz"), std::string::npos) << r.message();
  r = BandLimitedNoiseParams::FromJson(Json::parse(R"({"peak_to_peak": 6, "order": 3})"), "noise");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_NEAR(r->rms, 1.0, 1e-15);
}

TEST(PinkNoise, FollowsOneOverFAndItsVariance) {
  PinkNoiseParams p;
  p.psd_at_1hz = 1e-12;  // V^2
  p.f_min_hz = 1;
  p.f_max_hz = 1000;
  p.sample_rate_hz = 60e3;
  PinkNoise g;
  ASSERT_TRUE(g.Configure(p).ok());
  double worst = 0;
  for (double f = 1; f <= 1000; f *= 1.07) worst = std::max(worst, std::fabs(10 * std::log10(g.Psd(f) * f / 1e-12)));
  std::printf("1/f: max deviation from c/f over 1 Hz - 1 kHz: %.3f dB with %d sections\n", worst, g.sections());
  EXPECT_LT(worst, 0.25);
  // Simulated variance vs the generator's own total variance (dominated by the slowest section,
  // corner 0.1 Hz: correlation time 1.6 s; 200 s record -> ~60 independent samples -> use 30 %).
  Rng rng(11, "pink");
  g.ResetStationary(rng);
  const int N = 2000000;
  double acc = 0, mean = 0;
  std::vector<double> x(N);
  for (int k = 0; k < N; ++k) {
    x[k] = g.Step(rng);
    mean += x[k];
  }
  mean /= N;
  for (double v : x) acc += (v - mean) * (v - mean);
  EXPECT_NEAR(acc / N / g.Variance(), 1.0, 0.3);
  // Measured spectrum (Welch, 16384-point segments, 243 averages: 6.4 % per bin, 2.4 % over 7 bins)
  // against the generator's PSD, bin by bin.
  const int nseg = 16384;
  const std::vector<double> S = Welch(x, nseg, 60e3);
  for (double f : {60.0, 100.0, 300.0, 1000.0}) {
    const int k0 = static_cast<int>(std::lround(f * nseg / 60e3));
    double meas = 0, model = 0;
    for (int k = k0 - 3; k <= k0 + 3; ++k) {
      meas += S[k];
      model += g.Psd(k * 60e3 / nseg);
    }
    EXPECT_NEAR(meas / model, 1.0, 0.08) << f;
  }
}

TEST(FloorVibration, RmsAndShape) {
  FloorVibrationParams p;  // resonant 15 Hz, zeta 0.1, 0.5 nm
  FloorVibration v;
  ASSERT_TRUE(v.Configure(p).ok());
  EXPECT_NEAR(v.Psd(15.0) / v.Psd(0.5), 1.0 / (4 * 0.01), 0.5);  // resonance peak 1/(2 zeta)^2
  // f^-4 above: the analog |H|^2 = 1/((1 - r^2)^2 + (2 zeta r)^2); the bilinear map warps
  // frequency by (fs/(pi f)) tan(pi f / fs) (0.8 % at 1.5 kHz), so 2 % tolerance.
  auto h2 = [](double r) { return 1.0 / (std::pow(1 - r * r, 2) + std::pow(0.2 * r, 2)); };
  EXPECT_NEAR((v.Psd(150) / v.Psd(1500)) / (h2(10) / h2(100)), 1.0, 0.02);
  FloorVibrationParams q = p;
  q.shape = VibrationShape::kOneOverF2;
  q.f0_hz = 5;
  FloorVibration w;
  ASSERT_TRUE(w.Configure(q).ok());
  EXPECT_NEAR(w.Psd(100) / w.Psd(1000), 100.0, 2.0);  // 1/f^2 above the corner
  EXPECT_NEAR(w.Psd(0.0) / w.Psd(5.0), 2.0, 1e-3);    // corner at f0
  Rng rng(5, "floor");
  w.ResetStationary(rng);
  // Corner 5 Hz: correlation time 1/(2 pi 5) = 32 ms; 100 s -> var(sigma^2)/sigma^4 = 2 tau / D.
  const int N = 6000000;
  double acc = 0;
  for (int k = 0; k < N; ++k) {
    const double z = w.Step(rng);
    acc += z * z;
  }
  const double rel_sd = std::sqrt(2 * (1 / (2 * kPi * 5.0)) / (N / 60e3));
  EXPECT_NEAR(acc / N / (q.rms_m * q.rms_m), 1.0, 4 * rel_sd);
  auto bad = FloorVibrationParams::FromJson(Json::parse(R"({"shape": "pink"})"), "floor");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("floor.shape"), std::string::npos);
}

TEST(OpticalNoise, ShotAndBackAction) {
  OpticalNoiseParams o;
  const double I = 0.45 * 0.5e-3;
  EXPECT_NEAR(o.ShotCurrentPsd(), 2 * kElementaryCharge * I, 1e-30);
  // Shot noise grows with sqrt(P) while the signal grows with P.
  OpticalNoiseParams o2 = o;
  o2.power_on_detector_w *= 4;
  EXPECT_NEAR(o2.ShotVoltagePsd() / o.ShotVoltagePsd(), 4.0, 1e-12);
  WhiteNoise wn;
  ASSERT_TRUE(wn.Configure(o.ShotVoltagePsd(), 60e3).ok());
  EXPECT_NEAR(wn.sigma() * wn.sigma(), o.ShotVoltagePsd() * 30e3, 1e-25);
  // Radiation pressure (1 + r) P / c: 6.3 pN for 1 mW at r = 0.9; its white force noise is many
  // orders below the thermal force noise of the Appendix A cantilever (Q = 50).
  EXPECT_NEAR(o.BackActionMeanForceN(), 1.9e-3 / kSpeedOfLight, 1e-20);
  const double thermal = ThermalForcePsd(295, 0.038, 11.5e3, 50);
  EXPECT_LT(o.BackActionForcePsd(), 1e-6 * thermal);
  OpticalNoiseParams bad = o;
  bad.reflectivity = 1.5;
  EXPECT_NE(bad.Validate().message().find("reflectivity"), std::string::npos);
}

TEST(Piezoresistor, ChapterThreeFormulas) {
  PiezoresistorParams p;
  // Eq. 3.5: V_J^2 = 16 kB T L_leg (f_max - f_min) / (w t_d q mu p) equals 4 kB T R df.
  const double df = 300;
  const double eq35 = 16 * kBoltzmann * p.temperature_k * p.leg_length_m * df /
                      (p.width_m * p.doped_thickness_m * kElementaryCharge * p.mobility_m2_per_V_s * p.doping_m3);
  EXPECT_NEAR(p.JohnsonRms(100, 400) * p.JohnsonRms(100, 400) / eq35, 1.0, 1e-12);
  // Eq. 3.7 is the integral of Eq. 3.6.
  double integ = 0;
  const int K = 100000;
  for (int k = 0; k < K; ++k) {
    const double f0 = 100 * std::pow(4.0, double(k) / K), f1 = 100 * std::pow(4.0, double(k + 1) / K);
    integ += p.HoogePsd(std::sqrt(f0 * f1)) * (f1 - f0);
  }
  EXPECT_NEAR(integ / std::pow(p.HoogeRms(100, 400), 2), 1.0, 1e-6);
  // Eq. 3.9 is the below-resonance integral of the thermal displacement PSD.
  const Cantilever pz = *Cantilever::Create(*BuiltInCantilever("piezoresistive_ch3"));
  const double k = pz.static_stiffness_n_per_m(), f0 = pz.flexural_modes()[0].f_hz, q = 5;
  double tm = 0;
  for (int i = 0; i < 1000; ++i) tm += ThermalDisplacementPsd(p.temperature_k, k, f0, q, 1 + (i + 0.5) * 9.0 / 1000) * 9.0 / 1000;
  EXPECT_NEAR(std::sqrt(tm) / p.ThermomechanicalRms(k, f0, q, 1, 10), 1.0, 1e-3);
  // The generator: Johnson white at 4 kB T R, Hooge following its PSD.
  PiezoresistorNoise n;
  ASSERT_TRUE(n.Configure(p, 1, 1000, 60e3).ok());
  EXPECT_NEAR(n.johnson().sigma() * n.johnson().sigma(), p.JohnsonPsd() * 30e3, 1e-9 * p.JohnsonPsd() * 30e3);
  EXPECT_NEAR(n.hooge().Psd(31.6) / p.HoogePsd(31.6), 1.0, 0.03);
  std::printf(
      "piezoresistor (assumed parameters): R = %.3g ohm, V_J = %.3g V, V_H = %.3g V, dV/dz = %.3g V/m, "
      "z_min(100-400 Hz) = %.3g nm\n",
      p.ResistanceOhm(), p.JohnsonRms(100, 400), p.HoogeRms(100, 400), p.SensitivityVPerM(),
      1e9 * p.MinimumDetectableDisplacement(k, f0, q, 100, 400));
  PiezoresistorParams bad = p;
  bad.leg_length_m = 1e-3;
  EXPECT_NE(bad.Validate().message().find("leg_length_m"), std::string::npos);
}
