// Thesis 6.5 steps 2-5 as one procedure (TUNE_GAIN, `afm tune gain --job`): from the approach's
// analysis and the in-contact FRF experiment's record, the selection; and the same procedure run
// in one process (reproduction rows, tests), so that the instrument's numbers can be compared with
// it exactly. Inputs are measured signals only; k_zp is the instrument's Z calibration as the
// plant reports it (SequenceResult.k_zp_m_per_V), the tip is the job's.
//
// Steps after the measurements: "contact lost during the experiment" when the recorded deflection
// (PSD minus the engage's free baseline) reached 0.9 x the approach's pull-off deflection; the FRF
// G = P_ry / P_ru (FrfFromInjection), extended below its
// first bin by the approach's DC gain at 1 Hz (thesis 6.5: "the estimate of the DC gain obtained
// for the FRF may be corrected using the estimate from the pull-off experiment"); SNR: the median
// coherence below 2 kHz at least 0.8, else "SNR too low"; the first resonance and zero
// (tune::FitFirstModes, else "resonance not found"); tune::SelectIGain with the sampled FRF.
// With step 1 (GainProcedureOptions::air, thesis 6.5 step 1: "in air: excite bending, find
// resonance w_r1"): the air procedure (air_run.hpp) runs first, and its w_r1 is the bisection's
// (the Su bandwidth limit and w0 = min(w_z1, w_r1)); the in-contact FRF gives w_z1. A plant whose
// PSD cannot see the scanner's bending out of contact (thesis-rig) stops there with the air
// procedure's "resonance not found".
#pragma once
#include <cmath>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/open_loop_frf.hpp"
#include "afm/tune/force_curve.hpp"
#include "afm/tune/gain.hpp"

