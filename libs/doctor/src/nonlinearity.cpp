// The nonlinearity tests of nonlinearity.hpp (NARX against ARX; lines of a periodic input).
#include "afm/doctor/nonlinearity.hpp"

#include <Eigen/Dense>
#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <complex>
#include <numeric>
#include <sstream>

#include "afm/signal/spectra.hpp"
#include "fit_util.hpp"

namespace afm::doctor {

namespace {

using fitutil::Fmt;

// The highest frequency that matters (Hz): the nominal's fastest pole or zero, or the frequency
// below which 99 % of the (mean-removed) input power lies, whichever is higher.
double TopFrequencyHz(const FitContext& c) {
  double f = 0;
  for (const auto& p : c.nominal.poles) f = std::max(f, p.f_hz);
  for (const auto& p : c.nominal.zeros) f = std::max(f, p.f_hz);
  for (double p : c.nominal.real_poles_hz) f = std::max(f, p);
  const auto ps = signal::WelchPsd(c.U().data(), c.n, 1.0 / c.dt);
  double tot = 0;
  for (size_t b = 1; b < ps.psd.size(); ++b) tot += ps.psd[b];
  double acc = 0;
  for (size_t b = 1; b < ps.psd.size() && tot > 0; ++b) {
    acc += ps.psd[b];
    if (acc >= 0.99 * tot) {
      f = std::max(f, ps.f_hz[b]);
      break;
    }
  }
  return f;
}

// Least squares with column scaling and a tiny ridge; returns the coefficients.
Eigen::VectorXd Ls(const Eigen::MatrixXd& G, const Eigen::VectorXd& b) {
  const int k = static_cast<int>(b.size());
  Eigen::VectorXd sc(k);
  for (int a = 0; a < k; ++a) sc(a) = G(a, a) > 0 ? 1.0 / std::sqrt(G(a, a)) : 1.0;
  Eigen::MatrixXd Gs = sc.asDiagonal() * G * sc.asDiagonal();
  Gs.diagonal().array() += 1e-10;
  return sc.asDiagonal() * Gs.ldlt().solve(sc.asDiagonal() * b);
}

// Windows (time order, at most 3) where the local RMS of x exceeds twice its median.
std::vector<std::pair<double, double>> LoudWindows(const std::vector<double>& loc, size_t wl, double dt) {
  std::vector<double> s = loc;
  std::nth_element(s.begin(), s.begin() + s.size() / 2, s.end());
  std::vector<std::pair<double, double>> out;
  for (const auto& [a, b] : fitutil::LoudRuns(loc, 2.0 * s[s.size() / 2], 3)) out.push_back({a * wl * dt, b * wl * dt});
  return out;
}

void NarxTest(const FitContext& c, const NonlinearityOptions& opt, NonlinearityTest& T) {
  const double fs = 1.0 / c.dt;
  const double ftop = TopFrequencyHz(c);
  int D = ftop > 0 ? static_cast<int>(std::floor(fs / (16.0 * ftop))) : 1;
  D = std::clamp(D, 1, static_cast<int>(std::max<size_t>(1, c.n / 4000)));
  const size_t m = c.n / D;
  std::vector<double> u(m), y(m);
  for (size_t i = 0; i < m; ++i) {
    double su = 0, sy = 0;
    for (int j = 0; j < D; ++j) {
      su += c.U()[i * D + j];
      sy += c.Y()[i * D + j];
    }
    u[i] = su / D;
    y[i] = sy / D;
  }
  const int na = std::clamp(c.nominal.order() + 2, 2, 12), nb = na;
  const int lag = std::max(na, nb) + 1;
  if (m < static_cast<size_t>(50 * (lag + 10))) return;
  T.decimation = D;
  T.arx_order = na;
  // Interleaved blocks (30 of them): every third one is held out. A one-step predictor needs no
  // free-run state, so the held-out blocks may lie anywhere; interleaving keeps both sets alike
  // when the input is not stationary (a sweep, segments of different amplitude).
  const size_t blk = std::max<size_t>(10 * lag, m / 30);
  auto held_out = [&](size_t i) { return (i / blk) % 3 == 2; };
  // Normalisation of the nonlinear regressors (from the whole record: a scale, not a fit).
  auto mean_sd = [](const std::vector<double>& x, size_t step, double& mu, double& sd) {
    double s = 0, q = 0;
    size_t n = 0;
    for (size_t i = step; i < x.size(); ++i) {
      const double v = step ? x[i] - x[i - step] : x[i];
      s += v;
      q += v * v;
      ++n;
    }
    mu = s / n;
    sd = std::sqrt(std::max(1e-300, q / n - mu * mu));
  };
  double ym, ys, dym, dys, um, us, dum, dus;
  mean_sd(y, 0, ym, ys);
  mean_sd(y, 1, dym, dys);
  mean_sd(u, 0, um, us);
  mean_sd(u, 1, dum, dus);
  const int kl = 1 + na + nb, knl = 8, k = kl + knl;
  auto row = [&](size_t i, double* x) {
    x[0] = 1.0;
    for (int a = 1; a <= na; ++a) x[a] = y[i - a] - ym;
    for (int b = 1; b <= nb; ++b) x[na + b] = u[i - b] - um;
    const double Y = (y[i - 1] - ym) / ys, Dy = (y[i - 1] - y[i - 2]) / dys;
    const double U = (u[i - 1] - um) / us, Du = (u[i - 1] - u[i - 2]) / dus;
    double* nl = x + kl;
    nl[0] = Y * Y;
    nl[1] = Y * Y * Y;
    nl[2] = std::fabs(Dy) * Y;
    nl[3] = Dy * std::fabs(Y);
    nl[4] = U * U;
    nl[5] = U * U * U;
    nl[6] = std::fabs(Du) * U;
    nl[7] = Du * std::fabs(U);
  };
  Eigen::MatrixXd G = Eigen::MatrixXd::Zero(k, k);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(k);
  std::vector<double> x(k);
  for (size_t i = lag; i < m; ++i) {
    if (held_out(i)) continue;
    row(i, x.data());
    const double yi = y[i] - ym;
    for (int a = 0; a < k; ++a) {
      b(a) += x[a] * yi;
      for (int q = a; q < k; ++q) G(a, q) += x[a] * x[q];
    }
  }
  for (int a = 0; a < k; ++a)
    for (int q = 0; q < a; ++q) G(a, q) = G(q, a);
  const Eigen::VectorXd cl = Ls(G.topLeftCorner(kl, kl), b.head(kl));
  const Eigen::VectorXd cn = Ls(G, b);
  if (!cl.allFinite() || !cn.allFinite()) return;
  std::vector<double> e0, e1, part;
  part.assign(m, 0.0);
  for (size_t i = lag; i < m; ++i) {
    row(i, x.data());
    double pl = 0, pn = 0, pp = 0;
    for (int a = 0; a < kl; ++a) pl += cl(a) * x[a];
    for (int a = 0; a < k; ++a) pn += cn(a) * x[a];
    for (int a = kl; a < k; ++a) pp += cn(a) * x[a];
    part[i] = pp;
    if (held_out(i)) {
      e0.push_back(y[i] - ym - pl);
      e1.push_back(y[i] - ym - pn);
    }
  }
  if (e0.size() < 100) return;
  const auto cmp = signal::CompareHeldOut(e0.data(), e1.data(), e0.size(), 20);
  T.narx_ran = true;
  T.narx_reduction = cmp.reduction;
  T.narx_z = cmp.z;
  T.narx_mse_arx = cmp.mse0;
  T.narx_mse_nl = cmp.mse1;
  T.narx_fires = cmp.reduction >= opt.min_reduction && cmp.z >= opt.min_z;
  // Where: local RMS of the nonlinear part (centred) and of the output in 50 windows.
  double pm = 0;
  for (size_t i = lag; i < m; ++i) pm += part[i];
  pm /= (m - lag);
  for (size_t i = 0; i < m; ++i) part[i] = i < static_cast<size_t>(lag) ? 0.0 : part[i] - pm;
  const size_t nw = 50, wl = m / nw;
  std::vector<double> lp(nw), ly(nw);
  for (size_t w = 0; w < nw; ++w) {
    double sp = 0, sy = 0, my = 0;
    for (size_t i = w * wl; i < (w + 1) * wl; ++i) my += y[i];
    my /= wl;
    for (size_t i = w * wl; i < (w + 1) * wl; ++i) {
      sp += part[i] * part[i];
      sy += (y[i] - my) * (y[i] - my);
    }
    lp[w] = std::sqrt(sp / wl);
    ly[w] = std::sqrt(sy / wl);
  }
  T.time_windows_s = LoudWindows(lp, wl, c.dt * D);
  std::vector<size_t> order(nw);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t q) { return ly[a] < ly[q]; });
  double lo = 0, hi = 0;
  const size_t qn = std::max<size_t>(1, nw / 4);
  for (size_t i = 0; i < qn; ++i) {
    lo += lp[order[i]] * lp[order[i]];
    hi += lp[order[nw - 1 - i]] * lp[order[nw - 1 - i]];
  }
  T.amplitude_ratio = lo > 0 ? std::sqrt(hi / lo) : 0.0;
  const auto ps = signal::WelchPsd(part.data(), m, fs / D);
  double tot = 0;
  for (size_t q = 1; q < ps.psd.size(); ++q) tot += ps.psd[q];
  double acc = 0;
  bool have = false;
  for (size_t q = 1; q < ps.psd.size() && tot > 0; ++q) {
    acc += ps.psd[q];
    if (!have && acc >= 0.1 * tot) {
      T.band_lo_hz = std::max(0.0, ps.f_hz[q] - 0.5 * ps.resolution_hz);
      have = true;
    }
    if (acc >= 0.9 * tot) {
      T.band_hi_hz = ps.f_hz[q] + 0.5 * ps.resolution_hz;
      break;
    }
  }
}

