// Admission at submit: the ceilings a job must fit before the instrument accepts it, and the
// estimate they are checked against. A refusal names the field, the limit and the estimate
// ("job.scan: estimated 4.3e+09 samples exceed the limit 1e+09 (max_samples)").
//
// The estimate (an upper bound for the job as written; libs/scan sequence.hpp and trajectory.hpp
// say how a job runs), T = 1 / the profile's sample_rate_hz:
//   raster   = lines (n_trace + n_retrace + n_turn) + (lines - 1) n_hold samples, with
//              n_pass = max(1, round(size_x / (v T))) at the trace speed v (retrace: v, or
//              flyback_factor v for a ramp raster) and the holds turn_hold_s / T, line_hold_s / T
//              (variable speed: hold1_s, hold2_s; passes at the slowest speed, min_factor v);
//   engage   = (baseline_s + max_travel / approach speed + settle_s) / T (the approach's worst case);
//   retract  = (distance / speed) / T;
//   samples  = raster + engage + retract, duration_s = samples T (instrument time);
//   image    = lines pixels (2 directions x 5 channels x 8 B of sums + 2 x 4 B of counts, the
//              ImageAssembler, + 2 x 8 B for the image taken and levelled while written) bytes;
//   disk     = lines pixels (10 images x (4 B .gsf + 4 B PNG) + 2 x 25 B of persisted lines)
//              + (options.record: raster samples x 18 columns x 25 B of CSV) bytes;
//   auto_tune: + the procedure's approach and FRF experiment(s), and with "air" its step 1
//              (admission.cpp states them) in samples, duration and disk; the tuned scan is
//              estimated at the job's own speed (after the tuning: CheckTunedJob below).
#pragma once
#include <cstdint>
#include <string>

#include "afm/core/args.hpp"
#include "afm/core/json.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/job.hpp"

namespace afm::jobs {

// The ranges (and afm-scan's flags) are those of one table, kCeilingOptions in admission.cpp.
struct AdmissionOptions {
  JsonLimits json = kJobJsonLimits;                      // the job document (JobSubmit.job_json): 1 MiB, depth 64; at most kJobJsonCeiling
  double max_samples = 1e9;                              // samples of the whole job (4.6 h at 60 kHz)
  double max_duration_s = 8 * 3600.0;                    // instrument time of the whole job, s
  double max_image_bytes = 1024.0 * 1024 * 1024;         // image memory while the job runs (1 GiB)
  double max_disk_bytes = 16.0 * 1024 * 1024 * 1024;     // files the job writes (16 GiB)
  int queue_capacity = 100;                              // accepted and unfinished jobs (queued + running)
  int retained_finished = 100;                           // finished jobs kept in memory (older: the store's tombstone)
  double data_quota_bytes = 256.0 * 1024 * 1024 * 1024;  // the data folder with the job's estimated files (256 GiB)
  // Ok, or false with *why naming the option and its allowed range.
  bool IsValid(std::string* why) const;
};

// The ceilings as options of afm-scan's command line, defaults those above: --max-samples,
// --max-duration-s, --max-image-bytes, --max-disk-bytes, --queue-capacity, --retained-finished,
// --max-job-bytes (json.max_bytes), --max-job-depth (json.max_depth).
void DeclareAdmissionOptions(ArgParser* a);
// *out: the options as given (unchanged on a refusal); a value that is not a number (or not a whole
// number for the counts) or is out of its range is refused naming the option ("--max-samples: value
// 0 out of range [1, 1e+12]").
Status AdmissionOptionsOf(const ArgParser& a, AdmissionOptions* out);

struct JobEstimate {
  double samples = 0, raster_samples = 0, duration_s = 0, image_bytes = 0, disk_bytes = 0;
  Json ToJson() const;  // {"samples", "raster_samples", "duration_s", "image_bytes", "disk_bytes"}
};
JobEstimate EstimateJob(const scan::Job& job);

// The job against the ceilings, and its controller spec against the registry (an unknown name is
// refused with the names that exist; parameters as afm-controller will configure them), then its
// estimated files with data_used_bytes (what the data folder holds, Store::UsedBytes) against
// data_quota_bytes.
Status CheckAdmission(const scan::Job& job, const AdmissionOptions& o, double data_used_bytes = 0);

// A job's auto_tune chooses its scan speed after admission (scan/auto_tune.hpp TunedJob): the
// tuned job, its experiments done (auto_tune not counted again), against the same ceilings, the
// data quota left out (checked at submit). A refusal says so: "auto_tune: the tuned job (speed
// V um/s) is refused: <CheckAdmission's reason>".
Status CheckTunedJob(const scan::Job& tuned, const AdmissionOptions& o);

}  // namespace afm::jobs
