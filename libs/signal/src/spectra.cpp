#include "afm/signal/spectra.hpp"

#include <unsupported/Eigen/FFT>

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

#include "afm/core/units.hpp"

namespace afm::signal {

namespace {

using cdv = std::complex<double>;

struct WelchPlan {
  int L = 0, hop = 0, segments = 0;
  std::vector<double> w;
  double wss = 0;  // sum w^2
};

bool MakePlan(size_t n, const WelchOptions& opt, WelchPlan& p) {
  if (n < 16) return false;
  int L = opt.segment_length > 0 ? opt.segment_length : WelchSegmentLength(n);
  if (L > static_cast<int>(n)) L = WelchSegmentLength(n);
  if (L < 8) return false;
  const double ov = std::clamp(opt.overlap, 0.0, 0.9);
  p.L = L;
  p.hop = std::max(1, static_cast<int>(std::lround(L * (1.0 - ov))));
  p.segments = 1 + static_cast<int>((n - L) / p.hop);
  p.w.resize(L);
  p.wss = 0;
  for (int i = 0; i < L; ++i) {
    p.w[i] = 0.5 - 0.5 * std::cos(2.0 * kPi * i / L);  // periodic Hann
    p.wss += p.w[i] * p.w[i];
  }
  return true;
}

// Windowed FFT (bins 0..L/2) of segment starting at `start`.
void SegmentFft(Eigen::FFT<double>& fft, const WelchPlan& p, const double* x, size_t start, bool remove_mean, std::vector<double>& buf,
                std::vector<cdv>& out) {
  double m = 0;
  if (remove_mean) {
    for (int i = 0; i < p.L; ++i) m += x[start + i];
    m /= p.L;
  }
  for (int i = 0; i < p.L; ++i) buf[i] = (x[start + i] - m) * p.w[i];
  fft.fwd(out, buf);
  out.resize(p.L / 2 + 1);
}

// What every Welch estimate shares: the plan for n samples, the windowed FFT of segment k and the
// one-sided density scaling of bin b (1 / (fs sum w^2 segments), doubled except at DC and Nyquist).
class WelchFrame {
 public:
  bool Plan(size_t n, const WelchOptions& opt) {
    if (!MakePlan(n, opt, p_)) return false;
    fft_.SetFlag(Eigen::FFT<double>::HalfSpectrum);
    buf_.resize(p_.L);
    remove_mean_ = opt.remove_mean;
    return true;
  }
  int bins() const { return p_.L / 2 + 1; }
  int segments() const { return p_.segments; }
  void Fft(const double* x, int k, std::vector<cdv>& out) {
    SegmentFft(fft_, p_, x, static_cast<size_t>(k) * p_.hop, remove_mean_, buf_, out);
  }
  double OneSidedScale(int b, double fs_hz) const {
    const double scale = 1.0 / (fs_hz * p_.wss * p_.segments);
    return scale * (((b == 0) || (b == bins() - 1)) ? 1.0 : 2.0);
  }
  // The frequency axis k fs / L, the segment count and the resolution of a spectrum s.
  template <typename S>
  void Describe(double fs_hz, S* s) const {
    s->f_hz.resize(bins());
    for (int b = 0; b < bins(); ++b) s->f_hz[b] = b * fs_hz / p_.L;
    s->segments = p_.segments;
    s->resolution_hz = fs_hz / p_.L;
  }