// The shortest exact period of u (samples), 0 if none with at least 2 periods.
size_t InputPeriod(const std::vector<double>& u) {
  const size_t n = u.size();
  double mu = std::accumulate(u.begin(), u.end(), 0.0) / n, var = 0;
  for (double v : u) var += (v - mu) * (v - mu);
  var /= n;
  if (!(var > 0)) return 0;
  const double tol = 1e-12 * var;  // squared difference per sample: relative RMS 1e-6
  for (size_t L = 16; L <= n / 2; ++L) {
    // 64 probes spread over the record first (cheap rejection), then every sample.
    bool ok = true;
    for (size_t j = 0; j < 64 && ok; ++j) {
      const size_t i = j * (n - L - 1) / 63;
      ok = (u[i + L] - u[i]) * (u[i + L] - u[i]) <= tol * 64.0;
    }
    if (!ok) continue;
    double d = 0;
    const double lim = tol * (n - L);
    for (size_t i = 0; i + L < n && d <= lim; ++i) d += (u[i + L] - u[i]) * (u[i + L] - u[i]);
    if (d <= lim) return L;
  }
  return 0;
}

void LinesTest(const FitContext& c, const NonlinearityOptions& opt, NonlinearityTest& T) {
  const size_t L = InputPeriod(c.U());
  if (L == 0) return;
  int P = static_cast<int>(c.n / L);
  const int first = P >= 3 ? 1 : 0;
  P -= first;
  if (P < 2) return;
  T.periodic = true;
  T.period_samples = L;
  T.periods = P;
  Eigen::FFT<double> fft;
  const size_t nb = L / 2;
  std::vector<std::complex<double>> Ym(nb + 1, 0.0), Um;
  std::vector<std::vector<std::complex<double>>> Ys;
  std::vector<double> seg(L);
  for (int p = 0; p < P; ++p) {
    const size_t s0 = (first + p) * L;
    std::copy(c.Y().begin() + s0, c.Y().begin() + s0 + L, seg.begin());
    std::vector<std::complex<double>> F;
    fft.fwd(F, seg);
    F.resize(nb + 1);
    for (size_t q = 0; q <= nb; ++q) Ym[q] += F[q] / static_cast<double>(P);
    Ys.push_back(std::move(F));
  }
  {
    std::copy(c.U().begin() + first * L, c.U().begin() + (first + 1) * L, seg.begin());
    fft.fwd(Um, seg);
  }
  double umax = 0;
  for (size_t q = 1; q <= nb; ++q) umax = std::max(umax, std::abs(Um[q]));
  const int dof = P - 1;
  // F(2, 2 dof) survival (1 + x / dof)^(-dof) = alpha.
  const double thr = dof * (std::pow(opt.line_alpha, -1.0 / dof) - 1.0);
  double pw = 0, nz = 0;
  const double df = 1.0 / (L * c.dt);
  for (size_t q = 1; q < nb; ++q) {
    if (std::abs(Um[q]) > 1e-6 * umax) {
      ++T.excited_lines;
      if (q % 2 == 0) T.odd_excitation = false;
      continue;
    }
    ++T.free_lines;
    double var = 0;  // variance of the mean over periods
    for (int p = 0; p < P; ++p) var += std::norm(Ys[p][q] - Ym[q]);
    var /= static_cast<double>(P) * dof;
    const double pm = std::norm(Ym[q]);
    if (!(var > 0) || !(pm / var > thr)) continue;
    (q % 2 ? T.distortion_odd : T.distortion_even) += 1;
    pw += pm;
    nz += var;
    const double f = q * df;
    if (T.lines_lo_hz == 0 || f < T.lines_lo_hz) T.lines_lo_hz = f;
    T.lines_hi_hz = std::max(T.lines_hi_hz, f);
  }
  T.expected_false_lines = opt.line_alpha * T.free_lines;
  T.distortion_to_noise = nz > 0 ? pw / nz : 0.0;
  const int found = T.distortion_odd + T.distortion_even;
  T.lines_fire = found >= 5 && found > 3.0 * T.expected_false_lines + 3.0 * std::sqrt(T.expected_false_lines);
}

}  // namespace

