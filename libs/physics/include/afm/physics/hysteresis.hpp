// Piezoelectric hysteresis in the electrical path (thesis 2.3.5, 4.8; THESIS_NOTES section 4).
//
// Physical picture (thesis Fig. 2-16, eq. 2.68-2.72): the applied electrode voltage V splits into
// V_h across a lumped hysteretic element and V_p across the hysteresis-free capacitance C_p of the
// piezo material; the same charge q_p flows through both. Only V_p drives strain, and a fraction
// k_h of the material is hysteretic, so the strain is driven by the displacement-equivalent
// voltage
//     V_drive = V - k_h V_h,                     V = V_h + V_p,   V_p = q_p / C_p =: x.
// x is the charge in voltage units (volts of V_p). With k_h = 1, V_drive = x: strain follows
// charge without hysteresis (thesis Fig. 2-15) while both show hysteresis against V (Fig. 2-14).
// Step(V) returns V_drive (volts; multiply by the scanner sensitivity for metres, or pass it to
// NonlinearSensitivity / the creep block).
//
// A hysteresis law links q_p and V_h. Each law is a rate-independent operator y = H[u] (the
// output depends on the path of u, not on its timing); its orientation is fixed so that the loop
// in the (V_h, q_p) plane dissipates energy (loop integral of V_h dq_p > 0):
//   - "friction-like" laws, input charge, output voltage (thesis eq. 2.72, V_h = f(q_p, V_h,
//     sgn dq_p) dq_p): u = x, y = V_h. Their loops are clockwise in (u, y), the output saturates.
//       Bouc-Wen:  dy/du = A - beta sgn(du) |y|^(n-1) y - gamma |y|^n
//       Dahl (eq. 2.67): dy/du = sigma |1 - (y/Fc) sgn(du)|^i sgn(1 - (y/Fc) sgn(du))
//   - "polarisation-like" laws, input voltage, output charge (as the Preisach model of
//     ferroelectric P(E) and Coleman-Hodgdon's B(H)): u = V_h, y = x. Counter-clockwise loops;
//     the element softens (more charge per volt) as domains switch. (The thesis writes every law
//     with charge as input; for these two that orientation would either make the element stiffen
//     with amplitude, against Fig. 4-21, or generate energy, so the inverse orientation is used.)
//       Coleman-Hodgdon: dy/du = alpha sgn(du) (a u - y) + b      (a/2 <= b <= a)
//       Preisach: y = c u + sum_k w_k s_k,  s_k the state of relay k (alpha_k >= beta_k): it turns
//         to +1 when u reaches alpha_k and to -1 when u falls to beta_k (thesis eq. 2.65, Fig.
//         2-13), discretised on a grid of `levels` threshold values in [-range, range].
//
// Drives:
//   kElectricalPath (thesis 2.3.5): the law is driven by the charge flowing in the circuit, the
//     series condition V = V_h + x fixes u for each V:
//       ODE laws: du/dV = 1/(1 + f), dy/dV = f/(1 + f), f = dy/du, integrated in V by RK4 with
//       substeps |dV| <= max_substep_V (rate independent: only the change of V matters).
//       Preisach: exact, event by event. When u reaches a threshold the relays there switch as the
//       circuit supplies charge: u stays at the coercive value while they switch (a relay of the
//       grid stands for a population of domains, so its state may be fractional in [-1, 1]).
//   kInputDerivative (thesis 4.8 and its reference [95]): the law is driven by the input voltage
//     itself (u = V, i.e. by dV/dt instead of the current), and
//       charge-input laws: V_h = y, V_drive = V - k_h y (the usual "d V - h" Bouc-Wen piezo form);
//       voltage-input laws: x = y,  V_drive = (1 - k_h) V + k_h y.
//
// Real-time contract: Create allocates; Reset and Step never allocate, throw or log. Step's cost
// is bounded by max_substeps (ODE laws) or by the relay grid (Preisach, O(levels^2) per sample in
// the worst case, typically a few relay levels).
#pragma once
#include <cstddef>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"

