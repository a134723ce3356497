// Spectral estimates, residual tests and fit metrics for identification and model checking
// (thesis 6.5 step 3: Welch FRF of the in-contact plant; the model doctor's residual location;
// the tuner's plant identification). Offline code: allocates, never runs in the real-time loop.
//
// Conventions:
//  * Spectra are ONE-SIDED per hertz over 0 <= f <= fs/2 (units^2/Hz; integral = variance), the
//    same convention as afm/physics/noise.hpp. Welch: Hann-windowed segments of length L (a power
//    of two), overlap 50 % by default, each segment's mean removed (optional), averaged
//    periodograms P = 2 |X|^2 / (fs sum w^2) (DC and Nyquist bins not doubled).
//  * Cross spectrum P_uy(f) = E[conj(U) Y] (one-sided): the H1 estimate of y = H u + n is
//    H1 = P_uy / P_uu; magnitude-squared coherence g2 = |P_uy|^2 / (P_uu P_yy).
//  * Fit: 100 (1 - |y - y_hat| / |y - mean(y)|) (the "fit percent" of system identification).
#pragma once
#include <complex>
#include <cstddef>
#include <vector>

namespace afm::signal {

struct WelchOptions {
  int segment_length = 0;   // samples, a power of two >= 8; 0 = auto (see WelchSegmentLength)
  double overlap = 0.5;     // fraction of a segment shared with the next, [0, 0.9]
  bool remove_mean = true;  // subtract each segment's mean before windowing
};

// Auto segment length: the largest power of two <= n / 8 (at least 8 averages with 50 % overlap
// give ~15 segments), clamped to [16, 65536] and to n.
int WelchSegmentLength(size_t n);

struct Spectrum {
  std::vector<double> f_hz;  // bin frequencies, k fs / L, k = 0 .. L/2
  std::vector<double> psd;   // one-sided PSD, units^2/Hz
  int segments = 0;          // number of averaged segments
  double resolution_hz = 0;  // fs / L
};

struct CrossSpectrum {
  std::vector<double> f_hz;
  std::vector<double> puu, pyy;           // auto spectra (one-sided, per Hz)
  std::vector<std::complex<double>> puy;  // E[conj(U) Y], one-sided, per Hz
  int segments = 0;
  double resolution_hz = 0;
};

struct FrfEstimate {
  std::vector<double> f_hz;
  std::vector<std::complex<double>> h;  // H1 = P_uy / P_uu (units of y per unit of u)
  std::vector<double> coherence;        // magnitude-squared coherence in [0, 1]
  int segments = 0;
};

// Welch PSD of x (n samples at fs Hz). n >= 16 required; returns an empty spectrum otherwise.
Spectrum WelchPsd(const double* x, size_t n, double fs_hz, const WelchOptions& opt = {});
CrossSpectrum WelchCsd(const double* u, const double* y, size_t n, double fs_hz, const WelchOptions& opt = {});
// H1 and coherence from a cross spectrum (bins with P_uu = 0 get h = 0, coherence = 0).
FrfEstimate EstimateFrf(const CrossSpectrum& s);
FrfEstimate EstimateFrf(const double* u, const double* y, size_t n, double fs_hz, const WelchOptions& opt = {});

// Coherence a pure-noise pair exceeds with probability alpha, for `segments` independent
// averages: 1 - alpha^(1/(segments - 1)) (overlapping segments count as ~segments * 0.7).
double CoherenceThreshold(int segments, double alpha);

// ---- Residual tests ----------------------------------------------------------------------
// Normal upper-tail probability and chi-square upper-tail probability (Wilson-Hilferty).
double NormalSf(double z);
double ChiSquareSf(double q, int dof);

// Sample autocorrelation rho_k (k = 0..max_lag) of x about its mean; rho_0 = 1.
std::vector<double> Autocorrelation(const double* x, size_t n, int max_lag);

// Integrated autocorrelation time tau = 1 + 2 sum_{k>=1} rho_k (summed until rho first drops
// below 0.05, at most max_lag); n / tau is the effective number of independent samples. >= 1.
double IntegratedAutocorrelationTime(const double* x, size_t n, int max_lag = 2000);

// Ljung-Box portmanteau test of whiteness over lags 1..lags:
// Q = n (n + 2) sum rho_k^2 / (n - k), chi-square with `lags` degrees of freedom under whiteness.
struct WhitenessTest {
  int lags = 0;
  double q = 0;            // Ljung-Box statistic
  double p_value = 1;      // P(chi2_lags > q)
  double max_abs_rho = 0;  // largest |rho_k|, k = 1..lags
  double bound95 = 0;      // 1.96 / sqrt(n): the 95 % band of a white sequence
  bool white(double alpha = 0.01) const { return p_value > alpha; }
};
WhitenessTest LjungBox(const double* e, size_t n, int lags);

// Autoregressive whitening filter A(q) = 1 + a_1 q^-1 + .. + a_p q^-p of x (least squares /
// Yule-Walker with Levinson recursion on the sample autocorrelation). Returns a (size p + 1,
// a[0] = 1). Filter(x) gives the innovation sequence.
std::vector<double> ArWhiteningFilter(const double* x, size_t n, int order);
std::vector<double> ApplyFir(const std::vector<double>& a, const double* x, size_t n);

// Cross-correlation test of a residual e against the input u (Box-Jenkins): both are passed
// through the residual's AR whitening filter (order `ar_order`), then the normalised
// cross-correlation r_eu(k) = sum e'[t] u'[t-k] / (|e'| |u'|) for k = 0..max_lag must stay within
// z / sqrt(n) of zero; S = n sum r_k^2 is chi-square with max_lag + 1 dof under no correlation.
struct InputCorrelationTest {
  int max_lag = 0;
  double max_abs_r = 0;  // largest |r_eu(k)|
  int argmax_lag = 0;    // lag of the largest (samples)
  double s = 0;          // n sum r_k^2
  double p_value = 1;    // P(chi2 > s)
  double bound95 = 0;    // 1.96 / sqrt(n)
  bool uncorrelated(double alpha = 0.01) const { return p_value > alpha; }
};
InputCorrelationTest InputCorrelation(const double* e, const double* u, size_t n, int max_lag, int ar_order = 10);

// ---- Fit metrics ---------------------------------------------------------------------------
// 100 (1 - |y - yhat| / |y - mean(y)|). -inf-safe: returns -1e9 for a constant y.
double FitPercent(const double* y, const double* yhat, size_t n);
// Root mean square of x.
double Rms(const double* x, size_t n);
// Information criteria for a Gaussian residual of mean square `mse` from n (effective)
// samples and k parameters: AIC = n ln(mse) + 2 k, BIC = n ln(mse) + k ln(n).
double Aic(double n, double mse, int k);
double Bic(double n, double mse, int k);

// Comparison of two models' errors on the same held-out samples. d_t = e0_t^2 - e1_t^2 (model 1
// better when sum d > 0), delta = e0 - e1 = the difference of the two predictions.
//  * z: projection test. If model 1's change of the prediction only fits noise, delta is
//    unrelated to the error e0 and sum d = 2 sum e0 delta - sum delta^2 has mean -sum delta^2 and
//    variance 4 tau sum e1^2 delta^2 (tau: integrated autocorrelation time of e1 delta); so
//    z = sum d / (2 sqrt(tau sum e1^2 delta^2)) is large only when model 1 explains part of the
//    error. It stays powerful when the improvement is concentrated in a few episodes (after a
//    step), where batch means are not.
//  * z_dm: Diebold-Mariano with batch means: mean(d) / (sd of `batches` block means / sqrt(b)).
struct HeldOutComparison {
  double mse0 = 0, mse1 = 0;
  double reduction = 0;  // 1 - mse1 / mse0
  double z = 0;          // projection test (above)
  double z_dm = 0;       // Diebold-Mariano, batch means
};
HeldOutComparison CompareHeldOut(const double* e0, const double* e1, size_t n, int batches = 20);

}  // namespace afm::signal
