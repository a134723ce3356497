// Thesis 5.2.3 as the instrument's procedure (TUNE_CREEP, `afm tune creep --job`): the scanner's
// creep identified from measured signals only and handed to the controller as the inverse filter
// of Ch. 5 (the job's options.creep_compensation). Inputs are the approach's force curve and two
// open-loop records in contact; the plant's parameters are never read.
//
//  1. The approach (thesis 6.5 step 2, tune/force_curve.hpp): DC gain G0 near zero force (PSD V
//     per Vz V), pull-off y_po (V above the free baseline; 0 without adhesion) and the noise y_n
//     (p-p of the free baseline, V).
//  2. The step's size (5.2.3): the set-point it reaches y_s = y_po + snr y_n / creep_fraction, so
//     that the creep part of the response, creep_fraction |y_s - y_po|, is snr noise p-p; the Vz
//     step dVz = |y_s - y_po| / |G0|, taken from the job's own set-point (the engage and an I of
//     gain 0 holding Vz there, scan/open_loop_frf.hpp OpenLoopExperimentJob), over ramp_s (thesis:
//     "at least 3-4 response times of the scanner"; 10 ms is 3.8 periods of a 380 Hz mode).
//  3. Drift first (5.2.3: "estimate drift first"; thesis 4.9, Fig. 4-25: the PSD recorded before
//     the scanner is excited): the probe held retracted at the job's engage start for
//     drift_hold_s (an air run, scan/air_run.hpp, with injection kind "hold"), recorded as 1 kHz
//     means; the drift rate is their least-squares slope, V/s. Out of contact, because in contact
//     the approach's own creep dominates a hold: the engage moved Vz by volts, and that creep
//     relaxes for minutes (thesis-rig-creep, 5 s in contact after the engage: 46.6 A/s against the
//     plant's 1.4 A/s). The drift a plant models is one of the PSD output (modal_plant.hpp), seen
//     with the probe retracted as in contact.
//  4. The record sized so that drift stays small (5.2.3): T = drift_budget x snr y_n / |rate|
//     (the drift removed in 5 by the rate of 3),
//     within [min_record_s, max_record_s] (thesis: "data limited to 3 min"); refused when the
//     budget allows less than min_record_s ("drift too large").
//  5. The step experiment in contact (injection kind "step": baseline_s of hold, the ramp, then
//     T), 1 kHz means, detrended by the rate of 3 (psd - rate (t - t_step), t_step the ramp's middle).
//  6. A 4th-6th order LTI creep model (physics::FitCreepLti, variable projection; real poles,
//     relative degree zero) with the approach's creep tail (prior_tail: the same poles, free
//     amplitudes, fitted on the baseline and after the step jointly), fitted on the baseline (to
//     2 ms before the ramp) and from fit_start_s after the ramp's end, each order from
//     min_order to max_order; the chosen one has the least BIC (a higher order must earn its
//     parameters). The rows are binned on a log time scale for the fit, weighted by sqrt(rows).
//  7. The inverse filter: creep_compensation {"pole_hz", "zero_hz", "rolloff_hz"} in the form a
//     job's options take: the identified model's poles and zeros, which the job's controller
//     inverts (Ch. 5: the inverse in series with the controller, plus a roll-off pole at 10 kHz).
// Stop reasons (the probe retracted in every case): the approach's ("no contact", "set-point not
// reached"); "creep step out of the Z range" (the held Vz plus dVz beyond +10 V); "contact lost
// during the experiment" (the recorded deflection reached 0.9 x the pull-off); "drift too large";
// "SNR too low" (the fitted creep amplitude, |K| (1 - fast fraction), under min_snr y_n: no creep
// the record can resolve); "creep model fit failed" (no order of 4-6 gives real positive zeros).
#pragma once
#include <functional>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/physics/creep.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"
#include "afm/tune/force_curve.hpp"

