// The first pole-zero pair of a measured FRF; contract in pair_fit.hpp.
#include "afm/tune/pair_fit.hpp"

#include <algorithm>
#include <cmath>

#include "afm/signal/optimize.hpp"

namespace afm::tune {

namespace {
constexpr double kPi = 3.14159265358979323846;
}

std::complex<double> PairModel(double f_hz, const double p[6]) {
  using cdd = std::complex<double>;
  const double K = std::exp(p[0]), fp = std::exp(p[1]), zp = p[2], fz = std::exp(p[3]), zz = p[4];
  const double tau = p[5] * 1e-6;
  const cdd s(0.0, 2 * kPi * f_hz);
  const double wp = 2 * kPi * fp, wz = 2 * kPi * fz;
  const cdd num = s * s / (wz * wz) + 2.0 * zz * s / wz + 1.0;
  const cdd den = s * s / (wp * wp) + 2.0 * zp * s / wp + 1.0;
  return K * num / den * std::exp(-s * tau);
}

Result<PairFit> FitFirstPair(const control::Frf& frf, const std::vector<double>& coherence, double dc, double fpk, double fnt) {
  if (coherence.size() != frf.f_hz.size() || frf.h.size() != frf.f_hz.size())
    return Status::InvalidArgument("pole-zero fit: FRF and coherence lengths differ");
  if (!(std::isfinite(dc) && std::isfinite(fpk) && std::isfinite(fnt) && fpk > 0 && fnt > 0))
    return Status::InvalidArgument("pole-zero fit: starting values must be finite and the frequencies > 0 Hz");
  std::vector<size_t> band;
  for (size_t i = 0; i < frf.f_hz.size(); ++i)
    if (frf.f_hz[i] >= 20 && frf.f_hz[i] <= std::min(1.6 * fnt, 2500.0) && std::abs(frf.h[i]) > 0) band.push_back(i);
  if (band.size() < 8)
    return Status::FailedPrecondition("pole-zero fit: fewer than 8 FRF bins in [20 Hz, " + std::to_string(std::min(1.6 * fnt, 2500.0)) +
                                      " Hz]");
  signal::Vec p(6), lo(6), hi(6);
  p << std::log(std::max(dc, 1e-6)), std::log(fpk), 0.05, std::log(fnt), 0.05, 10.0;
  lo << std::log(std::max(dc, 1e-6) / 3), std::log(fpk / 1.3), 1e-4, std::log(fnt / 1.3), 1e-4, 0.0;
  hi << std::log(std::max(dc, 1e-6) * 3), std::log(fpk * 1.3), 0.5, std::log(fnt * 1.3), 0.5, 300.0;
  auto res = [&](const signal::Vec& q, signal::Vec& r) {
    const double qq[6] = {q[0], q[1], q[2], q[3], q[4], q[5]};
    r.resize(2 * band.size());
    for (size_t j = 0; j < band.size(); ++j) {
      const size_t i = band[j];
      const std::complex<double> e = (PairModel(frf.f_hz[i], qq) - frf.h[i]) / std::abs(frf.h[i]) * std::sqrt(std::max(coherence[i], 0.0));
      r[2 * j] = e.real();
      r[2 * j + 1] = e.imag();
    }
  };
  signal::LeastSquaresOptions lso;
  lso.max_iterations = 400;
  lso.parameter_scale = signal::Vec::Constant(6, 1.0);
  lso.parameter_scale[2] = 0.01;
  lso.parameter_scale[4] = 0.01;
  lso.parameter_scale[5] = 10.0;
  const auto sum = signal::SolveLeastSquares(res, p, lo, hi, lso);
  if (!sum.usable()) return Status::FailedPrecondition("pole-zero fit failed: " + sum.message);
  signal::Vec r;
  res(p, r);
  PairFit out;
  out.bins = band.size();
  out.fit_rms_rel = std::sqrt(r.squaredNorm() / static_cast<double>(band.size()));
  out.ch.dc_gain_V_per_V = std::exp(p[0]);
  out.ch.f_r1_hz = std::exp(p[1]);
  out.ch.zeta_r1 = p[2];
  out.ch.f_z1_hz = std::exp(p[3]);
  out.ch.zeta_z1 = p[4];
  out.delay_s = p[5] * 1e-6;
  return out;
}

}  // namespace afm::tune
