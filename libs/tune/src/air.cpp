// The `air` analyser (air.hpp: steps, stop reasons, thesis 6.5 step 1).
#include "afm/tune/air.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/validate.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::tune {

namespace {

constexpr double kBlockS = 10e-3;  // the DC level's averaging time

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Index of the bin nearest to f (f_hz ascending, non-empty).
size_t Nearest(const std::vector<double>& f_hz, double f) {
  const auto it = std::lower_bound(f_hz.begin(), f_hz.end(), f);
  if (it == f_hz.end()) return f_hz.size() - 1;
  const size_t i = static_cast<size_t>(it - f_hz.begin());
  return (i > 0 && f - f_hz[i - 1] < *it - f) ? i - 1 : i;
}

}  // namespace

Status AirOptions::Validate(double fs) const {
  if (!(f_min_hz > 0 && f_min_hz < f_max_hz)) return Status::InvalidArgument("air.f_min_hz: must be > 0 and below f_max_hz");
  if (!(f_max_hz < 0.5 * fs))
    return Status::InvalidArgument("air.f_max_hz: " + FormatNumber(f_max_hz) + " Hz (allowed: below half the sample rate, " +
                                   FormatNumber(0.5 * fs) + " Hz)");
  if (!(prominence > 1 && prominence <= 1e3)) return Status::InvalidArgument("air.prominence: out of range (allowed (1, 1000])");
  if (!(min_coherence >= 0 && min_coherence <= 1)) return Status::InvalidArgument("air.min_coherence: out of range (allowed [0, 1])");
  if (!(contact_threshold_V > 0 && contact_threshold_V <= 10))
    return Status::InvalidArgument("air.contact_threshold_V: out of range (allowed (0, 10] V)");
  return Status::Ok();
}