Status NonlinearityOptions::Validate() const {
  if (!(min_reduction >= 0 && min_reduction <= 0.5))
    return Status::InvalidArgument("nonlinearity: min_reduction = " + Fmt(min_reduction) + " out of range [0, 0.5]");
  if (!(min_z >= 1 && min_z <= 100)) return Status::InvalidArgument("nonlinearity: min_z = " + Fmt(min_z) + " out of range [1, 100]");
  if (!(line_alpha >= 1e-9 && line_alpha <= 0.01))
    return Status::InvalidArgument("nonlinearity: line_alpha = " + Fmt(line_alpha) + " out of range [1e-9, 0.01]");
  return Status::Ok();
}

NonlinearityTest DetectNonlinearity(const FitContext& c, const NonlinearityOptions& opt) {
  NonlinearityTest T;
  if (!opt.Validate().ok() || c.n < 64) return T;
  NarxTest(c, opt, T);
  LinesTest(c, opt, T);
  T.detected = T.narx_fires || T.lines_fire;
  std::ostringstream s;
  if (!T.detected) {
    s << "No linear model is ruled out: ";
    if (T.narx_ran)
      s << "nonlinear terms lower the held-out one-step error of a linear ARX(" << T.arx_order << ") model by "
        << Fmt(100 * T.narx_reduction, 3) << " % (z = " << Fmt(T.narx_z, 3) << "; needs " << Fmt(100 * opt.min_reduction, 3)
        << " % and z >= " << Fmt(opt.min_z, 3) << ")";
    else
      s << "the record is too short for the NARX test";
    if (T.periodic)
      s << "; the periodic input (" << T.periods << " periods of " << T.period_samples << " samples) shows "
        << T.distortion_odd + T.distortion_even << " distortion lines at " << T.free_lines << " non-excited frequencies ("
        << Fmt(T.expected_false_lines, 3) << " expected from noise)";
    s << ".";
  } else {
    s << "No linear model explains this recording:";
    if (T.narx_fires)
      s << " nonlinear terms of the last output and input lower the held-out one-step error of the best linear ARX(" << T.arx_order
        << ") model by " << Fmt(100 * T.narx_reduction, 3) << " % (z = " << Fmt(T.narx_z, 3) << ").";
    if (T.lines_fire)
      s << " The periodic input (" << T.periods << " periods of " << T.period_samples << " samples) leaves " << T.free_lines
        << " frequencies unexcited, and " << T.distortion_odd + T.distortion_even << " of them carry output power above"
        << " the noise (" << T.distortion_odd << " odd, " << T.distortion_even << " even harmonic indices; "
        << Fmt(T.expected_false_lines, 3) << " expected from noise), between " << Fmt(T.lines_lo_hz) << " and " << Fmt(T.lines_hi_hz)
        << " Hz, " << Fmt(T.distortion_to_noise, 3) << " times their noise power"
        << (!T.odd_excitation        ? " (the input excites even lines too, so odd and even distortion cannot be told apart)."
            : T.distortion_even == 0 ? ": only odd lines, an odd (symmetric) nonlinearity such as cubic stiffness."
            : T.distortion_odd == 0  ? ": only even lines, an asymmetric nonlinearity alone."
                                     : ": odd and even lines, an asymmetric part besides any odd one.");
    if (T.narx_ran && T.narx_fires) {
      if (T.band_hi_hz > 0)
        s << " The nonlinear part of the prediction lies mostly between " << Fmt(T.band_lo_hz) << " and " << Fmt(T.band_hi_hz) << " Hz";
      if (!T.time_windows_s.empty()) {
        s << ", strongest in t =";
        for (size_t i = 0; i < T.time_windows_s.size(); ++i)
          s << (i ? "," : "") << " " << Fmt(T.time_windows_s[i].first) << "-" << Fmt(T.time_windows_s[i].second) << " s";
      }
      s << "; its RMS in the quarter of windows with the largest output amplitude is " << Fmt(T.amplitude_ratio, 3)
        << " times that in the smallest" << (T.amplitude_ratio > 1.5 ? " (it grows with the amplitude, as a nonlinearity does)." : ".");
    }
  }
  T.summary = s.str();
  return T;
}