namespace afm::physics {

enum class HysteresisLaw { kBoucWen, kDahl, kColemanHodgdon, kPreisach };
enum class HysteresisDrive { kElectricalPath, kInputDerivative };

const char* HysteresisLawName(HysteresisLaw law);        // "bouc_wen", "dahl", ...
const char* HysteresisDriveName(HysteresisDrive drive);  // "electrical_path", "input_derivative"

// Bouc-Wen, u and y in volts. JSON {"a", "beta_per_v_n", "gamma_per_v_n", "n"}.
struct BoucWenParams {
  double a = 1.0;        // A, initial slope dy/du (dimensionless), (0, 100]
  double beta = 0.015;   // 1/V^n, > 0
  double gamma = 0.005;  // 1/V^n, |gamma| <= beta; beta + gamma > 0
  double n = 1.0;        // exponent, [1, 10]
  // Saturation |y| -> (A / (beta + gamma))^(1/n) (50 V for the defaults).
  double Saturation() const;
  static const FieldTable<BoucWenParams>& Fields();
  Status Validate() const;
};

// Dahl, JSON {"sigma", "fc_v", "exponent"}.
struct DahlParams {
  double sigma = 1.0;     // initial slope dy/du (dimensionless), (0, 100]
  double fc_V = 50.0;     // saturation |y| -> Fc (V), (0, 1e4]
  double exponent = 1.0;  // i in eq. 2.67, [0.1, 10]
  static const FieldTable<DahlParams>& Fields();
  Status Validate() const;
};

// Coleman-Hodgdon with f(u) = a u, g(u) = b. JSON {"alpha_per_v", "a", "b"}.
struct ColemanHodgdonParams {
  double alpha_per_V = 0.02;  // rate of approach to the branch asymptotes (1/V), (0, 10]
  double a = 1.0;             // anhysteretic slope (dimensionless), (0, 100]
  double b = 0.6;             // slope at a reversal, [a/2, a] (dy/du >= 0 on every branch)
  // Branch asymptotes y = a u -+ (a - b)/alpha: saturated loop half-height (a - b)/alpha (V).
  static const FieldTable<ColemanHodgdonParams>& Fields();
  Status Validate() const;
};

// Discretised Preisach model: relays on a grid of `levels` threshold values
// t_i = -range + (i + 1/2) 2 range / levels; relay (i, j), j <= i, switches up at alpha = t_i and
// down at beta = t_j. Weights w_ij (V) from `weights_V` (levels (levels + 1)/2 values, row by row:
// i = 0..levels-1, j = 0..i) or, when that is empty, from a density Gaussian in the half-width
// h = (alpha - beta)/2 (mean coercive_mean_V, std coercive_std_V, h >= 0) times Gaussian in the
// bias m = (alpha + beta)/2 (std bias_std_V), integrated over the cells and scaled so that
// sum w = saturation_V. JSON {"levels", "range_v", "linear_gain", "saturation_v",
// "coercive_mean_v", "coercive_std_v", "bias_std_v", "weights_v"}.
// Defaults (the reference model): a broad distribution of coercive voltages (mean 100 V, std
// 80 V: some density down to h = 0, so loops open gradually, Rayleigh-like, instead of at a sharp
// threshold), c = 1 (C_h = C_p: V_h = V/2 at low field), relay charge 200 V in total, thresholds
// on a 2 V grid over +-300 V (the largest V_h reached at 400 V). The grid shows in the electrical
// path as a sawtooth of one level's charge (u pinned at a threshold while that level switches);
// 2 V keeps it well below the loop width from 20 V up.
struct PreisachParams {
  int levels = 300;                // [2, 400]
  double range_V = 300.0;          // thresholds within [-range, range] (V), (0, 1e5]
  double linear_gain = 1.0;        // c: reversible slope dy/du (dimensionless), [0, 100]
  double saturation_V = 200.0;     // sum of weights (V), (0, 1e5]
  double coercive_mean_V = 100.0;  // V, [0, range]
  double coercive_std_V = 80.0;    // V, > 0
  double bias_std_V = 80.0;        // V, > 0
  std::vector<double> weights_V;   // optional explicit weights (V, >= 0)
  int relays() const { return levels * (levels + 1) / 2; }
  static const FieldTable<PreisachParams>& Fields();         // grid, weights_v
  static const FieldTable<PreisachParams>& DensityFields();  // used when weights_v is empty
  Status Validate() const;
};

// JSON: {"law", "drive", "k_h", "max_substep_v", "max_substeps", "bouc_wen": {..}, "dahl": {..},
// "coleman_hodgdon": {..}, "preisach": {..}} (all optional). Only the selected law's block is used.
// The defaults are the project's reference ("true") scanner hysteresis: Preisach in the
// electrical path with k_h = 1. Measured on 10 Hz sines (afm hysteresis): loop width / output
// peak-to-peak 0.7 % at 20 V, 1.8 % at 50 V, 3.6 % at 100 V, 9.4 % at 400 V (absent at small
// fields, growing with amplitude, thesis 2.3.5); average slope dV_drive/dV 0.507 at 20 V rising
// to 0.613 at 400 V. That growth is the electrical path's own anhysteretic nonlinearity (the thesis's
// physical explanation of 4.8): a plant that also applies NonlinearSensitivity counts it twice
// unless that curve's k3, k5 are set to zero. Normalise by SmallSignalGain() (0.5) to get volts
// equivalent to the low-field input.
struct HysteresisParams {
  HysteresisLaw law = HysteresisLaw::kPreisach;
  HysteresisDrive drive = HysteresisDrive::kElectricalPath;
  double k_h = 1.0;            // hysteretic fraction of the material, [0, 1]
  double max_substep_V = 1.0;  // ODE laws: largest RK4 step in V (V), (0, 100]; cost ~ |dV|/this
  int max_substeps = 4000;     // ODE laws: cap per Step (bounds the cost of huge jumps), >= 1
  BoucWenParams bouc_wen;
  DahlParams dahl;
  ColemanHodgdonParams coleman_hodgdon;
  PreisachParams preisach;
  static const FieldTable<HysteresisParams>& Fields();  // k_h, max_substep_v, max_substeps
  Status Validate() const;
  static Result<HysteresisParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

class HysteresisModel {
 public:
  HysteresisModel() = default;
  static Result<HysteresisModel> Create(const HysteresisParams& p);
  // Demagnetised state at V = 0 (Preisach: relays with alpha + beta < 0 up, > 0 down).
  void Reset() noexcept;
  // Advance to electrode voltage v (V); returns V_drive (V). Rate independent.
  double Step(double v) noexcept;
  double input_V() const { return v_; }
  double vh_V() const;      // voltage across the hysteretic element (V)
  double charge_V() const;  // x = q_p / C_p (V)
  double output_V() const { return v_ - p_.k_h * vh_V(); }
  // dV_drive/dV for a vanishing excursion from the demagnetised state.
  double SmallSignalGain() const;
  const HysteresisParams& params() const { return p_; }