namespace afm::scan {

struct CreepProcedureOptions {
  double snr = 10;              // design: creep amplitude / y_n, [5, 1000] (thesis: SNR > 5)
  double min_snr = 5;           // stop "SNR too low" below this measured ratio, [0, snr]
  double creep_fraction = 0.2;  // the creep expected, (0, 1) of the step (thesis: 10-30 %)
  double ramp_s = 0.01;         // [0, 1] s
  double drift_hold_s = 60;     // [0.5, 600] s
  double baseline_s = 30.0;     // the step record's hold before the ramp (the approach's tail seen alone), [0.1, 60] s
  // (0, 100]: drift over the record / the expected creep amplitude; the drift is removed by the
  // rate of step 3, so this bounds what that correction carries (10: 173 s on thesis-rig-creep,
  // about the thesis's 3 min).
  double drift_budget = 10.0;
  double min_record_s = 10;          // [1, max_record_s] s
  double max_record_s = 180;         // [min_record_s, 600] s
  double fit_start_s = 0.01;         // the fit from the ramp's end + this, [0, 10] s
  int min_order = 4, max_order = 6;  // [1, 8], min <= max (thesis 5.2.3: 4th-6th order)
  double rolloff_hz = 1e4;           // the compensator's roll-off pole, [10, 1e6] Hz (thesis Ch. 5: 10 kHz)
  double max_pole_hz = 20;           // the creep's fastest pole searched, [0.01, 1000] Hz (above: the scanner's ms dynamics)
  bool IsValid(std::string* why) const;
  // The fields above by name; unknown fields refused.
  static Result<CreepProcedureOptions> FromJson(const Json& j, const std::string& path);
};

struct CreepOrderFit {
  int order = 0;
  bool ok = false;
  std::string why;            // the fit's refusal when !ok
  double rms_residual_V = 0;  // per recorded row
  double bic = 0;             // the order's Schwarz criterion (step 6)
  physics::LtiCreepParams model;
};

struct CreepProcedureResult {
  tune::ForceCurveAnalysis approach;
  double setpoint_defl_V = 0;          // the job's set-point (above the free baseline)
  double target_defl_V = 0;            // y_s of step 2
  double step_V = 0;                   // dVz
  double step_defl_V = 0;              // |y_s - y_po|: the deflection the step is sized for
  double held_vz_V = 0;                // Vz held by the open loop (the step record's first row)
  double drift_V_per_s = 0;            // the PSD's drift rate from step 3
  double drift_m_per_s = 0;            // the same as apparent deflection: rate / the plant's PSD sensitivity (V/m; the thesis's 1.4 A/s)
  double record_s = 0;                 // T of step 4
  double expected_creep_V = 0;         // snr y_n
  double creep_V = 0;                  // fitted: |K| (1 - fast fraction)
  double measured_snr = 0;             // creep_V / y_n
  double dc_gain_V_per_V = 0;          // the fitted final value / dVz
  double misfit_first_second_rel = 0;  // largest |fit - record| 0.1-1 s after the step / |K| (as scan::IdentifyCreep)
  std::vector<CreepOrderFit> orders;
  int chosen_order = 0;
  physics::LtiCreepParams model;
  double k_zp_m_per_V = 0;
  double instrument_s = 0;  // the approach's and both records' samples / the plant's sample rate
  Json drift_injection, step_injection;
  std::vector<double> t_s, psd_V, fit_V;  // the step record (detrended) and the fit (with the tail), t from the record's start
  std::vector<double> tail_V;             // the approach's tail amplitudes at the record's start, per pole
  double t_step_s = 0;
  // The job's options.creep_compensation for this model.
  Json CreepCompensation(double rolloff_hz) const;
  Json ToJson(double rolloff_hz) const;  // afm-creep/1 (the record under "record")
};

// The two records' injections (steps 3 and 5), block means at 1 kHz of the plant's fs_hz.
Json CreepDriftInjection(const CreepProcedureOptions& o, double fs_hz);
Json CreepStepInjection(const CreepProcedureOptions& o, double step_V, double record_s, double fs_hz);

// After the approach: run(job document, injection document, name) runs one record - afm-plant
// through afm-tuner, or this process - and returns it as read back: "drift" an air run
// (PLANT_RUN_AIR), "step" an injection experiment (PLANT_RUN_EXPERIMENT); seconds: the run's
// instrument time.
struct CreepRecord {
  ExperimentRecord rec;
  double seconds = 0;
};
using CreepRecordRunner = std::function<Result<CreepRecord>(const Json& job, const Json& injection, const std::string& name)>;
Result<CreepProcedureResult> CreepFromApproach(const tune::ForceCurveAnalysis& approach, double approach_s, const Job& job,
                                               const CreepProcedureOptions& o, const CreepRecordRunner& run);

// The whole procedure in this process: the approach (MeasureApproach under dir) and each record
// (RunAirExperiment / RunInjectionExperiment on a plant configured afresh, recorded under
// dir/creep-<name> and read back), as afm-plant runs them and afm-tuner reads them: the
// instrument's numbers equal these.
Result<CreepProcedureResult> RunCreepProcedure(const Job& job, const CreepProcedureOptions& o, const std::string& dir);

// The job with options.creep_compensation set from the result (the filter handed to the controller).
Json JobWithCreepCompensation(const Json& job_doc, const CreepProcedureResult& r, double rolloff_hz);

}  // namespace afm::scan
