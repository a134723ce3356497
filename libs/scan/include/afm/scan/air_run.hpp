// Thesis 6.5 step 1 on the instrument (TUNE_AIR, `afm tune air --job`): the scanner excited out
// of contact through the injection port, the PSD recorded, the first bending resonance w_r1 and
// its peak found by tune::AnalyzeAir (afm/tune/air.hpp). Only the sample bus is used: Vz (control
// volts) in, the PSD (volts) out; no controller is armed and the probe never engages.
//
// The plant run (PlantRun kind PLANT_RUN_AIR, job_json {"job", "injection", "record_dir",
// "injection_source"?} as an experiment's): on the job's instrument and sample, at the job's first
// pixel and the job's engage start (Configure: engage.start_gap_nm between tip and surface), Vx,
// Vy and Vz held for kAirSettleS (the lateral move's ringing decays: 14 time constants of a
// zeta 0.02 mode at 380 Hz), the free baseline measured over kAirBaselineS, then
// Vz = hold + r[k] (clamped to +-10 V) for the injection's settle_s + duration_s (recorded after
// settle_s), then Vz back to the hold and the probe retracted by job.retract_nm further at
// job.retract_speed_um_s, so a touch that stuck is broken and the probe ends retracted. Recorded as
// afm-recording/1 (WriteExperimentRecording: r_V, vz_V, psd_V, ... and the truth columns, which
// the analysis does not read).
//
// Injection defaults of the procedure (AirProcedureInjection): band-limited white noise
// (band_noise, 4th-order Butterworth at 2 kHz) of 0.2 V RMS (4.9 sigma peaks, ~1 V = 130 nm of
// z, stay inside the default 200 nm start gap), 8 s (Welch segments of 32768 samples, 1.8 Hz bins
// at 60 kHz, ~28 averages: the 380 Hz peak is 15 Hz wide at zeta 0.02), settle 0.2 s, the band
// searched 50 Hz - 2 kHz. Full-band white noise would drive a physical scanner's 4.6 kHz
// extension mode (Q 50): on appendix-a 0.2 V RMS of it moves z by ~54 nm RMS and the tip touches
// from 200 nm; below 2 kHz the mode is driven 0.036 x as hard.
#pragma once
#include <atomic>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/tune_request.hpp"
#include "afm/tune/air.hpp"

namespace afm::scan {

// AirProcedureInjection, kAirSettleS, kAirBaselineS: experiment.hpp (the admission estimate reads them).

struct AirRunResult {
  ExperimentRecord rec;  // the injection phase after settle_s
  double baseline_V = 0, baseline_rms_V = 0;
  double vz_hold_V = 0;
  double seconds = 0;       // instrument time of the whole run (settle, baseline, injection, retract)
  std::string stop_reason;  // non-empty: the run ended early (a lost injection stream, a stop request)
};
// injection null: r[k] = InjectionWaveform(spec) generated here; else streamed (lockstep: the
// source waits for a late block). stop: cancels (the probe is retracted all the same).
Result<AirRunResult> RunAirExperiment(SimSetup& s, const InjectionSpec& spec, InjectionSource* injection, const std::atomic<bool>* stop);

// The plant result's document {"recording", "baseline_V", "baseline_rms_V", "vz_hold_V",
// "samples", "instrument_s"} (what afm-plant answers and the tuner reads back).
Json AirRunJson(const AirRunResult& r, const std::string& sidecar);

// TUNE_AIR's document is TUNE_FRF's, {"job": afm-job/1, "injection"?: InjectionSpec}
// (ReadFrfRequest, tune_request.hpp), its injection completed by AirProcedureInjection.

struct AirProcedureResult {
  tune::AirAnalysis air;
  std::string recording;
  double baseline_V = 0, baseline_rms_V = 0, vz_hold_V = 0, instrument_s = 0;
  Json injection;
  Json ToJson() const;  // afm-air/1
};

// The analysis of an air run's recording (read back from the file, as afm-tuner does) with the
// band of the injection spec.
Result<AirProcedureResult> AnalyzeAirRun(const std::string& sidecar, const Json& plant_result, const InjectionSpec& spec);

// The whole procedure in this process on a plant configured from the job (as afm-plant runs it),
// recorded under dir/air and read back: the instrument's numbers equal these bit for bit (lockstep).
Result<AirProcedureResult> RunAirProcedure(const Job& job, const Json& injection, const std::string& dir);

}  // namespace afm::scan
