// Identification experiments through the injection port (thesis Fig. 4-7: the signal analyser's
// source summed into Vz while a low-gain loop holds the tip in contact): engage, bumpless
// hand-over and settle exactly as a scan job, then hold the lateral position while the
// perturbation r[k] is added to every controller answer (u = c + r, clamped to the DAC range),
// recording every sample, then retract. The frequency response of the in-contact plant
// Vz -> PSD is estimated with the injection as reference: G = P_ry / P_ru (Welch cross spectra;
// unbiased by the feedback of noise, unlike P_uy / P_uu in closed loop).
#pragma once
#include <atomic>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"
#include "afm/loop/ports.hpp"
#include "afm/scan/sim.hpp"

namespace afm::scan {

struct InjectionSpec {
  // "noise" (white Gaussian) | "multisine" (random-phase, log-spaced lines) | "band_noise" (white
  // Gaussian through a 4th-order Butterworth low-pass at f_max_hz: thesis 6.5 step 3's
  // "band-limited white noise", which keeps a resonance above the band, e.g. a scanner's 4.6 kHz
  // extension mode, from being driven)
  // "hold" (r = 0: Vz held where the engage left it; a drift record, thesis 5.2.3) | "step" (r = 0
  // until step_at_s after the recording starts, then a linear ramp over ramp_s to amplitude_V,
  // held: the creep experiment of thesis 4.9 / 5.2.3)
  std::string kind = "noise";
  double amplitude_V = 0.02;  // noise, band_noise: RMS; multisine: peak; (0, 2] control volts; step: the step, (0, 10] V; hold: unused
  double step_at_s = 1.0;     // step: the ramp's start after the recording starts, [0, duration_s) s
  double ramp_s = 0.01;       // step: the ramp's duration, [0, 10] s (thesis 4.9: ramps of 200 us and 10 ms)
  // Samples per recorded row: each row the mean of record_block consecutive samples (t their mean
  // time; contact only when all were), so that a record of minutes stays small; [1, 60000]; the
  // record's sample rate is the plant's / record_block.
  int record_block = 1;
  double f_min_hz = 20;     // band of the multisine lines / of the reported FRF, > 0
  double f_max_hz = 5000;   // < fs / 2; band_noise: its cut-off
  int lines = 80;           // multisine lines, [4, 2000]
  double duration_s = 2.0;  // injection time, [0.05, 600] s
  double settle_s = 0.05;   // hold with injection before recording starts, [0, 10] s
  uint64_t seed = 1;        // phases / noise stream
  Status Validate(double fs_hz) const;
  // JSON: {"kind", "amplitude_V", "f_min_hz", "f_max_hz", "lines", "duration_s", "settle_s", "seed",
  // "step_at_s", "ramp_s", "record_block"}
  static Result<InjectionSpec> FromJson(const Json& j, const std::string& path);
};

// The default injection of the gain procedure (auto_tune.hpp; a job's auto_tune.injection): the
// FRF reported up to 10 kHz unless f_max_hz is given; when the request gives no duration, 12 s, so
// that Welch's automatic segments are 65536 samples (0.92 Hz at 60 kHz) with ~20 averages; the
// first zero of a stiff contact is a notch 2 zeta f_z wide (17 Hz at zeta 0.02, 430 Hz).
Json GainProcedureInjection(const Json& injection);

// The air procedure's (air_run.hpp, thesis 6.5 step 1): its injection defaults (band_noise 0.2 V
// RMS, 8 s, settle 0.2 s, 50 Hz - 2 kHz) and the hold before it: settle kAirSettleS, then the
// free baseline over kAirBaselineS (s).
Json AirProcedureInjection(const Json& injection);
inline constexpr double kAirSettleS = 0.3;
inline constexpr double kAirBaselineS = 0.1;

// The perturbation, one value per sample (deterministic for the spec).
std::vector<double> InjectionWaveform(const InjectionSpec& s, double fs_hz);

// Every recorded sample of the injection phase.
struct ExperimentRecord {
  double sample_rate_hz = 0;
  std::vector<double> t_s, r_V, vz_V, psd_V, controller_V, x_m, y_m, z_m, force_N, lateral_V;
  std::vector<uint8_t> contact;
  SequenceResult sequence;  // calibration, engage, counters (raster fields unused)
};

// The perturbation streamed from another process (loop/ports.hpp).
using loop::InjectionSource;

struct ExperimentOptions {
  FeedbackLink* feedback = nullptr;  // null: s.controller in this process
  const std::atomic<bool>* stop = nullptr;
  // null: r[k] = InjectionWaveform(spec) generated here; else streamed (it must be that waveform
  // for the run to equal the one-process one).
  InjectionSource* injection = nullptr;
};
Result<ExperimentRecord> RunInjectionExperiment(SimSetup& s, const InjectionSpec& inj, const ExperimentOptions& o);

// A plant run of kind "experiment" (afm-plant's PlantRun.job_json): {"job", "injection",
// "record_dir" (absolute), "injection_source": "generated" (default) | "shm" (streamed as
// InjectionBlocks)}. Refusals name the field.
struct ExperimentRequest {
  Json job;
  InjectionSpec injection;
  std::string record_dir;
  bool streamed = false;
  static Result<ExperimentRequest> FromJson(const Json& doc);
};

// A PlantRun as afm-plant reads it (pure: no file is written; files read only as files allows):
// run_id a safe file name, the document within 2 MiB and depth 65 (json_limits.hpp), an
// experiment's record_dir inside the data folder (files.write_root; made canonical), the job
// (afm-job/1, its names through files). Refusals name the field.
struct PlantRunRequest {
  bool experiment = false;
  ExperimentRequest x;  // experiment only
  Job job;
};
Result<PlantRunRequest> ReadPlantRun(const std::string& run_id, bool experiment, const std::string& json, const PathPolicy& files);

// The experiment as afm-recording/1 in <dir>/recording.json (folder created): input vz_V (as
// applied), output psd_V, time t_s, and r_V, controller_V, x_m, y_m, z_m, lateral_V,
// force_N_truth, in_contact_truth; the nominal is {"profile": <the job's profile>}. Returns the
// sidecar's path.
Result<std::string> WriteExperimentRecording(const ExperimentRecord& xr, const InjectionSpec& inj, const Job& job,
                                             const std::string& run_id, const std::string& dir);

struct MeasuredFrf {
  std::vector<double> f_hz, mag, phase_deg, coherence;  // |G| in PSD volts per Vz volt
  int segments = 0;
};
// G = P_ry / P_ru over [f_min, f_max]; coherence is that of r and y. segment_length: Welch's
// segments (a power of two; 0: signal::WelchSegmentLength of the record, at least 8 averages).
MeasuredFrf FrfFromInjection(const ExperimentRecord& rec, double f_min_hz, double f_max_hz, int segment_length = 0);
Json ToJson(const MeasuredFrf& f);
// The random error of a Welch FRF's |G| at one bin (Bendat & Piersol): sqrt(1 - coh) /
// (sqrt(coh) sqrt(2 n_d)), coh the coherence clamped to [1e-12, 1], n_d the segments (at least 1).
double FrfRandomError(double coherence, int segments);

}  // namespace afm::scan