 private:
  WelchPlan p_;
  Eigen::FFT<double> fft_;
  std::vector<double> buf_;
  bool remove_mean_ = true;
};

}  // namespace

int WelchSegmentLength(size_t n) {
  size_t L = 16;
  while (L * 2 <= n / 8 && L * 2 <= 65536) L *= 2;
  if (L > n) {
    L = 8;
    while (L * 2 <= n) L *= 2;
  }
  return static_cast<int>(L);
}

Spectrum WelchPsd(const double* x, size_t n, double fs_hz, const WelchOptions& opt) {
  Spectrum s;
  WelchFrame w;
  if (!w.Plan(n, opt)) return s;
  const int nb = w.bins();
  s.psd.assign(nb, 0.0);
  std::vector<cdv> X;
  for (int k = 0; k < w.segments(); ++k) {
    w.Fft(x, k, X);
    for (int b = 0; b < nb; ++b) s.psd[b] += std::norm(X[b]);
  }
  for (int b = 0; b < nb; ++b) s.psd[b] *= w.OneSidedScale(b, fs_hz);
  w.Describe(fs_hz, &s);
  return s;
}

CrossSpectrum WelchCsd(const double* u, const double* y, size_t n, double fs_hz, const WelchOptions& opt) {
  CrossSpectrum s;
  WelchFrame w;
  if (!w.Plan(n, opt)) return s;
  const int nb = w.bins();
  s.puu.assign(nb, 0.0);
  s.pyy.assign(nb, 0.0);
  s.puy.assign(nb, cdv(0.0, 0.0));
  std::vector<cdv> U, Y;
  for (int k = 0; k < w.segments(); ++k) {
    w.Fft(u, k, U);
    w.Fft(y, k, Y);
    for (int b = 0; b < nb; ++b) {
      s.puu[b] += std::norm(U[b]);
      s.pyy[b] += std::norm(Y[b]);
      s.puy[b] += std::conj(U[b]) * Y[b];
    }
  }
  for (int b = 0; b < nb; ++b) {
    const double e = w.OneSidedScale(b, fs_hz);
    s.puu[b] *= e;
    s.pyy[b] *= e;
    s.puy[b] *= e;
  }
  w.Describe(fs_hz, &s);
  return s;
}

FrfEstimate EstimateFrf(const CrossSpectrum& s) {
  FrfEstimate r;
  r.f_hz = s.f_hz;
  r.segments = s.segments;
  const size_t nb = s.f_hz.size();
  r.h.assign(nb, cdv(0.0, 0.0));
  r.coherence.assign(nb, 0.0);
  for (size_t b = 0; b < nb; ++b) {
    if (s.puu[b] > 0) r.h[b] = s.puy[b] / s.puu[b];
    const double den = s.puu[b] * s.pyy[b];
    if (den > 0) r.coherence[b] = std::min(1.0, std::norm(s.puy[b]) / den);
  }
  return r;
}

FrfEstimate EstimateFrf(const double* u, const double* y, size_t n, double fs_hz, const WelchOptions& opt) {
  return EstimateFrf(WelchCsd(u, y, n, fs_hz, opt));
}

double CoherenceThreshold(int segments, double alpha) {
  // Overlapping Hann segments (50 %) are not independent: ~0.7 equivalent segments each.
  const double ne = std::max(2.0, 0.7 * segments);
  return 1.0 - std::pow(alpha, 1.0 / (ne - 1.0));
}

double NormalSf(double z) { return 0.5 * std::erfc(z / std::sqrt(2.0)); }

double ChiSquareSf(double q, int dof) {
  if (dof <= 0) return 1.0;
  if (q <= 0) return 1.0;
  const double k = dof;
  const double z = (std::cbrt(q / k) - (1.0 - 2.0 / (9.0 * k))) / std::sqrt(2.0 / (9.0 * k));
  return NormalSf(z);
}

std::vector<double> Autocorrelation(const double* x, size_t n, int max_lag) {
  std::vector<double> r(std::max(0, max_lag) + 1, 0.0);
  if (n < 2) return r;
  const double m = std::accumulate(x, x + n, 0.0) / n;
  const int L = static_cast<int>(std::min<size_t>(max_lag, n - 1));
  if (L >= 64) {
    // FFT (zero padded to >= 2n) for long lags.
    size_t nf = 1;
    while (nf < 2 * n) nf *= 2;
    std::vector<double> buf(nf, 0.0);
    for (size_t i = 0; i < n; ++i) buf[i] = x[i] - m;
    Eigen::FFT<double> fft;
    std::vector<cdv> X;
    fft.fwd(X, buf);
    for (auto& c : X) c = cdv(std::norm(c), 0.0);
    std::vector<double> ac;
    fft.inv(ac, X);
    const double c0 = ac[0];
    if (!(c0 > 0)) return r;
    for (int k = 0; k <= L; ++k) r[k] = ac[k] / c0;
    return r;
  }
  double c0 = 0;
  for (size_t i = 0; i < n; ++i) c0 += (x[i] - m) * (x[i] - m);
  if (!(c0 > 0)) return r;
  for (int k = 0; k <= L; ++k) {
    double c = 0;
    for (size_t i = k; i < n; ++i) c += (x[i] - m) * (x[i - k] - m);
    r[k] = c / c0;
  }
  return r;
}

double IntegratedAutocorrelationTime(const double* x, size_t n, int max_lag) {
  const int L = static_cast<int>(std::min<size_t>(std::max(1, max_lag), n > 2 ? n / 4 : 1));
  const auto rho = Autocorrelation(x, n, L);
  double tau = 1.0;
  for (int k = 1; k <= L; ++k) {
    if (rho[k] < 0.05) break;
    tau += 2.0 * rho[k];
  }
  return std::max(1.0, tau);
}

WhitenessTest LjungBox(const double* e, size_t n, int lags) {
  WhitenessTest t;
  t.lags = static_cast<int>(std::min<size_t>(std::max(1, lags), n > 2 ? n - 2 : 1));
  const auto rho = Autocorrelation(e, n, t.lags);
  double q = 0;
  for (int k = 1; k <= t.lags; ++k) {
    q += rho[k] * rho[k] / static_cast<double>(n - k);
    t.max_abs_rho = std::max(t.max_abs_rho, std::fabs(rho[k]));
  }
  t.q = static_cast<double>(n) * (n + 2.0) * q;
  t.p_value = ChiSquareSf(t.q, t.lags);
  t.bound95 = 1.96 / std::sqrt(static_cast<double>(n));
  return t;
}

std::vector<double> ArWhiteningFilter(const double* x, size_t n, int order) {
  order = std::max(0, std::min<int>(order, n > 4 ? static_cast<int>(n / 4) : 0));
  const auto r = Autocorrelation(x, n, order);
  std::vector<double> a(order + 1, 0.0), tmp(order + 1);
  a[0] = 1.0;
  double err = r[0];
  for (int k = 1; k <= order; ++k) {
    if (!(err > 1e-12)) break;
    double acc = r[k];
    for (int j = 1; j < k; ++j) acc += a[j] * r[k - j];
    const double kk = -acc / err;
    tmp = a;
    for (int j = 1; j < k; ++j) a[j] = tmp[j] + kk * tmp[k - j];
    a[k] = kk;
    err *= (1.0 - kk * kk);
  }
  return a;
}

std::vector<double> ApplyFir(const std::vector<double>& a, const double* x, size_t n) {
  std::vector<double> y(n, 0.0);
  const int p = static_cast<int>(a.size()) - 1;
  for (size_t t = 0; t < n; ++t) {
    double acc = 0;
    const int jmax = std::min<int>(p, static_cast<int>(t));
    for (int j = 0; j <= jmax; ++j) acc += a[j] * x[t - j];
    y[t] = acc;
  }
  return y;
}

InputCorrelationTest InputCorrelation(const double* e, const double* u, size_t n, int max_lag, int ar_order) {
  InputCorrelationTest t;
  t.max_lag = std::max(0, max_lag);
  if (n < static_cast<size_t>(4 * (ar_order + t.max_lag + 2))) return t;
  const auto a = ArWhiteningFilter(e, n, ar_order);
  auto ew = ApplyFir(a, e, n);
  auto uw = ApplyFir(a, u, n);
  // Drop the filter start-up.
  const size_t s0 = a.size();
  const size_t m = n - s0;
  double me = 0, mu = 0;
  for (size_t i = s0; i < n; ++i) {
    me += ew[i];
    mu += uw[i];
  }
  me /= m;
  mu /= m;
  double ee = 0, uu = 0;
  for (size_t i = s0; i < n; ++i) {
    ew[i] -= me;
    uw[i] -= mu;
    ee += ew[i] * ew[i];
    uu += uw[i] * uw[i];
  }
  t.bound95 = 1.96 / std::sqrt(static_cast<double>(m));
  if (!(ee > 0) || !(uu > 0)) return t;
  const double norm = std::sqrt(ee * uu);
  double s = 0;
  for (int k = 0; k <= t.max_lag; ++k) {
    double c = 0;
    for (size_t i = s0 + k; i < n; ++i) c += ew[i] * uw[i - k];
    const double r = c / norm;
    s += r * r;
    if (std::fabs(r) > t.max_abs_r) {
      t.max_abs_r = std::fabs(r);
      t.argmax_lag = k;
    }
  }
  t.s = s * static_cast<double>(m);
  t.p_value = ChiSquareSf(t.s, t.max_lag + 1);
  return t;
}

double FitPercent(const double* y, const double* yhat, size_t n) {
  if (n == 0) return -1e9;
  const double m = std::accumulate(y, y + n, 0.0) / n;
  double num = 0, den = 0;
  for (size_t i = 0; i < n; ++i) {
    num += (y[i] - yhat[i]) * (y[i] - yhat[i]);
    den += (y[i] - m) * (y[i] - m);
  }
  if (!(den > 0)) return -1e9;
  return 100.0 * (1.0 - std::sqrt(num / den));
}

double Rms(const double* x, size_t n) {
  if (n == 0) return 0.0;
  double s = 0;
  for (size_t i = 0; i < n; ++i) s += x[i] * x[i];
  return std::sqrt(s / n);
}

double Aic(double n, double mse, int k) { return n * std::log(std::max(mse, std::numeric_limits<double>::min())) + 2.0 * k; }

double Bic(double n, double mse, int k) {
  return n * std::log(std::max(mse, std::numeric_limits<double>::min())) + k * std::log(std::max(n, 1.0));
}

HeldOutComparison CompareHeldOut(const double* e0, const double* e1, size_t n, int batches) {
  HeldOutComparison c;
  if (n == 0) return c;
  batches = std::max(2, std::min<int>(batches, static_cast<int>(n)));
  double s0 = 0, s1 = 0;
  for (size_t i = 0; i < n; ++i) {
    s0 += e0[i] * e0[i];
    s1 += e1[i] * e1[i];
  }
  c.mse0 = s0 / n;
  c.mse1 = s1 / n;
  c.reduction = c.mse0 > 0 ? 1.0 - c.mse1 / c.mse0 : 0.0;
  std::vector<double> bm(batches, 0.0);
  const size_t bl = n / batches;
  for (int b = 0; b < batches; ++b) {
    const size_t i0 = b * bl, i1 = (b == batches - 1) ? n : i0 + bl;
    double d = 0;
    for (size_t i = i0; i < i1; ++i) d += e0[i] * e0[i] - e1[i] * e1[i];
    bm[b] = d / static_cast<double>(i1 - i0);
  }
  const double mean = std::accumulate(bm.begin(), bm.end(), 0.0) / batches;
  double var = 0;
  for (double v : bm) var += (v - mean) * (v - mean);
  var /= (batches - 1);
  const double se = std::sqrt(var / batches);
  const double d_all = (s0 - s1) / n;
  if (se > 0)
    c.z_dm = d_all / se;
  else
    c.z_dm = d_all > 0 ? 1e9 : (d_all < 0 ? -1e9 : 0.0);
  // Projection test.
  std::vector<double> p(n);
  double v = 0;
  for (size_t i = 0; i < n; ++i) {
    const double delta = e0[i] - e1[i];
    p[i] = e1[i] * delta;
    v += p[i] * p[i];
  }
  if (v > 0) {
    const double tau = IntegratedAutocorrelationTime(p.data(), n, 2000);
    c.z = (s0 - s1) / (2.0 * std::sqrt(tau * v));
  } else {
    c.z = (s0 - s1) > 0 ? 1e9 : ((s0 - s1) < 0 ? -1e9 : 0.0);
  }
  return c;
}

}  // namespace afm::signal
