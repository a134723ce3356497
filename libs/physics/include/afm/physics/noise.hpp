// Noise and disturbances (thesis 2.5, Ch. 3 Eq. 3.4-3.13, 6.9.2).
//
// Conventions used throughout:
//  * PSDs are ONE-SIDED, per hertz, over 0 <= f <= fs/2 (units^2/Hz); the variance is the integral.
//  * Peak-to-peak figures map to RMS with a crest factor of 3: p-p = 6 sigma (+-3 sigma holds
//    99.7 % of a Gaussian's samples). So the thesis-rig's "2 A p-p" noise is 0.33 A RMS and the
//    amplifier's 50 mV p-p output noise is 8.3 mV RMS.
//  * A white sequence of variance sigma^2 at sample rate fs has the one-sided PSD 2 sigma^2 / fs.
//  * Real-time generators: Configure (allocates, may fail) once, then Step(Rng&) never allocates,
//    throws or logs. Every generator draws from the afm::Rng it is given (one stream per
//    component, see rng.hpp).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/rng.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::physics {

class Cantilever;

inline constexpr double kCrestFactor = 3.0;  // peak / RMS; p-p = 2 * 3 * RMS
inline constexpr double PeakToPeakFromRms(double rms) { return 2.0 * kCrestFactor * rms; }
inline constexpr double RmsFromPeakToPeak(double pp) { return pp / (2.0 * kCrestFactor); }
inline constexpr double kPlanck = 6.62607015e-34;     // J s
inline constexpr double kSpeedOfLight = 299792458.0;  // m/s

// Stationary variance of y[k] = C x[k] + D w[k], x[k+1] = A x[k] + B w[k], w unit white (SISO,
// A stable; doubling algorithm). Configuration-time helper.
double StationaryVariance(const signal::Mat& A, const signal::Mat& B, const signal::Mat& C, double D);

// White Gaussian noise with a given one-sided PSD (units^2/Hz) at sample rate fs:
// sigma = sqrt(psd fs / 2). Used for shot noise and Johnson noise.
class WhiteNoise {
 public:
  Status Configure(double psd_one_sided, double sample_rate_hz);
  double Step(Rng& rng) noexcept { return sigma_ * rng.Normal(); }
  double sigma() const { return sigma_; }

 private:
  double sigma_ = 0.0;
};

// Unit white Gaussian noise through a discrete linear filter, scaled so the output RMS is exact.
// The filter is the bilinear (Tustin) map of a continuous strictly proper SISO prototype with
// frequency prewarping at prewarp_hz (the prototype's response there is kept exactly).
class ShapedNoise {
 public:
  Status Configure(const signal::StateSpace& prototype, double prewarp_hz, double rms, double sample_rate_hz);
  // Zero state (a start-up transient follows) or a draw from the stationary distribution.
  void Reset();
  void ResetStationary(Rng& rng) noexcept;
  double Step(Rng& rng) noexcept;
  double rms() const { return rms_; }
  double sample_rate_hz() const { return fs_; }
  // One-sided PSD of the output at f (units^2/Hz), exact for the discrete filter.
  double Psd(double f_hz) const;
  // Equivalent noise bandwidth: variance / PSD(0) (Hz); the prototype must pass DC.
  double EquivalentNoiseBandwidthHz() const { return rms_ * rms_ / Psd(0.0); }

 private:
  int n_ = 0;
  std::vector<double> ad_, bd_, cd_, x_, xn_, chol_;
  double dd_ = 0.0, scale_ = 0.0, rms_ = 0.0, fs_ = 0.0;
};

// Band-limited white noise (thesis 6.9.2: 2 A p-p = 0.33 A RMS within 10 kHz, 60 kHz sampling):
// white Gaussian through an order-N Butterworth low-pass whose -3 dB frequency is `bandwidth_hz`
// (bilinear, prewarped at it), scaled to `rms` exactly.
struct BandLimitedNoiseParams {
  double rms = 0.0;              // output RMS (units of the signal), >= 0
  double bandwidth_hz = 10e3;    // -3 dB frequency of the PSD, (0, fs/2)
  int order = 2;                 // Butterworth order, [1, 8]
  double sample_rate_hz = 60e3;  // (0, 1e9]
  Status Validate() const;
  // JSON: {"rms" | "peak_to_peak" (= 6 rms), "bandwidth_hz", "order", "sample_rate_hz"}.
  static Result<BandLimitedNoiseParams> FromJson(const Json& j, const std::string& path);
};

