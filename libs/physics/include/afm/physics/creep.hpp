// Piezoelectric scanner creep (thesis 2.3.6 and 4.9; THESIS_NOTES section 5).
//
// After a fast response (ms) the scanner creeps slowly for tens to hundreds of seconds, more than
// 20 % of the total. Two models:
//
// (a) LTI, relative degree zero (thesis eq. 2.74-2.75, the preferred one):
//       G_creep(s) = prod_i (s / wz_i + 1) / (s / wp_i + 1),   wz_i = 2 pi zero_hz_i,
//                                                             wp_i = 2 pi pole_hz_i.
//     DC gain 1: the input is the final (settled) displacement, in any unit, and the output is
//     in the same unit. Fast (high-frequency) gain = prod_i wp_i / wz_i; for the thesis's 3rd-order
//     fit (poles 3.98 mHz, 79.57 mHz, 1.59 Hz; zeros 4.48 mHz, 84.79 mHz, 1.71 Hz) it is 0.7752,
//     i.e. 22.5 % of the final value arrives as creep. Unit step response
//       g(t) = 1 - sum_i c_i exp(-wp_i t),  c_i = prod_j (1 - wp_i/wz_j) / prod_{j!=i} (1 - wp_i/wp_j).
//     The fast scanner dynamics G_fast (resonances, ms) are not part of this block; the plant puts
//     them in series (G = G_fast G_creep).
//
// (b) Logarithmic (thesis eq. 2.73): z(t) = z0 [1 + gamma log10(t / t0)] for a step at t = 0,
//     z0 = fast_gain * input the fast displacement, gamma = 0.12 per decade, t0 = 0.18 s (thesis
//     4.9 fit). It is explicit in time, so a sequence of steps needs a rule:
//     - kTimeExplicit (the thesis's interpretation, 4.9, Fig. 4-30): the strain rate is an explicit
//       function of time since the origin (the first non-zero input) and of the present input,
//         dz/dt = fast_gain u(t) gamma / (ln(10) t)   for t > t0,   plus the fast part fast_gain u,
//       so after a second step at t1 the model follows "the portion of the [total-amplitude] curve
//       after t1": creep that started at the origin and has slowed down, whatever the strain state.
//       This is the model the thesis rejects.
//     - kSuperposition (Boltzmann superposition of per-step log responses, each from its own step
//       time): z(t) = fast_gain sum_k du_k [1 + gamma log10(max(t - t_k, t0) / t0)]. This is
//       itself a linear time-invariant (hereditary) operator, so it behaves like the LTI model
//       under multiple steps; it is provided for comparison, not as the thesis's log model.
//     A "restart at the last step" rule is not provided: it makes the displacement jump at every
//     step by the creep accumulated so far, which no experiment shows.
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/effect.hpp"
#include "afm/signal/lti.hpp"
#include "afm/signal/optimize.hpp"

namespace afm::physics {

// LTI creep model, the one creep parameter set of the project (plants, identification, the
// doctor). JSON: {"pole_hz": [..], "zero_hz": [..]}; the plants' profile sections spell them
// "poles_hz" / "zeros_hz", which are accepted as aliases. Fields (Fields(), effect.hpp):
// pole_hz, zero_hz in [1e-12, 1e6] Hz, 0..12 entries, as many zeros as poles, distinct poles;
// no poles = no creep (the identity; the plants' default, None()). Default: the thesis's 3rd-order
// fit.
struct LtiCreepParams {
  std::vector<double> pole_hz{3.98e-3, 79.57e-3, 1.59};  // Hz, > 0, distinct, 0..12 of them
  std::vector<double> zero_hz{4.48e-3, 84.79e-3, 1.71};  // Hz, > 0, as many as poles

