// Thesis 6.5 step 1 (THESIS_NOTES section 10): "in air, excite bending, find the resonance w_r1
// and its peak". The analyser of the `air` procedure: from what an out-of-contact experiment
// measured - the perturbation r (control volts, added to a held Vz through the injection port)
// and the PSD (volts), with the free baseline measured at the same hold before the perturbation -
// the FRF r -> PSD, the first resonance and its peak as the PSD sees it. Nothing here reads a
// simulator's parameters.
//
// Steps, each refusal a stop reason (Status FailedPrecondition, the text starting with it):
//  1. "contact detected": the PSD's DC level departed from the free baseline - the mean over any
//     10 ms block (the lever's own kHz ringing averages out; a touch that sticks moves it by the
//     deflection) differs from the baseline by more than contact_threshold_V + 5 x the
//     baseline's RMS. Out of contact the perturbation is zero-mean and the air path's static gain
//     is ~1e-4 V/V, so the level stays within a fraction of a millivolt.
//  2. the FRF G = P_ry / P_ru (Welch, Hann, automatic segments; r is the reference, so noise on the
//     PSD does not bias it), reported on [f_min, f_max].
//  3. candidates: smoothed |G| (moving mean over 5 bins) with a local maximum over +-10 % of its
//     frequency that stands prominence x (default 3) above the geometric mean of the smoothed
//     |G| at f / 1.3 and 1.3 f (so a rising background, the lever's base-acceleration term that
//     grows as f^2, is no peak). The first resonance is the lowest candidate; its frequency is
//     the raw |G|'s maximum within +-10 %, refined by a parabola through log|G| at the three bins
//     around it; its peak is |G| there; the half-power width gives zeta ~ (f2 - f1) / (2 f).
//  4. "SNR too low": the median coherence of r and PSD over the resonance's half-power band (at
//     least 3 bins) below min_coherence (0.8); without a candidate, the median coherence over
//     [f_min, f_max] below min_coherence (the PSD does not see the perturbation).
//  5. "resonance not found": no candidate although the response is coherent.
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::tune {

struct AirSignals {
  double sample_rate_hz = 0;       // > 0
  std::vector<double> r_V, psd_V;  // the perturbation applied over each sample, the PSD after it; same length, >= 4096
  double baseline_V = 0;           // the PSD's mean at the hold before the perturbation
  double baseline_rms_V = 0;       // its RMS about that mean, >= 0
};

struct AirOptions {
  double f_min_hz = 50, f_max_hz = 5000;  // band searched and reported, 0 < f_min < f_max < fs / 2
  double prominence = 3;                  // (1, 1e3]
  double min_coherence = 0.8;             // [0, 1]
  double contact_threshold_V = 2e-3;      // (0, 10]
  Status Validate(double fs_hz) const;
};

struct AirAnalysis {
  double f_r1_hz = 0;             // first resonance, Hz
  double peak_V_per_V = 0;        // |G| there, PSD volts per control volt
  double zeta = 0;                // from the half-power width (0 when a side is not within the band)
  double background_V_per_V = 0;  // geometric mean of the smoothed |G| at f_r1 / 1.3 and 1.3 f_r1
  double coherence_at_peak = 0;   // median over the half-power band
  double median_coherence = 0;    // over [f_min, f_max]
  double dc_departure_V = 0;      // largest |10 ms block mean - baseline|
  double contact_limit_V = 0;     // the limit it was held to
  int segments = 0;
  std::vector<double> f_hz, mag, phase_deg, coherence;  // the FRF r -> PSD on [f_min, f_max]
  Json ToJson() const;                                  // afm-air/1 without the FRF columns ("frf" holds them)
};

Result<AirAnalysis> AnalyzeAir(const AirSignals& s, const AirOptions& o = {});

}  // namespace afm::tune
