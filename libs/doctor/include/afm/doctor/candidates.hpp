// Candidate effects of the model doctor (model-doctor issue, step 3). Each candidate names one
// piece of physics the nominal linear model may leave out, fits its physically bounded
// parameters on the fitting part of a recording (on top of a base model that may already hold
// other effects) and writes itself into a ModelSpec (model.hpp), which is then scored on the
// held-out part by free-run simulation from the recorded input alone.
//
// Fitting is separable: the output gain a, offset o and drift coefficients are linear and solved
// by least squares for every trial; linear-in-parameter effects (hysteresis weights, sensitivity
// coefficients, creep fractions, extra-mode residues) are solved by (non-negative) least squares
// on simulated regressors; the remaining nonlinear parameters (creep poles, mode frequency and
// damping, zero positions, delay or lag) are searched on grids and polished by bounded
// Levenberg-Marquardt (afm/signal/optimize.hpp) with the exact ZOH chain.
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/doctor/model.hpp"
#include "afm/recording/recording.hpp"

namespace afm::doctor {

// The data split and facts about the recording every candidate needs.
struct FitContext {
  const std::vector<double>* u = nullptr;  // recorded input (full length)
  const std::vector<double>* y = nullptr;  // recorded output
  double dt = 0;                           // s
  double duration_s = 0;                   // n dt
  size_t n = 0;
  size_t fit0 = 0, fit1 = 0;  // fitting samples [fit0, fit1)
  size_t val0 = 0, val1 = 0;  // held-out samples [val0, val1)
  double u_min = 0, u_max = 0, u_absmax = 1;
  signal::ModalTf nominal;                // as read
  double lowest_pole_hz = 0;              // lowest complex pole pair of the nominal (0 if none)
  double tau_noise = 1;                   // integrated autocorrelation time of the residual noise (samples)
  std::vector<double> residual_peaks_hz;  // frequencies where the nominal residual is coherent
                                          // with the input (strongest first), for the mode search
  int play_operators = 8;
  // The recording's "in_contact" column (0/1 per sample) when it has one, else empty: sensor-site
  // effects (physics/effect.hpp, e.g. the bending seen out of contact) need it.
  std::vector<double> in_contact;
  // The verdict of DetectNonlinearity (nonlinearity.hpp) on the recording; true when it was not
  // run. Candidates of nonlinearities inside the dynamics are applicable only when it is true.
  bool nonlinear = true;
  // Lateral channels of the recording (name, full-length column): "x_m" and "y_m" (or "vx_V" and
  // "vy_V") when present, for the lateral coupling into Z.
  std::vector<std::pair<std::string, std::vector<double>>> lateral;
  const std::vector<double>& U() const { return *u; }
  const std::vector<double>& Y() const { return *y; }
  size_t n_fit() const { return fit1 - fit0; }
  size_t n_val() const { return val1 - val0; }
  double n_eff_fit() const { return std::max(8.0, n_fit() / tau_noise); }
  double n_eff_val() const { return std::max(8.0, n_val() / tau_noise); }
};

// y_hat = a s + o + sum_j d_j (t/T)^j (+ sum_k c_k r_k for extra regressors during searches).
struct LinearPart {
  std::vector<double> coef;  // a, o, d_1 .. d_order, [extra]
  double sse_fit = 0;        // residual sum of squares on the fitting samples
  bool ok = false;
  double a() const { return coef.empty() ? 0.0 : coef[0]; }
  double o() const { return coef.size() > 1 ? coef[1] : 0.0; }
  // The model's output at sample i (model.hpp): a s[i] + o + sum_j d_j (t_i / T)^j
  // + sum_k c_k extra_k[i], t_i = i dt, T = c.duration_s.
  double At(const FitContext& c, const double* s, size_t i, int drift_order, const std::vector<const double*>& extra) const;
};

// Least squares on the fitting samples with regressors [s, 1, (t/T)^1..^drift_order, extra...];
// `nonneg` lists indices (into extra) constrained to have the sign of `sign` (Lawson-Hanson).
LinearPart SolveLinear(const FitContext& c, const double* s, int drift_order, const std::vector<const double*>& extra = {},
                       const std::vector<int>& nonneg_extra = {}, double sign = 1.0);

// A sensor-site effect's output in the doctor's sample convention (y[k] at t_k, driven by the
// input up to k-1, as the LTI chain, signal::LtiBatch): e[k] = Step({u[k-1], contact[k]}) for
// k >= 1 (Effect::Step returns the output at the end of its sample), e[0] the settled output at
// u[0]. contact: the in_contact column (empty: out of contact throughout).
void SimulateSensorEffect(physics::Effect& e, const FitContext& c, std::vector<double>& out);

// Outputs of spec's sensor-site effects (physics/effect.hpp) for the recorded input and contact
// column, one per effect (output units); the linear part fits one coefficient to each.
Status SensorRegressors(const FitContext& c, const ModelSpec& spec, std::vector<std::vector<double>>& out);

// The extra regressors of spec's linear part (output units, full length): its sensor-site effects
// (SensorRegressors), then the chain's response to each lateral basis signal (ModelSpec).
Status ExtraRegressors(const FitContext& c, const ModelSpec& spec, std::vector<std::vector<double>>& out);

// A fully simulated and scored model.
struct Evaluation {
  ModelSpec spec;
  LinearPart lin;
  std::vector<double> yhat;  // full length
  double mse_fit = 0, mse_val = 0;
  double fit_fit_percent = 0, fit_val_percent = 0;
  int params = 0;  // a, o, drift, and every effect parameter
  bool ok = false;
  std::string error;
  // Residual y - yhat on the held-out samples.
  std::vector<double> ValResidual(const FitContext& c) const;
};
Evaluation Evaluate(const FitContext& c, const ModelSpec& spec, int effect_params);

class Candidate {
 public:
  virtual ~Candidate() = default;
  virtual std::string effect() const = 0;  // report name (issue list)
  virtual std::unique_ptr<Candidate> Clone() const = 0;
  // False when the effect cannot apply (e.g. no zero pair to move); `why` says so.
  virtual bool Applicable(const FitContext& c, std::string* why) const { return true; }
  // Fit on top of `base` (base_s = SimulateChain(base)), fitting samples only. Sets the
  // parameters used by Apply. A failure means "no usable fit" (the candidate is skipped).
  virtual Status Fit(const FitContext& c, const ModelSpec& base, const std::vector<double>& base_s) = 0;
  virtual void Apply(ModelSpec& spec) const = 0;
  virtual int params() const = 0;  // number of fitted parameters of the effect
  // Parameters in physical units, for the report (ev: the final evaluation holding the effect).
  virtual Json Parameters(const FitContext& c, const Evaluation& ev) const = 0;
  // What was left out, in words (where it shows is added by the caller).
  virtual std::string Explain(const FitContext& c, const Evaluation& ev) const = 0;
  const std::string& variant() const { return variant_; }

