// Welch spectra, FRF and coherence, residual tests and fit metrics (afm/signal/spectra.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <numeric>

#include "afm/core/rng.hpp"
#include "afm/core/units.hpp"
#include "afm/signal/spectra.hpp"

using namespace afm::signal;

namespace {
std::vector<double> White(size_t n, uint64_t seed, double sigma = 1.0) {
  afm::Rng r(seed);
  std::vector<double> x(n);
  for (auto& v : x) v = sigma * r.Normal();
  return x;
}
// y[k+1] = a y[k] + (1 - a) u[k]: unit DC gain first-order low-pass.
std::vector<double> Lp(const std::vector<double>& u, double a) {
  std::vector<double> y(u.size());
  double s = 0;
  for (size_t k = 0; k < u.size(); ++k) {
    y[k] = s;
    s = a * s + (1 - a) * u[k];
  }
  return y;
}
}  // namespace

TEST(DoctorSpectra, WhiteNoisePsdLevelAndVariance) {
  const double fs = 1000, sigma = 0.7;
  const auto x = White(1 << 17, 3, sigma);
  const Spectrum s = WelchPsd(x.data(), x.size(), fs);
  ASSERT_GT(s.segments, 10);
  double var = 0;
  for (size_t b = 0; b < s.psd.size(); ++b) var += s.psd[b] * s.resolution_hz;
  EXPECT_NEAR(var, sigma * sigma, 0.05 * sigma * sigma);  // integral of the one-sided PSD
  // Flat level 2 sigma^2 / fs (within 5 % averaged over the band).
  double mid = 0;
  int cnt = 0;
  for (size_t b = 10; b + 10 < s.psd.size(); ++b, ++cnt) mid += s.psd[b];
  EXPECT_NEAR(mid / cnt, 2 * sigma * sigma / fs, 0.05 * 2 * sigma * sigma / fs);
}

TEST(DoctorSpectra, FrfOfAFirstOrderLowPassAndCoherence) {
  const double fs = 1000, a = 0.9;
  const auto u = White(1 << 16, 5);
  const auto y = Lp(u, a);
  const FrfEstimate h = EstimateFrf(u.data(), y.data(), u.size(), fs);
  for (size_t b = 1; b < h.f_hz.size(); b += 50) {
    const std::complex<double> z = std::exp(std::complex<double>(0, afm::TwoPi(h.f_hz[b]) / fs));
    const std::complex<double> want = (1 - a) / (z - a);
    EXPECT_NEAR(std::abs(h.h[b]), std::abs(want), 0.03 * std::abs(want)) << h.f_hz[b];
    EXPECT_GT(h.coherence[b], 0.98);
  }
  // Independent noise: coherence below the 0.1 % threshold almost everywhere.
  const auto v = White(1 << 16, 6);
  const FrfEstimate n = EstimateFrf(u.data(), v.data(), u.size(), fs);
  const double th = CoherenceThreshold(n.segments, 0.001);
  int above = 0;
  for (double g : n.coherence) above += g > th;
  EXPECT_LE(above, 3);
}

TEST(DoctorSpectra, LjungBoxSeparatesWhiteFromCorrelated) {
  const auto w = White(20000, 7);
  EXPECT_GT(LjungBox(w.data(), w.size(), 20).p_value, 0.001);
  const auto c = Lp(w, 0.5);
  const auto t = LjungBox(c.data(), c.size(), 20);
  EXPECT_LT(t.p_value, 1e-9);
  EXPECT_NEAR(t.max_abs_rho, 0.5, 0.05);                                     // AR(1) with a = 0.5: rho_1 = 0.5
  EXPECT_NEAR(IntegratedAutocorrelationTime(c.data(), c.size()), 3.0, 0.4);  // (1+a)/(1-a)
}

TEST(DoctorSpectra, InputCorrelationFindsADependentResidualEvenWhenColoured) {
  const auto u = White(30000, 8);
  const auto noise = Lp(White(30000, 9), 0.8);  // coloured, independent of u
  EXPECT_GT(InputCorrelation(noise.data(), u.data(), u.size(), 20).p_value, 0.001);
  std::vector<double> e = noise;
  const auto f = Lp(u, 0.7);
  for (size_t i = 0; i < e.size(); ++i) e[i] += 0.05 * f[i];
  const auto t = InputCorrelation(e.data(), u.data(), u.size(), 20);
  EXPECT_LT(t.p_value, 1e-6);
  EXPECT_GE(t.argmax_lag, 1);  // the low-pass responds one sample later (or, prewhitened, two)
  EXPECT_LE(t.argmax_lag, 2);
}

TEST(DoctorSpectra, FitPercentAndHeldOutComparison) {
  const auto y = White(1000, 10);
  EXPECT_NEAR(FitPercent(y.data(), y.data(), y.size()), 100.0, 1e-12);
  const double m = std::accumulate(y.begin(), y.end(), 0.0) / y.size();
  const std::vector<double> mean(y.size(), m);
  EXPECT_NEAR(FitPercent(y.data(), mean.data(), y.size()), 0.0, 1e-12);
  const auto e0 = White(5000, 11);
  std::vector<double> e1(e0.size());
  for (size_t i = 0; i < e0.size(); ++i) e1[i] = 0.5 * e0[i];
  const auto c = CompareHeldOut(e0.data(), e1.data(), e0.size(), 20);
  EXPECT_NEAR(c.reduction, 0.75, 1e-12);
  EXPECT_GT(c.z, 10);
  const auto e2 = White(5000, 12);
  EXPECT_LT(std::fabs(CompareHeldOut(e0.data(), e2.data(), e0.size(), 20).z), 4.0);
  EXPECT_LT(Bic(1000, 1.0, 3), Bic(1000, 1.0, 4));
  EXPECT_NEAR(Aic(100, 1.0, 2), 4.0, 1e-12);
}