  static LtiCreepParams None() { return LtiCreepParams{{}, {}}; }
  static const FieldTable<LtiCreepParams>& Fields();
  bool enabled() const { return !pole_hz.empty(); }
  int order() const { return static_cast<int>(pole_hz.size()); }
  // prod(pole/zero): the instantaneous fraction of the final value (0.7752 for the defaults).
  double FastGain() const;
  // Unit step response g(t) (t in s, 0 for t < 0), closed form above. Needs Validate() ok.
  double StepResponse(double t_s) const;
  // Residues c_i of the step response above, in the order of pole_hz.
  std::vector<double> StepResidues() const;
  // The block as a modal transfer function (gain 1, real poles/zeros) for discretisation.
  signal::ModalTf ToModalTf() const;
  Status Validate() const;
  // Absent fields keep base's values (the plants pass None(): a section without poles is no creep).
  static Result<LtiCreepParams> FromJson(const Json& j, const std::string& path, const LtiCreepParams& base);
  static Result<LtiCreepParams> FromJson(const Json& j, const std::string& path) { return FromJson(j, path, LtiCreepParams()); }
  Json ToJson() const;
};

// A plant profile's optional "creep" section, read with r into *creep (its absent fields from
// None(): no poles, no creep); errors go to r. Every plant reads its creep section here.
void ReadCreepSection(JsonReader& r, LtiCreepParams* creep);

// Real-time LTI creep: exact ZOH discretisation (afm::signal::ZohDiscretize) run by an LtiStepper.
class LtiCreep {
 public:
  LtiCreep() = default;
  // Validates and discretises with sample period dt_s (s, > 0); allocates.
  static Result<LtiCreep> Create(const LtiCreepParams& p, double dt_s);
  void Reset();                   // zero state (no past input)
  void SetSteadyState(double u);  // settled at constant input u
  // Output for input u held over this sample (units of u), then advance one sample.
  // No allocation, no exceptions.
  double Step(double u) noexcept { return stepper_.Step(u); }
  // The plants' convention (plant.hpp): advance with u held, return the output at the END of the
  // sample. No allocation, no exceptions.
  double Advance(double u) noexcept { return stepper_.Advance(u); }
  double dt_s() const { return dt_; }
  const LtiCreepParams& params() const { return p_; }

 private:
  LtiCreepParams p_;
  double dt_ = 0;
  signal::LtiStepper stepper_;
};

enum class LogCreepRule { kTimeExplicit, kSuperposition };

// Logarithmic creep. JSON: {"gamma", "t0_s", "fast_gain", "rule": "time_explicit"|"superposition"}.
struct LogCreepParams {
  double gamma = 0.12;     // creep per decade of time, relative to z0; [0, 10]
  double t0_s = 0.18;      // s, creep starts after t0; (0, 1e4]
  double fast_gain = 1.0;  // z0 per unit input (dimensionless); (0, 100]
  LogCreepRule rule = LogCreepRule::kTimeExplicit;
  Status Validate() const;
  static Result<LogCreepParams> FromJson(const Json& j, const std::string& path);
  Json ToJson() const;
};

// Real-time logarithmic creep with the time-explicit rule (the superposition rule needs the whole
// input history; use LogCreepResponse offline). Exact for a sample-and-hold input: the creep
// integral over a sample is fast_gain u gamma/ln(10) ln(max(t+dt, t0)/max(t, t0)).
class LogCreep {
 public:
  LogCreep() = default;
  static Result<LogCreep> Create(const LogCreepParams& p, double dt_s);
  void Reset();  // clears the creep integral; the time origin becomes the next non-zero input
  // Output for input u held over this sample, then advance. No allocation, no exceptions.
  double Step(double u) noexcept;
  const LogCreepParams& params() const { return p_; }