class BandLimitedNoise {
 public:
  Status Configure(const BandLimitedNoiseParams& p);
  void Reset() { f_.Reset(); }
  void ResetStationary(Rng& rng) noexcept { f_.ResetStationary(rng); }
  double Step(Rng& rng) noexcept { return p_.rms > 0 ? f_.Step(rng) : 0.0; }
  double Psd(double f_hz) const { return p_.rms > 0 ? f_.Psd(f_hz) : 0.0; }
  double EquivalentNoiseBandwidthHz() const { return f_.EquivalentNoiseBandwidthHz(); }
  const BandLimitedNoiseParams& params() const { return p_; }

 private:
  BandLimitedNoiseParams p_;
  ShapedNoise f_;
};

// ---- Thermal (Brownian) noise, thesis 2.5 and Eq. 3.8-3.10 ----------------------------------
// Oscillator x'' m + b x' + k x = F_th with b = 2 zeta m w0 = k / (w0 Q). The thermal force is
// white with one-sided PSD S_F = 4 kB T b = 4 kB T k / (w0 Q) (N^2/Hz); then <x^2> = kB T / k for
// any damping (in contact, k includes the contact stiffness; b stays the free damping).
double ThermalForcePsd(double temperature_k, double stiffness_n_per_m, double f0_hz, double q);
// Displacement PSD at f: S_F / k^2 / ((1 - r^2)^2 + (r/Q)^2), r = f/f0; 4 kB T / (k w0 Q) for
// f << f0 (Eq. 3.8), Q^2 times that at f0 (Eq. 3.10).
double ThermalDisplacementPsd(double temperature_k, double stiffness_n_per_m, double f0_hz, double q, double f_hz);
double ThermalRms(double temperature_k, double stiffness_n_per_m);  // sqrt(kB T / k), m

// m x'' + b x' + k x = F (k includes any contact stiffness; b is the free damping).
struct ModalOscillator {
  double mass_kg = 0;            // > 0
  double stiffness_n_per_m = 0;  // > 0
  double damping_n_s_per_m = 0;  // > 0 (a stationary thermal state needs dissipation)
};
// Standard deviation (N) of a force sample held over each period dt (ZOH) such that the exact ZOH
// discretisation of the oscillator has the stationary displacement variance kB T / k exactly. For
// w0 dt -> 0 it tends to sqrt(S_F / (2 dt)) = sqrt(2 kB T b / dt); at 11.5 kHz and 60 kHz sampling
// the held force is 6.3 % stronger than that limit (the ZOH spectrum droops at the resonance).
double ThermalForceSigmaZoh(const ModalOscillator& osc, double temperature_k, double dt_s);

class ThermalForceNoise {
 public:
  Status Configure(const ModalOscillator& osc, double temperature_k, double dt_s);
  double Step(Rng& rng) noexcept { return sigma_ * rng.Normal(); }
  double sigma_n() const { return sigma_; }

 private:
  double sigma_ = 0.0;
};

// Independent thermal forces on every flexural mode of a cantilever (the modal-force inputs of
// Cantilever::StateSpace), each calibrated with ThermalForceSigmaZoh on its diagonal mass,
// stiffness (+ phi_i(x_p)^2 k_contact) and damping.
class ThermalNoiseBank {
 public:
  Status Configure(const Cantilever& c, double temperature_k, double dt_s, double contact_stiffness_n_per_m = 0.0);
  void Step(Rng& rng, double* forces_n) noexcept;  // writes size() values
  int size() const { return static_cast<int>(sigma_.size()); }
  const std::vector<double>& sigmas() const { return sigma_; }

 private:
  std::vector<double> sigma_;
};

