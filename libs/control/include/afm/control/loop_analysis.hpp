// Loop analysis for a linear(ised) controller on a plant (thesis 6.3-6.5, THESIS_NOTES 9-10).
//
// Definitions (topography is an output disturbance d_o, thesis 6.3):
//     L = P C,   S = 1 / (1 + L)  (d_o -> error),   T = L / (1 + L),
//     Su = -C / (1 + L)  (d_o -> control: the image; its -3 dB bandwidth is the closed-loop
//                         image bandwidth),
// C the controller's discrete response from the error to the command (ControllerLti), P the
// plant as the discrete controller sees it.
//
// Sampled-data convention (stated once, used everywhere): the controller runs at T = dt_s
// (60 kHz). The DAC holds each command for one period (zero-order hold) and the command computed
// from the sample taken at t_k is applied from t_{k + d} on, d = computation_delay_samples
// (default 1: a real-time DSP that writes the DAC one period after the ADC sample; 0 is the
// in-process lockstep simulation, where the command computed from the sample at t_k acts from
// t_k on). For a plant model G(s) (ModalTf, including its own delay tau) the discrete plant is
// the exact ZOH equivalent with input delay d T + tau:  P(z) = Z{ZOH G(s) e^{-s(dT + tau)}},
// evaluated at z = e^{j 2 pi f T} for f below the Nyquist frequency. For a measured FRF G(jw) of
// the continuous plant, P(f) = G(jw) (1 - e^{-jwT})/(jwT) e^{-jw d T} (ZOH and delay as factors,
// aliasing neglected: fine well below Nyquist). For an FRF measured through the sampled loop
// itself (u[k] -> y[k]), use FrfKind::kSampled: only the extra delay factor is applied.
//
// Margins: at each crossing of the negative real axis (phase -180 deg) where |L| < 1, the gain can
// grow by -20 log10 |L| before L touches -1: the gain margin is the smallest of these. Where
// |L| > 1 (conditionally stable loops, e.g. a controller inverting a lightly damped mode), the
// gain can shrink by 20 log10 |L|: the gain reduction margin is the smallest of these. Phase
// margin = min over the |L| = 1 crossings of the angular distance of L from -1,
// |180 deg + arg L| (wrapped); crossover = the lowest |L| = 1 crossing. Margins describe distance
// from -1 only; whether the loop is stable is told by `stable` (closed-loop eigenvalues, model
// plant) or, for an FRF, by the caller's Nyquist argument.
#pragma once
#include <complex>
#include <limits>
#include <string>
#include <vector>

#include "afm/control/controller.hpp"
#include "afm/core/status.hpp"
#include "afm/signal/lti.hpp"

