// Recordings of nonlinear mechanical oscillators for the doctor (issue 14 part 2), generated from
// their equations: the Bouc-Wen hysteretic benchmark (Noel & Schoukens 2016) and a Silverbox-like
// Duffing oscillator, plus the same oscillator without its nonlinearity (the null case). They are
// "non-AFM" recordings: force (N) in, displacement (m) out, with the small-signal linear model as
// the nominal.
//
// Generation: the input is computed at fs and held over each sample (the recording convention of
// docs/doctor.md); the oscillator is integrated by RK4 at fs * oversample (15 kHz for the
// benchmark's 750 Hz and 20x) with physics::RestoringForceMode, and sampled at fs (row k: the
// input held over [t_k, t_k + 1/fs), the output at t_k). Gaussian output noise of `noise_rms_m`
// is added (seeded).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/status.hpp"
#include "afm/physics/restoring_force.hpp"
#include "afm/recording/recording.hpp"

namespace afm::doctor {

// m y'' + c y' + k y + z + k3 y^3 = u,  z' = alpha y' - beta (gamma |y'| z + delta y' |z|) (nu = 1).
struct OscillatorParams {
  double m_kg = 2.0;           // (0, 1e6]
  double c_N_s_per_m = 10.0;   // [0, 1e9]
  double k_N_per_m = 5e4;      // (0, 1e12]
  double alpha_N_per_m = 5e4;  // [0, 1e12], 0: no hysteresis
  double beta_per_m = 1e3;     // [0, 1e12]
  double gamma = 0.8;          // [-1e3, 1e3]
  double delta = -1.1;         // [-1e3, 1e3]
  double k3_N_per_m3 = 0.0;    // [-1e20, 1e20], cubic stiffness
  Status Validate() const;
  // The normalised mode (restoring_force.hpp): K0 = k + alpha, q = K0 y.
  physics::RestoringForceParams Normalised() const;
  double K0() const { return k_N_per_m + alpha_N_per_m; }
};

// The benchmark's oscillator (Noel & Schoukens 2016).
OscillatorParams BoucWenBenchmark();
// A Silverbox-like Duffing oscillator (m x'' + c x' + k x + k3 x^3 = u): m = 1 kg, 60 Hz, zeta
// 0.03, k3 such that k3 x^3 = 0.5 k x at x = 1 mm (hardening).
OscillatorParams SilverboxLike();

struct MultisineOptions {
  double fs_hz = 750.0;                   // [1, 1e7]
  size_t period_samples = 8192;           // [64, 1e7]
  int periods = 4;                        // [1, 1000]
  double f_lo_hz = 5.0, f_hi_hz = 150.0;  // excited band, 0 < f_lo < f_hi < fs / 2
  double rms = 50.0;                      // input RMS (N), > 0
  uint64_t seed = 1;
  // Odd multisine with detection lines: only odd j are excited, and one odd line in every group
  // of 4 (chosen at random) is left out, so that the distortion of odd and of even nonlinearities
  // shows at different lines (nonlinearity.hpp, the lines test).
  bool odd_only = false;
  Status Validate() const;
};
// Random-phase multisine: every line j fs / N within [f_lo, f_hi] (odd_only: see above) with
// equal amplitude and a uniform random phase, scaled to `rms`, repeated `periods` times.
Result<std::vector<double>> Multisine(const MultisineOptions& o);
// Linear swept sine a sin(2 pi (f0 t + (f1 - f0) t^2 / (2 T))), T = n / fs.
std::vector<double> SweptSine(double fs_hz, size_t n, double f0_hz, double f1_hz, double amplitude);

struct OscillatorRecordingOptions {
  double fs_hz = 750.0;      // [1, 1e7]
  int oversample = 20;       // RK4 substeps per sample, [1, 1000]
  double noise_rms_m = 0.0;  // output noise, m, >= 0
  uint64_t seed = 1;
  bool linear = false;  // drop alpha (its stiffness kept in k) and k3: the null case
  Status Validate() const;
};
// The recording (input "force_N", output "displacement_m") and its nominal: the small-signal
// mode gain 1/K0, f = sqrt(K0/m)/(2 pi), zeta = c / (2 sqrt(m K0)).
Result<recording::Recording> OscillatorRecording(const OscillatorParams& p, const std::vector<double>& u_N,
                                                 const OscillatorRecordingOptions& o);

}  // namespace afm::doctor