// ---- Optical lever: shot noise and laser back-action (thesis 2.5) ---------------------------
// Shot noise of the photocurrent I = R_d P_det: S_I = 2 q I (A^2/Hz), as PSD-amplifier output
// voltage S_V = 2 q I G^2 (V^2/Hz); white. Back-action: the photon flux pushes the cantilever with
// F = (1 + r) P / c; its fluctuation is a white force with S_F = ((1 + r)/c)^2 (RIN P^2 + 2 h nu P)
// (N^2/Hz; technical intensity noise plus the photon shot noise). The thesis gives no values; the
// defaults are OUR ASSUMPTIONS for a red diode laser and a Si PSD.
struct OpticalNoiseParams {
  double power_on_cantilever_w = 1e-3;  // laser power incident on the cantilever
  double reflectivity = 0.9;            // of the cantilever's back (Al coating)
  double power_on_detector_w = 0.5e-3;  // reflected power reaching the PSD
  double wavelength_m = 670e-9;
  double rin_per_hz = 1e-13;            // relative intensity noise, -130 dB/Hz
  double responsivity_a_per_w = 0.45;   // photodiode responsivity
  double transimpedance_V_per_a = 1e4;  // PSD amplifier gain
  Status Validate() const;
  // JSON: {"power_on_cantilever_mw", "reflectivity", "power_on_detector_mw", "wavelength_nm",
  //        "rin_per_hz", "responsivity_a_per_w", "transimpedance_v_per_a"}
  static Result<OpticalNoiseParams> FromJson(const Json& j, const std::string& path);

  double PhotocurrentA() const { return responsivity_a_per_w * power_on_detector_w; }
  double ShotCurrentPsd() const;  // A^2/Hz
  double ShotVoltagePsd() const;  // V^2/Hz at the PSD amplifier output
  double BackActionMeanForceN() const;
  double BackActionForcePsd() const;  // N^2/Hz
};

// ---- Floor vibration (thesis 2.5: mechanical vibrations) ------------------------------------
// Band-limited base motion (relative probe-sample displacement, m), Gaussian, scaled to `rms_m`:
//  "resonant":  white noise through w0^2 / (s^2 + 2 zeta w0 s + w0^2) (a lightly damped support
//               resonance; PSD flat below f0, peak, f^-4 above),
//  "one_over_f2": white noise through wc / (s + wc) (PSD flat below fc, f^-2 above: 1/f^2-like).
// The thesis's instrument sits on a pneumatic table in an acoustic chamber and gives no spectrum;
// the defaults (resonant, 15 Hz, zeta 0.1, 0.5 nm RMS) are OUR ASSUMPTIONS.
enum class VibrationShape { kResonant, kOneOverF2 };
struct FloorVibrationParams {
  double rms_m = 0.5e-9;
  VibrationShape shape = VibrationShape::kResonant;
  double f0_hz = 15.0;  // resonance (resonant) or corner (one_over_f2) frequency, (0, fs/2)
  double zeta = 0.1;    // resonant only, (0, 2]
  double sample_rate_hz = 60e3;
  Status Validate() const;
  // JSON: {"rms_nm", "shape": "resonant"|"one_over_f2", "f0_hz", "zeta", "sample_rate_hz"}
  static Result<FloorVibrationParams> FromJson(const Json& j, const std::string& path);
};

class FloorVibration {
 public:
  Status Configure(const FloorVibrationParams& p);
  void ResetStationary(Rng& rng) noexcept { f_.ResetStationary(rng); }
  double Step(Rng& rng) noexcept { return p_.rms_m > 0 ? f_.Step(rng) : 0.0; }  // m
  double Psd(double f_hz) const { return p_.rms_m > 0 ? f_.Psd(f_hz) : 0.0; }   // m^2/Hz

 private:
  FloorVibrationParams p_;
  ShapedNoise f_;
};

// ---- 1/f noise generator ---------------------------------------------------------------------
// Target one-sided PSD c / f between f_min and f_max (flat below f_min, falling as f^-2 above
// f_max). Sum of independent first-order low-pass sections (corners spaced `sections_per_decade`
// per decade from f_min / 10 to min(10 f_max, fs / 4)), weighted ~ 1/f_k, normalised so the PSD
// equals c / f at the geometric centre of [f_min, f_max].
struct PinkNoiseParams {
  double psd_at_1hz = 0.0;      // c (units^2), >= 0
  double f_min_hz = 1.0;        // (0, f_max)
  double f_max_hz = 1e3;        // (f_min, fs/2)
  int sections_per_decade = 3;  // [1, 10]
  double sample_rate_hz = 60e3;
  Status Validate() const;
};

