// The first pole-zero pair of a measured in-contact FRF (thesis 6.5 step 3, 6.9.1): least squares
// of
//   G(f) = K (s^2/wz^2 + 2 zeta_z s/wz + 1) / (s^2/wp^2 + 2 zeta_p s/wp + 1) e^{-s tau},  s = j 2 pi f,
// to the FRF on [20 Hz, min(1.6 f_z, 2.5 kHz)], each bin's complex error relative to |G| and
// weighted by sqrt(coherence). K in PSD V per control V, frequencies in Hz, tau in s (a pure delay
// standing in for the neglected higher modes and the amplifier). Starting values are the caller's
// (the DC level, the resonance peak and the notch above it); the search keeps K within x/3 of its
// start, f_p and f_z within x/1.3, dampings in [1e-4, 0.5] and tau in [0, 300 us].
#pragma once
#include <complex>
#include <string>
#include <vector>

#include "afm/control/loop_analysis.hpp"
#include "afm/control/raoc.hpp"
#include "afm/core/status.hpp"

namespace afm::tune {

struct PairFit {
  control::RaocCharacteristics ch;  // K (dc_gain_V_per_V), f_r1_hz, zeta_r1, f_z1_hz, zeta_z1
  double delay_s = 0;
  double fit_rms_rel = 0;  // RMS of the weighted relative complex error over the band
  size_t bins = 0;         // FRF bins in the band
};

// The model above at f (Hz) for p = (log K, log f_p/Hz, zeta_p, log f_z/Hz, zeta_z, tau/us).
std::complex<double> PairModel(double f_hz, const double p[6]);

// frf and coherence of the same length (coherence in [0, 1]); refuses a band of fewer than 8 bins
// and a fit the solver could not use ("pole-zero fit failed: ...").
Result<PairFit> FitFirstPair(const control::Frf& frf, const std::vector<double>& coherence, double dc_start_V_per_V, double f_p_start_hz,
                             double f_z_start_hz);

}  // namespace afm::tune