Result<AirAnalysis> AnalyzeAir(const AirSignals& s, const AirOptions& o) {
  if (!(s.sample_rate_hz > 0 && std::isfinite(s.sample_rate_hz))) return Status::InvalidArgument("air: sample_rate_hz must be > 0");
  AFM_RETURN_IF_ERROR(o.Validate(s.sample_rate_hz));
  const size_t n = s.r_V.size();
  if (n != s.psd_V.size()) return Status::InvalidArgument("air: r_V and psd_V differ in length");
  if (n < 4096) return Status::InvalidArgument("air: " + std::to_string(n) + " samples (needs at least 4096; raise injection.duration_s)");
  if (!(std::isfinite(s.baseline_V) && s.baseline_rms_V >= 0 && std::isfinite(s.baseline_rms_V)))
    return Status::InvalidArgument("air: the free baseline must be finite, its RMS >= 0");
  AirAnalysis a;
  // 1. The DC level.
  const size_t blk = std::max<size_t>(1, static_cast<size_t>(std::llround(kBlockS * s.sample_rate_hz)));
  a.contact_limit_V = o.contact_threshold_V + 5.0 * s.baseline_rms_V;
  for (size_t i0 = 0; i0 + blk <= n; i0 += blk) {
    double m = 0;
    for (size_t i = i0; i < i0 + blk; ++i) m += s.psd_V[i];
    a.dc_departure_V = std::max(a.dc_departure_V, std::fabs(m / static_cast<double>(blk) - s.baseline_V));
  }
  if (!(a.dc_departure_V <= a.contact_limit_V))
    return Status::FailedPrecondition("contact detected: the PSD's level departed " + FormatFixed(1e3 * a.dc_departure_V, 2) +
                                      " mV from the free baseline (limit " + FormatFixed(1e3 * a.contact_limit_V, 2) +
                                      " mV): the tip touched the sample; the probe is retracted (raise job.engage.start_gap_nm or lower "
                                      "injection.amplitude_V)");
  // 2. The FRF.
  const signal::FrfEstimate e = signal::EstimateFrf(s.r_V.data(), s.psd_V.data(), n, s.sample_rate_hz);
  a.segments = e.segments;
  for (size_t i = 0; i < e.f_hz.size(); ++i) {
    if (e.f_hz[i] < o.f_min_hz || e.f_hz[i] > o.f_max_hz) continue;
    a.f_hz.push_back(e.f_hz[i]);
    a.mag.push_back(std::abs(e.h[i]));
    a.phase_deg.push_back(std::arg(e.h[i]) * 180.0 / 3.14159265358979323846);
    a.coherence.push_back(e.coherence[i]);
  }
  const size_t m = a.f_hz.size();
  if (m < 16)
    return Status::FailedPrecondition("air: fewer than 16 FRF bins in [f_min_hz, f_max_hz] (widen the band or lengthen the record)");
  a.median_coherence = Median(a.coherence);
  // 3. Candidates on the smoothed magnitude.
  std::vector<double> sm(m);
  for (size_t i = 0; i < m; ++i) {
    const size_t lo = i >= 2 ? i - 2 : 0, hi = std::min(m - 1, i + 2);
    double acc = 0;
    for (size_t j = lo; j <= hi; ++j) acc += a.mag[j];
    sm[i] = acc / static_cast<double>(hi - lo + 1);
  }
  size_t found = m;
  for (size_t i = 0; i < m && found == m; ++i) {
    const double f = a.f_hz[i];
    if (f / 1.3 < a.f_hz.front() || f * 1.3 > a.f_hz.back()) continue;
    const size_t l10 = Nearest(a.f_hz, f / 1.1), h10 = Nearest(a.f_hz, f * 1.1);
    bool is_max = true;
    for (size_t j = l10; j <= h10 && is_max; ++j) is_max = sm[j] <= sm[i];
    if (!is_max) continue;
    const double bg = std::sqrt(sm[Nearest(a.f_hz, f / 1.3)] * sm[Nearest(a.f_hz, f * 1.3)]);
    if (sm[i] >= o.prominence * bg) {
      found = i;
      a.background_V_per_V = bg;
    }
  }
  if (found == m) {
    if (!(a.median_coherence >= o.min_coherence))
      return Status::FailedPrecondition("SNR too low: the median coherence of perturbation and PSD over " + FormatNumber(o.f_min_hz) +
                                        " - " + FormatNumber(o.f_max_hz) + " Hz is " + FormatFixed(a.median_coherence, 3) + " (needs " +
                                        FormatNumber(o.min_coherence) +
                                        ") and no resonance stands out; the probe is retracted (raise injection.amplitude_V or "
                                        "injection.duration_s)");
    return Status::FailedPrecondition("resonance not found: no peak " + FormatNumber(o.prominence) + " x above its surroundings in " +
                                      FormatNumber(o.f_min_hz) + " - " + FormatNumber(o.f_max_hz) +
                                      " Hz although the response is coherent (median " + FormatFixed(a.median_coherence, 3) +
                                      "); the probe is retracted");
  }
  // The raw maximum near the candidate, refined by a parabola through log|G|.
  const double fc = a.f_hz[found];
  size_t ip = found;
  for (size_t j = Nearest(a.f_hz, fc / 1.1); j <= Nearest(a.f_hz, fc * 1.1); ++j)
    if (a.mag[j] > a.mag[ip]) ip = j;
  a.f_r1_hz = a.f_hz[ip];
  a.peak_V_per_V = a.mag[ip];
  if (ip > 0 && ip + 1 < m && a.mag[ip - 1] > 0 && a.mag[ip + 1] > 0) {
    const double y0 = std::log(a.mag[ip - 1]), y1 = std::log(a.mag[ip]), y2 = std::log(a.mag[ip + 1]);
    const double den = y0 - 2 * y1 + y2;
    if (den < 0) {
      const double d = std::clamp(0.5 * (y0 - y2) / den, -0.5, 0.5);
      a.f_r1_hz = a.f_hz[ip] + d * (a.f_hz[ip + 1] - a.f_hz[ip]);
      a.peak_V_per_V = std::exp(y1 - 0.25 * (y0 - y2) * d);
    }
  }
  // Half-power band and its coherence.
  const double half = a.peak_V_per_V / std::sqrt(2.0);
  size_t i1 = ip, i2 = ip;
  while (i1 > 0 && a.mag[i1] > half) --i1;
  while (i2 + 1 < m && a.mag[i2] > half) ++i2;
  if (a.mag[i1] <= half && a.mag[i2] <= half) a.zeta = (a.f_hz[i2] - a.f_hz[i1]) / (2.0 * a.f_r1_hz);
  size_t c1 = std::min(i1, ip > 0 ? ip - 1 : 0), c2 = std::max(i2, std::min(m - 1, ip + 1));
  a.coherence_at_peak = Median(std::vector<double>(a.coherence.begin() + c1, a.coherence.begin() + c2 + 1));
  if (!(a.coherence_at_peak >= o.min_coherence))
    return Status::FailedPrecondition("SNR too low: the median coherence of perturbation and PSD at the resonance near " +
                                      FormatFixed(a.f_r1_hz, 1) + " Hz is " + FormatFixed(a.coherence_at_peak, 3) + " (needs " +
                                      FormatNumber(o.min_coherence) +
                                      "); the probe is retracted (raise injection.amplitude_V or injection.duration_s)");
  return a;
}

Json AirAnalysis::ToJson() const {
  return Json{{"schema", "afm-air/1"},
              {"f_r1_hz", f_r1_hz},
              {"peak_V_per_V", peak_V_per_V},
              {"zeta", zeta},
              {"background_V_per_V", background_V_per_V},
              {"coherence_at_peak", coherence_at_peak},
              {"median_coherence", median_coherence},
              {"dc_departure_V", dc_departure_V},
              {"contact_limit_V", contact_limit_V},
              {"segments", segments},
              {"frf",
               {{"estimator", "G = P_r,psd / P_rr (Welch, Hann)"},
                {"f_hz", f_hz},
                {"mag_V_per_V", mag},
                {"phase_deg", phase_deg},
                {"coherence", coherence}}}};
}

}  // namespace afm::tune
