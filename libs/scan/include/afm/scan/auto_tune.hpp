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
// (tune::FindFirstModes, else "resonance not found"); tune::SelectIGain with the sampled FRF.
#pragma once
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"
#include "afm/tune/force_curve.hpp"
#include "afm/tune/gain.hpp"

namespace afm::scan {

struct GainProcedureOptions {
  double delta = 0.4;              // (0, 1]
  bool smallest_setpoint = false;  // false: the job's set-point; true: pull-off + 3 noise p-p
};

struct GainProcedureResult {
  tune::ForceCurveAnalysis approach;
  MeasuredFrf frf;
  double coherence_median = 0;
  tune::FrfModes modes;
  tune::GainInputs inputs;
  tune::GainSelection selection;
  double instrument_s = 0;  // the approach's and the experiment's samples / sample rate (RunGainProcedure)
  Json ToJson() const;      // afm-gain/1 without the instrument's paths and times
};

// The default injection of the procedure: the FRF reported up to 10 kHz unless f_max_hz is given;
// when the request gives no duration, 12 s, so that
// Welch's automatic segments are 65536 samples (0.92 Hz at 60 kHz) with ~20 averages; the first
// zero of a stiff contact is a notch 2 zeta f_z wide (17 Hz at zeta 0.02, 430 Hz).
Json GainProcedureInjection(const Json& injection);

// The injection experiment as afm-tuner reads it back from afm-plant's recording (r_V, vz_V,
// psd_V at the recording's sample rate; the CSV holds 10 significant digits; the nominal model is
// not read, so physical instruments' recordings serve too); sequence left empty.
Result<ExperimentRecord> ReadExperimentRecord(const std::string& sidecar);

// The selection from the measurements (what afm-tuner calls).
Result<GainProcedureResult> SelectFromMeasurements(const tune::ForceCurveAnalysis& approach, const ExperimentRecord& frf_experiment,
                                                   const InjectionSpec& spec, const Job& job, const GainProcedureOptions& o);

// The whole procedure in this process: the approach (RunApproachCurve, its file under dir) and
// the injection experiment (RunInjectionExperiment with the job's controller, recorded under
// dir/frf and read back) each on a plant configured afresh from the job, as afm-plant runs them
// and afm-tuner reads them: the instrument's numbers equal these bit for bit (lockstep).
Result<GainProcedureResult> RunGainProcedure(const Job& job, const Json& injection, const GainProcedureOptions& o, const std::string& dir);

}  // namespace afm::scan
