// The model doctor (model-doctor issue): given a recording and its nominal linear modal model,
// locate where the simulation and the recording differ, name the physics the model leaves out,
// fit it, and show the fit improve on held-out data.
//
// Procedure (issue "What it must do"):
//  1. Simulate the nominal model in free run from the recorded input; re-estimate only its gain
//     and offset (calibration is not missing physics).
//  2. Locate the residual in time (windows, after steps, at turning points), in frequency
//     (residual spectrum, coherence with the input) and against input amplitude/direction/time.
//  3. Fit every candidate effect (candidates.hpp) on the fitting part, score it on the held-out
//     part (a contiguous block, the last `held_out_fraction` of the record by default) by free-run
//     simulation from the recorded input alone; rank by an information criterion on the held-out
//     error; add a second (third) effect greedily on top of the best one.
//
// No-mismatch criterion (README "Model doctor"): a model M is preferred to a base B only if on
// the held-out samples (a) its mean-square error is lower by at least `min_mse_reduction`,
// (b) the reduction is significant: the projection statistic z of signal::CompareHeldOut (does
// the change of the prediction explain part of B's error, or only noise?) is >= `min_z` (or
// >= min_z / 2 when the reduction is 20 % or more: the statistic is conservative while M's
// residual still holds a second effect), and
// (c) BIC' = N_eff ln(MSE_val) + k ln(N_eff) is lower (k: all fitted parameters, N_eff: held-out
// samples over the noise's integrated autocorrelation time). mismatch = false and an empty list
// when no candidate passes against the nominal with re-estimated gain and offset; the report
// also gives the residual's whiteness (Ljung-Box) and input-correlation (Box-Jenkins) tests.
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/doctor/nonlinearity.hpp"
#include "afm/physics/effect.hpp"
#include "afm/recording/recording.hpp"
#include "afm/signal/spectra.hpp"

namespace afm::doctor {

struct Options {
  double held_out_fraction = 0.3;       // contiguous held-out part, [0.25, 0.5] of the record
  std::string held_out = "end";         // "end" | "start": which end of the record is held out
  std::vector<std::string> candidates;  // effects to try (empty = all, see CandidateNames())
  double min_mse_reduction = 0.02;      // (a) above, [0, 0.5]
  double min_z = 5.0;                   // (b) above, [1, 100]
  int max_effects = 2;                  // effects combined in the best model, [1, 3]
  int play_operators = 8;               // hysteresis operators, [2, 24]
  bool keep_signals = true;             // keep time series in the report (for plots)
  // The numeric fields' table (ranges above): drives Validate, FromJson and their messages.
  static const physics::FieldTable<Options>& Fields();
  Status Validate() const;
  // {"held_out_fraction", "held_out", "candidates", "min_mse_reduction", "min_z",
  //  "max_effects", "play_operators"}; unknown fields are refused.
  static Result<Options> FromJson(const Json& j, const std::string& path);
};

struct EffectFinding {
  std::string effect;             // creep | hysteresis | sensitivity_nonlinearity | drift | ...
  std::string variant;            // model form used
  std::string explanation;        // what was left out and where it shows
  Json parameters;                // physical units (names say the unit)
  double fit_percent = 0;         // held-out fit of the model up to and including this effect
  double improvement_points = 0;  // over the model without it (nominal for the first)
  double mse_reduction = 0;       // held-out MSE reduction against that model
  double z = 0;                   // projection statistic of that reduction (doctor.hpp (b))
  bool selected = false;          // part of the best model (else: an alternative explanation)
};

struct CandidateScore {
  std::string effect, variant, status;  // status: "accepted" | "rejected: why" | "not applicable: why"
  double fit_percent = 0;               // held-out
  double fit_part_percent = 0;          // on the fitting part
  double mse_reduction = 0, z = 0, criterion = 0;
  int params = 0;
  double seconds = 0;
};

struct ResidualChecks {
  signal::WhitenessTest whiteness;
  signal::InputCorrelationTest input_correlation;
  double rms = 0;
};

struct Location {
  std::vector<std::pair<double, double>> time_windows_s;
  double band_lo_hz = 0, band_hi_hz = 0;
  bool band_coherent = false;  // band from coherence with the input (else from residual power)
  std::string depends_on, summary;
  double after_steps_fraction = -1;                               // residual energy share within the settling window after steps
  double at_turning_points_fraction = -1;                         // share near input turning points
  double sample_share_after_steps = 0, sample_share_turning = 0;  // share of samples in those windows
  // "No linear model explains this" (nonlinearity.hpp), tested before any candidate is fitted.
  NonlinearityTest nonlinearity;
};

struct Report {
  bool mismatch = false;
  double fit_nominal_percent = 0;           // held-out, gain and offset re-estimated
  double fit_nominal_as_given_percent = 0;  // held-out, nominal gain and offset as written
  double fit_best_percent = 0;              // held-out, best model
  // Procedure 1b: one pole pair of the nominal refitted (<= 5 % in frequency, x0.5..2 in
  // damping) when that passes the criterion against the gain/offset re-estimate; the effects are
  // then judged against the refitted nominal. nominal_refit: what was tried (null if nothing).
  bool nominal_refitted = false;
  double fit_nominal_refit_percent = 0;  // held-out, when nominal_refitted
  Json nominal_refit;
  std::string validation;
  size_t fit_begin = 0, fit_end = 0, val_begin = 0, val_end = 0;
  double sample_rate_hz = 0;
  double gain_nominal = 0, gain_estimated = 0, offset_nominal = 0, offset_estimated = 0;
  Location located;
  std::vector<EffectFinding> missing_physics;
  std::vector<CandidateScore> candidates;
  std::vector<CandidateScore> combinations;  // effect = "a+b", tried on top of the best single
  ResidualChecks nominal_checks, best_checks;
  std::string criterion;
  std::string summary;
  double seconds = 0;
  double tau_noise_samples = 1;
  std::vector<std::string> warnings;
  Json best_model;  // the fitted model (nominal + effects) as JSON
  // Signals (full length) and spectra for plots (when Options::keep_signals).
  std::vector<double> u, y, y_nominal, y_best;
  std::vector<double> psd_f_hz, psd_nominal, psd_best, coherence_nominal, coherence_best;

  Json ToJson() const;
};

// The library call (the CLI and the tuner service wrap it).
Result<Report> Diagnose(const recording::Recording& rec, const Options& opt = {});

// SVG plots (and a CSV of the signals) into dir: overview.svg (recorded vs nominal vs fixed),
// residual.svg (before/after), spectrum.svg (residual spectra, coherence), residual_vs_input.svg.
Status WritePlots(const Report& r, const std::string& dir);

}  // namespace afm::doctor