  // Nonlinear parameter vector polished by Levenberg-Marquardt with the exact chain (may be
  // empty when the effect's parameters are solved exactly by linear least squares).
  virtual Eigen::VectorXd Theta() const { return {}; }
  virtual void SetTheta(const Eigen::VectorXd& th) {}
  virtual void Bounds(Eigen::VectorXd& lo, Eigen::VectorXd& hi) const {}

  // ---- Joint refit of a combination (JointRefit below) ----
  // kInputMap: an input-side map v = u + sum_k c_k phi_k(u) whose weights are linear (hysteresis,
  // sensitivity); kLtiFactor: an LTI factor of the chain with its parameters in Theta (creep,
  // lag); kOutput: a term of the output's linear part only (drift); kNone: none of these (the
  // combination is then refitted by alternation alone).
  enum class JointRole { kNone, kInputMap, kLtiFactor, kOutput };
  virtual JointRole joint_role() const { return JointRole::kNone; }
  // kInputMap: the basis phi_k(u) (full length, input units) for the current structure (radii and
  // initial memory, or polynomial terms); nonneg: the weights must have the sign of the gain;
  // part_of_gain: the weights are shares of the total gain (w_0 + sum w_i = 1, as the play
  // operators'), so that gain = coefficient of u + sum of these coefficients.
  virtual void InputBasis(const FitContext& c, std::vector<std::vector<double>>& phi, bool* nonneg, bool* part_of_gain) const {}
  // kInputMap: set the weights from the least-squares coefficients of the chain outputs of the
  // basis (coef, one per basis function, output units) and the total gain (output units / chain).
  virtual void SetInputWeights(const std::vector<double>& coef, double gain) {}
  // kLtiFactor: out = F(x) for the current Theta (the factor applied to a chain output, a
  // surrogate of placing it inside the chain: exact for LTI factors in continuous time).
  virtual void FilterFactor(const FitContext& c, const double* x, double* out) const {}
  // kLtiFactor: further start points for Theta (besides the current one): the single-effect fit
  // of a factor may have absorbed its partner's signature.
  virtual std::vector<Eigen::VectorXd> JointStarts() const { return {}; }
  // Variants of this fitted effect with one structural parameter fewer (e.g. a creep time
  // constant dropped), as starts for a joint refit: the structure chosen by the single-effect fit
  // may serve to absorb a partner's signature.
  virtual std::vector<std::unique_ptr<Candidate>> Simpler() const { return {}; }