 private:
  LogCreepParams p_;
  double dt_ = 0;
  bool started_ = false;
  double t_ = 0;      // s since the origin, at the start of the current sample
  double creep_ = 0;  // accumulated creep (units of the input)
};

// Offline logarithmic creep response to the sampled input u (held over each sample of period
// dt_s) under either rule; the time origin is the first non-zero sample. Output in units of u.
std::vector<double> LogCreepResponse(const LogCreepParams& p, const std::vector<double>& u, double dt_s);

// ---- Fitting an LTI creep model to a step response (used by the creep compensator) ----------
struct CreepFitOptions {
  double t_step_s = 0.0;     // time of the step in the t axis; earlier samples are ignored
  double min_pole_hz = 0.0;  // search range of the poles; 0 = automatic: 0.05 / (record span)
  double max_pole_hz = 0.0;  //   and 0.25 / (smallest sample spacing)
  int starts = 6;            // multi-start: initial pole spreads tried (best kept), >= 1
  // The record follows an earlier input history (an instrument's approach moved Vz before the
  // step): that history's creep keeps relaxing through the record as sum_i a_i exp(-wp_i (t -
  // t_first)), with the creep's own poles (any input history ends in the same modes) and free
  // amplitudes a_i. true: the samples before the step are fitted too, with a constant and these
  // tails, jointly with the step; false: the baseline is the pre-step samples' mean (at rest).
  bool prior_tail = false;
  // Least-squares weights, one per sample (empty: all 1): sqrt(n) for a sample that is the mean of
  // n recorded ones, so that a binned record fits as the whole one would.
  std::vector<double> weights;
  signal::LeastSquaresOptions lm;  // for the variable-projection search over log pole frequencies
  Status Validate() const;
};

struct CreepLtiFit {
  LtiCreepParams model;      // fitted poles and zeros (Hz), sorted by pole frequency
  double final_value = 0;    // z(infinity) - z(before step): the step amplitude (units of z)
  double initial_value = 0;  // z just before the step (baseline, units of z)
  double rms_residual = 0;   // RMS of the fit residual (units of z)
  // prior_tail: the tails' amplitudes a_i (units of z, in the order of model.pole_hz) at t_first_s;
  // initial_value is then the level the record would settle to without the step.
  std::vector<double> tail;
  double t_first_s = 0;
  signal::OptimizerSummary summary;
  // The fitted curve at t (s, the fit's axis): initial + K g(t - t_step) + the tails.
  double Evaluate(double t_s, double t_step_s) const;
};

// Fit z(t) = z_before + K [1 - sum_i c_i exp(-2 pi p_i (t - t_step))] with `order` real poles to
// the step response (t in s, z any unit; equal lengths, >= 3 order + 2 samples after the step;
// with prior_tail also + sum_i a_i exp(-2 pi p_i (t - t_first)) over the whole record),
// by variable projection: LM over the log pole frequencies, linear least squares for the
// amplitudes; zeros from the numerator of G(s) = K - sum_i K c_i s / (s + wp_i). Fails (naming
// the reason) if the fitted zeros are not real and positive (the data does not support a
// relative-degree-zero creep model of that order: try a lower order).
Result<CreepLtiFit> FitCreepLti(const std::vector<double>& t_s, const std::vector<double>& z, int order,
                                const CreepFitOptions& options = {});

// ---- Replay of the thesis's creep experiments (4.9, Figs. 4-26 to 4-30) ------------------------
struct CreepReplayOptions {
  double duration_s = 180.0;         // record length (thesis: data limited to 3 min)
  double dt_s = 1e-3;                // sample period for steps and the double step
  double ramp_dt_s = 1e-5;           // sample period for the ramp-rate experiment
  double ramp_duration_s = 20.0;     // record length of the ramp-rate experiment
  double ramp_amplitude_nm = 260.0;  // saturated amplitude of the 200 us / 10 ms ramps
  double ramp_fast_s = 200e-6, ramp_slow_s = 10e-3;
  // Linearity (Fig. 4-26): 260 nm vs 104 nm x 2.5, both ramped at the same rate, 1 V/s in the
  // thesis; 1 V/s x 131 nm/V (the thesis-rig control-volt sensitivity) = 131 nm/s.
  double linearity_large_nm = 260.0, linearity_small_nm = 104.0;
  double linearity_rate_nm_per_s = 131.0;
  // Double step (Fig. 4-30): 170 nm at t = 0, another 170 nm at t = 19 s, vs 340 nm at once.
  double double_step_nm = 170.0;
  double second_step_s = 19.0;
  // Fit the log model's fast_gain to the LTI step response (least squares on [t0, duration]),
  // so both models describe the same single-step data as in the thesis (Figs. 4-28, 4-29).
  bool fit_log_fast_gain = true;
  Status Validate() const;
};

struct CreepCurve {
  std::string label;
  std::vector<double> t_s, z_nm;
};

struct CreepReplay {
  double fast_over_final = 0;          // LTI: z(0+)/z(inf)
  double lti_creep_fraction_180s = 0;  // LTI: (z(T) - z(0+))/z(T), T = duration
  double log_fast_gain = 0;            // log model z0 per unit input used
  double log_vs_lti_step_rms = 0;      // RMS difference of the step responses on [t0, T], relative
  // Linearity: max |z260 - 2.5 z104| / 260 nm over t >= (end of the longer ramp) + 1 s.
  double linearity_max_rel_diff = 0;
  // Ramp rate: max |z_200us - z_10ms| / amplitude over t >= slow ramp end + 0.1 s, and the same at
  // the end of the record.
  double ramp_max_rel_diff_after = 0, ramp_rel_diff_end = 0;
  // Double step, creep after the second step: z(T) - z(t1 + dt) for each model (nm), and the
  // largest difference between the log (time-explicit) and LTI double-step curves after t1.
  double double_creep_after_lti_nm = 0, double_creep_after_log_nm = 0, double_creep_after_superposition_nm = 0;
  double double_max_discrepancy_log_nm = 0;
  double double_creep_at_t1_nm = 0;  // creep of the first 170 nm step at t1 (thesis: 24 nm)
  // The thesis's graphical LTI prediction (portion of the 340 nm curve from where its creep equals
  // the creep state at t1) vs the LTI double step: largest difference after t1 (nm).
  double state_matched_max_diff_nm = 0;
  std::vector<CreepCurve> step, linearity, ramps, double_step;
  // Creep after the second step (Fig. 4-30): t - t1 (s) and z - z(t1) (nm), log-spaced samples.
  std::vector<CreepCurve> double_step_after;
};

Result<CreepReplay> ReplayThesisCreepExperiments(const LtiCreepParams& lti, const LogCreepParams& log,
                                                 const CreepReplayOptions& options = {});

}  // namespace afm::physics