 private:
  bool charge_input() const { return p_.law == HysteresisLaw::kBoucWen || p_.law == HysteresisLaw::kDahl; }
  double Slope(double u, double y, double dir) const noexcept;  // f = dy/du, clamped >= 0
  void StepOde(double v) noexcept;
  void StepPreisach(double v) noexcept;
  void SetRelay(int i, int j, double s) noexcept;

  HysteresisParams p_;
  double v_ = 0, u_ = 0, y_ = 0;
  // Preisach grid (triangular, index i (i + 1)/2 + j).
  int nl_ = 0;
  std::vector<double> t_, w_, s_, cap_up_, cap_dn_;
  double relay_sum_ = 0, tiny_ = 0;
};

// ---- Prandtl-Ishlinskii form (the law the doctor fits, doctor/model.hpp) -------------------------
// Prandtl-Ishlinskii hysteresis: a weighted sum of play (backlash) operators, a Preisach-class
// rate-independent model (thesis 2.3.5). play_r(u)[k] = min(u + r, max(u - r, play_r[k-1])).
// Map: w_0 u + sum_i w_i play_{r_i}(u) (input units; w_i >= 0 dimensionless, normally
// w_0 + sum w_i = 1 so that the gain stays with the output gain a). Initial memory:
// play_i[-1] = clamp(u0 + m0, u0 - r_i, u0 + r_i) (m0 > 0: as if the input came down from above).
struct PlayHysteresis {
  std::vector<double> radii;    // r_i > 0, input units
  std::vector<double> weights;  // w_i, dimensionless
  double linear_weight = 1.0;   // w_0, dimensionless (the slope just after a reversal)
  double initial_memory = 0;    // m0, input units
  bool enabled() const { return !radii.empty(); }
  // v += (w_0 - 1) u + sum_i w_i play_i(u)  (v holds u on entry for the plain map).
  void AddTo(const double* u, size_t n, double* v) const;
  // One operator's output into out (n samples).
  static void Play(const double* u, size_t n, double r, double p0, double* out);
};

// ---- Loops and their metrics ------------------------------------------------------------------
struct LoopMetrics {
  double amplitude_V = 0;     // (Vmax - Vmin) / 2
  double centre_V = 0;        // loop centre point: (Vmax + Vmin) / 2 and
  double centre_out = 0;      //   (out(Vmax) + out(Vmin)) / 2
  double average_slope = 0;   // (out(Vmax) - out(Vmin)) / (Vmax - Vmin)
  double width = 0;           // largest gap between the branches at equal V (output units)
  double relative_width = 0;  // width / (out(Vmax) - out(Vmin))
};

// One period of a periodic loop (v monotone up from its minimum to its maximum and back, as for a
// sine); fails if the input does not cover a loop.
Result<LoopMetrics> ComputeLoopMetrics(const std::vector<double>& v, const std::vector<double>& out);

struct Loop {
  std::vector<double> v, out;  // input and V_drive over the last period (V)
};
// Reset, then drive v(t) = offset + amplitude sin(2 pi f t) sampled at sample_rate_hz for
// `periods` periods; returns the last period. Uses Step only (real-time path).
Loop RunSineLoop(HysteresisModel& m, double amplitude_V, double freq_hz, double sample_rate_hz, int periods = 2, double offset_V = 0.0);

// ---- The thesis's fit experiment (4.8, Figs. 4-23, 4-24) ---------------------------------------
struct HysteresisFitOptions {
  double fit_amplitude_V = 100.0;     // loop used for the fit (thesis: 100 V)
  double predict_amplitude_V = 50.0;  // loop predicted with the fitted parameters (thesis: 50 V)
  int samples_per_period = 400;       // of the 10 Hz sine (rate does not matter), [40, 1e5]
  Status Validate() const;
};

struct HysteresisFitCandidate {
  std::string name;          // e.g. "bouc_wen/input_derivative"
  HysteresisParams params;   // fitted law parameters
  double output_gain = 1.0;  // d: model output = d * V_drive (fitted)
  // RMS error over one period / peak-to-peak of the true loop.
  double error_fit = 0, error_predict = 0;
  LoopMetrics fit_metrics, predict_metrics;  // of the model's loops
  Loop fit_loop, predict_loop;
  std::string summary;  // optimiser report
};

struct HysteresisFitExperiment {
  Loop true_fit_loop, true_predict_loop;
  LoopMetrics true_fit_metrics, true_predict_metrics;
  std::vector<HysteresisFitCandidate> candidates;
};

// Generates the loops of `truth` at both amplitudes, then fits by bounded least squares (LM):
//   - Bouc-Wen driven by the input derivative (parameters d, A, saturation, gamma/beta, n),
//   - Coleman-Hodgdon driven by the input derivative (alpha, a, b),
//   - Bouc-Wen in the electrical path (d, A, saturation, gamma/beta, n, k_h),
//   - Preisach in the electrical path on its own grid (100 levels over +-fit amplitude) with a
//     fitted density (d, c, saturation, coercive mean and std, bias std),
// each to the fit-amplitude loop (V -> V_drive only: no charge measurement, as in the thesis),
// and predicts the other loop with the fitted parameters.
Result<HysteresisFitExperiment> RunHysteresisFitExperiment(const HysteresisParams& truth, const HysteresisFitOptions& o = {});

}  // namespace afm::physics