namespace afm::control {

using cd = std::complex<double>;

struct LoopOptions {
  double dt_s = 1.0 / 60000.0;
  int computation_delay_samples = 1;
  double f_min_hz = 0.1;  // lowest analysis frequency (well below crossover: Su reference)
  double f_max_hz = 0.0;  // 0: 0.999 of the Nyquist frequency
  int points = 3000;      // log-spaced grid points (crossings are refined by bisection)
  Status Validate() const;
};

// Frequency response of the plant from the DAC command (control V) to the PSD (V).
struct Frf {
  std::vector<double> f_hz;  // increasing, > 0
  std::vector<cd> h;
};
enum class FrfKind { kContinuous, kSampled };

// Reads a CSV with a header naming the columns: f_hz plus either (re, im) or (mag_db, phase_deg).
Result<Frf> ReadFrfCsv(const std::string& path);
Status WriteFrfCsv(const std::string& path, const Frf& frf);
// The continuous model's response at the given frequencies (what an ideal measurement gives).
Frf FrfFromModel(const signal::ModalTf& g, const std::vector<double>& f_hz);
// Log-spaced frequencies.
std::vector<double> LogSpace(double f0, double f1, int n);

// The margins and their frequencies default to "no crossing found" (+inf margin, NaN frequency).
struct LoopMargins {
  static constexpr double kNone = std::numeric_limits<double>::infinity();
  static constexpr double kNoFreq = std::numeric_limits<double>::quiet_NaN();
  double gain_margin_db = kNone;            // +inf when no crossing with |L| < 1
  double gm_freq_hz = kNoFreq;              // NaN when none
  double gain_reduction_margin_db = kNone;  // +inf when no crossing with |L| > 1
  double gr_freq_hz = kNoFreq;
  double phase_margin_deg = kNone;      // +inf when |L| never crosses 1
  double crossover_hz = kNoFreq;        // lowest gain crossover, NaN when none
  double pm_freq_hz = kNoFreq;          // the crossover where the phase margin is smallest
  double su_low_freq = 0;               // |Su| at the lowest analysis frequency (reference), V/V
  double su_bandwidth_hz = 0;           // first f where |Su| < su_low_freq / sqrt(2); NaN when none
  double s_peak_db = 0, s_peak_hz = 0;  // max |S|
  double t_peak_db = 0, t_peak_hz = 0;  // max |T|
  double su_peak = 0, su_peak_hz = 0;   // max |Su| (V/V)
  bool stability_known = false;         // true with a model plant
  bool stable = false;
  double max_pole_radius = 0;  // largest closed-loop eigenvalue magnitude (model plant)
  std::vector<double> phase_crossings_hz, gain_crossings_hz;
};

struct LoopReport {
  std::vector<double> f_hz;
  std::vector<cd> C, P, L, S, T, Su;
  LoopMargins margins;
};

// The discrete plant P(z) (with the computation delay) of a model, as a delay-carrying
// DiscreteStateSpace.
Result<signal::DiscreteStateSpace> DiscretePlant(const signal::ModalTf& g, const LoopOptions& o);
// Delay-free realisation of a DiscreteStateSpace (past inputs as extra states).
ControllerLti DelayFree(const signal::DiscreteStateSpace& d);

Result<LoopReport> AnalyzeLoop(const ControllerLti& c, const signal::ModalTf& plant, const LoopOptions& o = {});
// Plant given as an FRF: the grid is the FRF's own frequency range (log-interpolated in
// magnitude and unwrapped phase); stability is not known (margins only).
Result<LoopReport> AnalyzeLoopFrf(const ControllerLti& c, const Frf& plant, const LoopOptions& o = {}, FrfKind kind = FrfKind::kContinuous);

// The unit-gain integral controller exactly as IntegralController implements it (ki = 1/s):
// C(z) = T z / (z - 1).
ControllerLti UnitIntegral(double dt_s);
// Highest ki keeping gain margin gm_db: since L(ki) = ki L1 the phase crossings do not move, and
// ki = 10^(-gm_db/20) / max |L1(f_pc)|. Verified by AnalyzeLoop at that gain.
struct GainForMargin {
  double gain = 0;   // ki, 1/s
  double gm_db = 0;  // achieved gain margin (from AnalyzeLoop)
  double gm_freq_hz = 0;
  double phase_margin_deg = 0, crossover_hz = 0, su_bandwidth_hz = 0;
  bool stable = false;
};
Result<GainForMargin> HighestIGainForMargin(const signal::ModalTf& plant, double gm_db, const LoopOptions& o = {});
// The same for any linear controller scaled by a positive factor k (returns k).
Result<GainForMargin> HighestGainForMargin(const ControllerLti& unit, const signal::ModalTf& plant, double gm_db,
                                           const LoopOptions& o = {});

// Thesis 6.5 I-gain selection by bisection on an FRF (THESIS_NOTES 10, step 4): a gain passes
// when the -3 dB bandwidth of Su (relative to 1/DCgain) does not exceed w_r1 and
// |Su(jw)| < delta / DCgain for all FRF frequencies above w0 = min(w_z1, w_r1). We add one
// condition the thesis does not state: the loop must not encircle -1 (|L| < 1 at every phase
// crossing), because past the stability limit |Su| can be small again. Start: passing list
// {w_r1/(20 DCgain)}, failing list {20 w_r1/DCgain}, first guess w_r1/DCgain (all in 1/s,
// w in rad/s); next guess the mean of the highest passing and lowest failing gain; stop when two
// successive passing gains give w_-3dB within rel_tol, or the bracket is narrower than 1e-4.
// min_gain_margin_db (ours, default 0: the condition above) tightens the encirclement test to
// |L| < 10^(-min_gain_margin_db / 20) at every phase crossing.
struct BisectionOptions {
  double delta = 0.4;
  double min_gain_margin_db = 0.0;  // [0, 40]
  double rel_tol = 0.01;
  int max_iter = 60;
  FrfKind kind = FrfKind::kContinuous;
};
struct BisectionStep {
  double ki = 0, w3db_hz = 0, su_max_above_w0 = 0;  // |Su| max above w0, V/V
  bool pass = false;
  std::string reason;  // why it failed
};
struct BisectionResult {
  double ki = 0;       // the selected gain (highest passing), 1/s
  double w3db_hz = 0;  // its Su bandwidth
  std::vector<double> passing, failing;
  std::vector<BisectionStep> steps;
};
Result<BisectionResult> TuneIGainBisection(const Frf& frf, double f_r1_hz, double f_z1_hz, double dc_gain, const BisectionOptions& b = {},
                                           const LoopOptions& o = {});

// Thesis 6.5 step 5 (eqs. 6.25, 6.26; THESIS_NOTES 10): the scan-speed range of an I loop.
// Upper bound: on the steepest slope the probe can follow (a wall seen through a tip of half-angle
// a_p has slope cot a_p) the I loop's steady ramp error must stay within the set-point's distance
// to pull-off, margin = |y_s - y_po| (PSD volts). With u' = -ki e (our ki: control volts per
// second per PSD volt of error, loop gain ki DCgain / s) and a hard sample, y = DCgain u + S h with
// S = DCgain / k_zp, so e_ss = S h' / (DCgain ki) = v cot(a_p) / (ki k_zp) and
//   v_max = margin tan(a_p) ki k_zp.
// (THESIS_NOTES restate 6.25 with a further 1 / DCgain; for our ki the steady error carries no
// DCgain, which the test checks by simulating the loop.)
// Lower bound: the smallest feature (tip radius R_p) is crossed in 4 R_p per response time of
// the loop: v_min = 4 R_p f, f the closed-loop -3 dB bandwidth.
// Units: margin_V PSD volts, a_p radians (0, pi/2), ki 1/s, k_zp m per control volt, R_p m,
// f Hz; speeds m/s.
struct ScanSpeedRange {
  double v_min_m_s = 0, v_max_m_s = 0;
};
Result<ScanSpeedRange> ScanSpeedRangeI(double margin_V, double tip_half_angle_rad, double ki_per_s, double k_zp_m_per_V,
                                       double tip_radius_m, double f3db_hz);

}  // namespace afm::control