Json NonlinearityTest::ToJson() const {
  Json j;
  j["detected"] = detected;
  j["summary"] = summary;
  if (narx_ran) {
    Json t;
    t["test"] = "NARX (8 nonlinear terms of the last output and input) against ARX, held-out one-step prediction";
    t["arx_order"] = arx_order;
    t["decimation"] = decimation;
    t["mse_reduction"] = narx_reduction;
    t["z"] = narx_z;
    t["mse_arx"] = narx_mse_arx;
    t["mse_narx"] = narx_mse_nl;
    t["fires"] = narx_fires;
    t["time_windows_s"] = Json::array();
    for (const auto& [a, b] : time_windows_s) t["time_windows_s"].push_back({a, b});
    t["band_hz"] = {band_lo_hz, band_hi_hz};
    t["amplitude_ratio"] = amplitude_ratio;
    j["narx"] = t;
  }
  if (periodic) {
    j["lines"] = {{"test", "non-excited lines of a periodic input against the period-to-period noise (F test)"},
                  {"period_samples", period_samples},
                  {"periods", periods},
                  {"excited_lines", excited_lines},
                  {"free_lines", free_lines},
                  {"distortion_odd", distortion_odd},
                  {"distortion_even", distortion_even},
                  {"odd_excitation", odd_excitation},
                  {"expected_false_lines", expected_false_lines},
                  {"distortion_to_noise", distortion_to_noise},
                  {"band_hz", {lines_lo_hz, lines_hi_hz}},
                  {"fires", lines_fire}};
  }
  return j;
}

}  // namespace afm::doctor