namespace afm::scan {

struct GainProcedureOptions {
  double delta = 0.4;              // (0, 1]
  bool smallest_setpoint = false;  // false: the job's set-point; true: pull-off + 3 noise p-p
  // true: step 3 as the thesis runs it, the open-loop FRF at the set-point (open_loop_frf.hpp,
  // with open_loop's options; the injection the caller gives is that experiment's); false: the
  // closed-loop injection FRF below (the job's controller holds contact).
  bool open_loop_frf = false;
  OpenLoopFrfOptions open_loop;
  // Step 1 first (RunGainProcedure runs the air procedure with air_injection, its defaults
  // AirProcedureInjection's); callers that measured it themselves (afm-tuner) set air_f_r1_hz
  // (Hz; NaN: no step 1, the in-contact FRF's resonance is w_r1).
  bool air = false;
  Json air_injection = Json::object();
  double air_f_r1_hz = std::nan("");
};

struct GainProcedureResult {
  tune::ForceCurveAnalysis approach;
  MeasuredFrf frf;
  double coherence_median = 0;
  tune::FrfModes modes;
  tune::GainInputs
      inputs;  // inputs.delta: the requested delta / (1 + 2 frf_random_error); min_gain_margin_db + 20 log10(1 + 2 frf_random_error)
  double frf_random_error = 0;  // median random error of the FRF's |G| over [w0 / 2, 2 w0] (SelectFromFrf)
  Json air;                     // step 1's afm-air/1 report (null without step 1); ToJson: "air"
  tune::GainSelection selection;
  double instrument_s = 0;     // the approach's and the experiment's samples / sample rate (RunGainProcedure)
  bool open_loop_frf = false;  // the FRF is the open-loop one (SelectFromOpenLoop); ToJson: frf.experiment "open_loop"
  Json ToJson() const;         // afm-gain/1 without the instrument's paths and times
};

// GainProcedureInjection (the procedure's default injection): experiment.hpp.

// The injection experiment as afm-tuner reads it back from afm-plant's recording (r_V, vz_V,
// psd_V at the recording's sample rate; the CSV holds 10 significant digits; the nominal model is
// not read, so physical instruments' recordings serve too); sequence left empty.
Result<ExperimentRecord> ReadExperimentRecord(const std::string& sidecar);

// The selection from the measurements (what afm-tuner calls).
Result<GainProcedureResult> SelectFromMeasurements(const tune::ForceCurveAnalysis& approach, const ExperimentRecord& frf_experiment,
                                                   const InjectionSpec& spec, const Job& job, const GainProcedureOptions& o);

// Step 2 in this process: RunApproachCurve on a plant configured afresh from the job (its
// force_curves.csv under dir), read back and analysed ("approach: ..." refusals); seconds: its
// instrument time.
struct MeasuredApproach {
  tune::ForceCurveAnalysis analysis;
  double seconds = 0;
};
Result<MeasuredApproach> MeasureApproach(const Job& job, const std::string& dir);

// A measured FRF as the mode finder and the bisection read it: below its first bin (when above
// 1 Hz) the approach's DC gain at 1 Hz (thesis 6.5: "the estimate of the DC gain obtained for the
// FRF may be corrected using the estimate from the pull-off experiment").
control::Frf FrfWithDcGain(const MeasuredFrf& m, double dc_gain_V_per_V);
// The first modes of a measured FRF (thesis 6.5 step 3): tune::FitFirstModes on FrfWithDcGain(m)
// with m's coherence (the DC point's coherence 1): the fitted natural frequencies, the picks kept.
Result<tune::FrfModes> FirstModesOf(const MeasuredFrf& m, double dc_gain_V_per_V);

// The selection from an open-loop FRF procedure's result (afm-tuner's TUNE_GAIN with "frf":
// "open_loop"): its approach, its passing round's FRF and coherence, then the modes and the
// bisection as SelectFromMeasurements; instrument_s the procedure's.
Result<GainProcedureResult> SelectFromOpenLoop(const OpenLoopFrfResult& ol, const Job& job, const GainProcedureOptions& o);

// The whole procedure in this process: the approach (RunApproachCurve, its file under dir) and
// the injection experiment (RunInjectionExperiment with the job's controller, recorded under
// dir/frf and read back) each on a plant configured afresh from the job, as afm-plant runs them
// and afm-tuner reads them: the instrument's numbers equal these bit for bit (lockstep).
Result<GainProcedureResult> RunGainProcedure(const Job& job, const Json& injection, const GainProcedureOptions& o, const std::string& dir);

// ---- A job's "auto_tune" (Job::auto_tune; docs/job-schema.md) ------------------------------------
// The networked instrument: afm-scan asks afm-tuner for TUNE_GAIN with AutoTuneGainRequest(job)
// and scans TunedJob(job, the report); `afm sim`: AutoTuneInProcess. Both scan the same tuned job,
// so that the two images are equal bit for bit (the report's numbers survive JSON exactly).

// The job's own document without "auto_tune": what the tuning's experiments run.
Json AutoTuneExperimentJob(const Job& job);
// TUNE_GAIN's request document (tune_request.hpp ReadGainRequest) for the job's auto_tune.
Json AutoTuneGainRequest(const Job& job);

// The job scanned after the tuning, from the procedure's report (afm-gain/1: ki_per_s, v_min_um_s,
// v_max_um_s; every other field is kept as provenance): the job's document without "auto_tune",
// its controller {"name": "i", "params": {"ki": ki_per_s}} (the job's creep compensation and
// feedforward wrap it as before), with auto_tune.speed "tuned" scan.speed_um_s = clamp(speed_fraction
// v_max, v_min, v_max) (line_rate_hz removed), the set-point the job's. Refused (FailedPrecondition,
// "auto_tune: ...") when the report lacks a finite positive gain or speed, or v_min > v_max (no
// speed is both slow enough for the loop and fast enough for its noise: 6.25, 6.26). The job's
// auto_tune_report: {"schema": "afm-auto-tune/1", "applied": {"controller", "ki_per_s",
// "speed_um_s", "v_min_um_s", "v_max_um_s", "speed" ("tuned" | "job"), "speed_fraction"},
// "procedure": report}. files: as Job::FromJson.
Result<Job> TunedJob(const Job& job, const Json& gain_report, const PathPolicy* files = nullptr);

// In one process (`afm sim`): RunGainProcedure(the experiment job, auto_tune.injection, delta)
// with its files under dir (the approach curve, frf/recording.json), then TunedJob on its
// ToJson(). The report also has "instrument_s", the experiments' instrument time.
Result<Job> AutoTuneInProcess(const Job& job, const std::string& dir);

}  // namespace afm::scan
