// Thesis 6.5 step 3 as the instrument's experiment (TUNE_FRF with "open_loop": true, `afm tune frf
// --open-loop`): the plant's frequency response Gp(jw) Vz -> PSD measured in open loop at the
// set-point, after the approach of step 2 - not through a feedback loop, whose controller would
// shape what the perturbation reaches. Inputs are measured signals only.
//
// The experiment: the job engages at its set-point (open-loop approach, hand-over), then an I
// controller of gain 0 holds Vz where the engage left it (u = u_hold + r: open loop; the job's
// creep compensation and feedforward are not armed) while the perturbation r is added.
//
// Sizing from steps 1-2 (the approach): the set-point's margin to the pull-off, m = y_s - y_po (V,
// deflection above the free baseline; y_po < 0 with adhesion, else 0); the perturbation's RMS
// amplitude a = deflection_fraction m / (4 |DC gain|), so that the deflection's 4-sigma swing at low
// frequency stays within deflection_fraction of the margin (the default band_noise up to 10 kHz; a
// request's amplitude_V is used as given). Contact lost: the recorded deflection reached 0.9 x
// the measured pull-off ("contact lost during the experiment"; the probe is retracted).
//
// Averages added until they pass: round k (0, 1, ...) records for first_duration_s 2^k, its FRF
// estimated with Welch segments of a fixed length, the smallest power of two of at least
// fs / resolution_hz samples (16384 at 60 kHz and 4 Hz: the first zero of a stiff contact is a
// notch 2 zeta f_z wide, 17 Hz at zeta 0.02 and 430 Hz), so that each round has twice the
// averages of the one before (a record shorter than one segment: one segment of its length); it
// passes when, over the bins below 2 kHz, the median coherence of r and PSD is at least
// min_coherence and the median normalised random error of |G| (Bendat & Piersol 9.73:
// eps = sqrt(1 - g^2) / (|g| sqrt(2 n_d)), g^2 the coherence, n_d the segments) is at most
// max_random_error. After max_rounds without passing: "SNR too low" with the numbers. Then the
// first resonance and zero (tune::FindFirstModes on the FRF extended by the approach's DC gain at
// 1 Hz, as the gain procedure), else "resonance not found".
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"
#include "afm/tune/force_curve.hpp"
#include "afm/tune/gain.hpp"

namespace afm::scan {

struct OpenLoopFrfOptions {
  double deflection_fraction = 0.5;  // (0, 1]
  double min_coherence = 0.8;        // [0, 1]
  double max_random_error = 0.05;    // (0, 1]
  int max_rounds = 4;                // [1, 8]
  double first_duration_s = 3.0;     // [0.05, 600] s, a request's injection.duration_s replaces it
  double resolution_hz = 4.0;        // [0.01, 1000] Hz: the FRF's bin spacing at most this
  bool IsValid(std::string* why) const;
  // {"deflection_fraction", "min_coherence", "max_random_error", "max_rounds", "first_duration_s", "resolution_hz"}
  static Result<OpenLoopFrfOptions> FromJson(const Json& j, const std::string& path);
};

struct OpenLoopRound {
  double duration_s = 0;
  int segments = 0;
  double coherence_median = 0, random_error_median = 0;
  double lowest_deflection_V = 0;  // the recorded deflection's minimum, above the free baseline
  bool passed = false;
};

struct OpenLoopFrfResult {
  tune::ForceCurveAnalysis approach;
  double setpoint_defl_V = 0, margin_V = 0;
  double k_zp_m_per_V = 0;  // the Z calibration as the plant reports it (the passing round's sequence)
  Json injection;           // the last round's injection document (sized)
  std::vector<OpenLoopRound> rounds;
  MeasuredFrf frf;  // the passing round's
  tune::FrfModes modes;
  double instrument_s = 0;  // the approach's and every round's samples / sample rate
  Json ToJson() const;      // afm-open-loop-frf/1 (the FRF's columns under "frf")
};

// The experiment's job: the job's document with controller {"name": "i", "params": {"ki": 0}} and
// options.creep_compensation / options.feedforward removed.
Json OpenLoopExperimentJob(const Json& job_doc);

// Round `round`'s injection document: the request's, its amplitude_V sized as above when not given,
// kind band_noise and f_max_hz 10 kHz unless given, duration_s the request's or first_duration_s,
// times 2^round. Refused (FailedPrecondition) when the margin is not positive.
Result<Json> OpenLoopInjection(const tune::ForceCurveAnalysis& approach, double setpoint_defl_V, const Json& injection, int round,
                               const OpenLoopFrfOptions& o);

// One round's record judged (contact lost: refused; the FRF of the record into *frf).
Result<OpenLoopRound> JudgeOpenLoopRound(const tune::ForceCurveAnalysis& approach, const ExperimentRecord& rec, const InjectionSpec& spec,
                                         const OpenLoopFrfOptions& o, MeasuredFrf* frf);

// The procedure after the approach: rounds run by run_round(experiment job document, injection
// document, round) - afm-plant through afm-tuner, or this process - until one passes.
using OpenLoopRoundRunner = std::function<Result<ExperimentRecord>(const Json& job, const Json& injection, int round)>;
Result<OpenLoopFrfResult> OpenLoopFrfFromApproach(const tune::ForceCurveAnalysis& approach, double approach_s, const Job& job,
                                                  const Json& injection, const OpenLoopFrfOptions& o, const OpenLoopRoundRunner& run_round);

// The whole procedure in this process: the approach (RunApproachCurve under dir) and each round
// (RunInjectionExperiment on a plant configured afresh, recorded under dir/open-loop-<round> and
// read back), as afm-plant runs them and afm-tuner reads them: the instrument's numbers equal these.
Result<OpenLoopFrfResult> RunOpenLoopFrf(const Job& job, const Json& injection, const OpenLoopFrfOptions& o, const std::string& dir);

}  // namespace afm::scan