class PinkNoise {
 public:
  Status Configure(const PinkNoiseParams& p);
  double Step(Rng& rng) noexcept;
  void ResetStationary(Rng& rng) noexcept;
  double Psd(double f_hz) const;  // the generator's exact one-sided PSD
  double Variance() const;        // its total variance
  int sections() const { return static_cast<int>(a_.size()); }

 private:
  PinkNoiseParams p_;
  std::vector<double> a_, b_, x_;
  double gain_ = 0.0;
};

// ---- Piezoresistive cantilever noise (thesis Ch. 3, Eq. 3.4-3.13) ----------------------------
// U-shaped piezoresistor of two legs (length L_leg, total width w, doped depth t_d, hole density
// p, mobility mu) in one arm of a Wheatstone bridge biased at V_B:
//   R = 4 L_leg / (q mu p t_d w)                     (so that 4 kB T R = Eq. 3.5's integrand)
//   Johnson  S_J = 4 kB T R                (Eq. 3.4), V_J^2 = S_J (f_max - f_min)
//   Hooge    S_H = alpha V_B^2 / (N f), N = p L_leg t_d w  (Eq. 3.6), V_H^2 = alpha V_B^2/N ln(f_max/f_min)
//   bridge   V_o = V_B dR / (4 R),  dR/R = 3 pi_L E t (L_c - L_leg/2) z_c / (2 L_c^3)  (Eq. 3.11-3.12)
//   thermomechanical (below resonance) z_tm^2 = 4 kB T (f_max - f_min) / (k_c w_c Q_c)  (Eq. 3.9)
// minimum detectable tip displacement z_min = sqrt((V_J^2 + V_H^2) / (dV_o/dz)^2 + z_tm^2).
// The thesis's design example (600 x 50 x 0.2 um, 785 Hz, 2.9 nm RMS in 100-400 Hz) does not
// print the electrical parameters (they come from its ref. [38]); the defaults below are OUR
// ASSUMPTIONS of typical values, so this model does not claim to reproduce the 2.9 nm.
struct PiezoresistorParams {
  double temperature_k = 295.0;
  double bias_V = 2.0;                        // V_B
  double hooge_alpha = 1e-5;                  // alpha (dimensionless; annealing dependent)
  double doping_m3 = 1e25;                    // p (1e19 cm^-3)
  double mobility_m2_per_V_s = 0.01;          // mu (100 cm^2/V s, holes at 1e19 cm^-3)
  double leg_length_m = 200e-6;               // L_leg
  double doped_thickness_m = 0.05e-6;         // t_d
  double width_m = 50e-6;                     // w (total)
  double thickness_m = 0.2e-6;                // t (total)
  double length_m = 600e-6;                   // L_c
  double youngs_modulus_pa = 169e9;           // E
  double piezo_coefficient_per_pa = 7.2e-10;  // pi_L, p-type <110>
  Status Validate() const;
  static Result<PiezoresistorParams> FromJson(const Json& j, const std::string& path);

  double ResistanceOhm() const;
  double Carriers() const;                                    // N
  double JohnsonPsd() const;                                  // V^2/Hz
  double JohnsonRms(double f_min_hz, double f_max_hz) const;  // V
  double HoogePsd(double f_hz) const;                         // V^2/Hz
  double HoogeRms(double f_min_hz, double f_max_hz) const;    // V
  double SensitivityVPerM() const;                            // dV_o / dz_c
  double ThermomechanicalRms(double k_n_per_m, double f0_hz, double q, double f_min_hz,
                             double f_max_hz) const;  // m, valid below resonance
  double MinimumDetectableDisplacement(double k_n_per_m, double f0_hz, double q, double f_min_hz,
                                       double f_max_hz) const;  // m RMS
};

// Real-time voltage noise of a piezoresistor: Johnson (white) + Hooge (1/f over [f_min, f_max]).
class PiezoresistorNoise {
 public:
  Status Configure(const PiezoresistorParams& p, double f_min_hz, double f_max_hz, double sample_rate_hz);
  double Step(Rng& rng) noexcept { return johnson_.Step(rng) + hooge_.Step(rng); }  // V
  const PinkNoise& hooge() const { return hooge_; }
  const WhiteNoise& johnson() const { return johnson_; }

 private:
  WhiteNoise johnson_;
  PinkNoise hooge_;
};

}  // namespace afm::physics