 protected:
  std::string variant_;
};

// All candidates, in a fixed order: creep, hysteresis, sensitivity_nonlinearity, drift,
// unmodeled_mode, actuator_lag, contact_stiffness, restoring_hysteresis (Bouc-Wen in the lowest
// mode), cubic_stiffness (Duffing in the lowest mode), lateral_coupling (X/Y into Z), then one
// per registered sensor-site effect
// with a fitting form (physics/effect.hpp; applicable when the recording has an in_contact
// column with samples out of contact).
std::vector<std::unique_ptr<Candidate>> MakeCandidates();
// The effects of MakeCandidates() in its order, without building them (options.cpp).
std::vector<std::string> CandidateNames();
// A registered effect that gets a candidate: sensor site, with a linear fitting form, a start.
bool IsSensorCandidate(const physics::EffectKind& k);

// Polish the given candidates' nonlinear parameters jointly (LM, exact chain), on top of base.
void Polish(const FitContext& c, const ModelSpec& base, std::vector<Candidate*> cands, int max_iterations);

// Joint refit of a combination of effects whose members all have a joint role (JointRole) and
// include at least one input-side map: min over the LTI factors' Theta (bounded
// Levenberg-Marquardt from the current point and the members' JointStarts) of the fitting-part
// SSE with every linear weight (gain, offset, drift, input-map weights) re-solved by (non-negative)
// least squares at each trial (variable projection). The chain outputs of the input-map bases
// are simulated once; the factors act on them as filters. On return the members hold the best
// parameters found; returns false (members unchanged) when the combination does not qualify or
// no trial was usable. sse_fit (optional): the surrogate's fitting-part SSE at the optimum.
bool JointRefit(const FitContext& c, const ModelSpec& base, std::vector<Candidate*> cands, double* sse_fit = nullptr);

// Loop width of a PI hysteresis map: the largest vertical opening between the descending and
// ascending branches on a full cycle between u_lo and u_hi, relative to the branch range.
// gap_input_units (optional): that opening in the map's units (input units; times the gain
// gives output units).
double LoopWidthFraction(const PlayHysteresis& h, const PolySensitivity& s, double u_lo, double u_hi, double* gap_input_units = nullptr);

}  // namespace afm::doctor
