#include "afm/jobs/admission.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "afm/core/validate.hpp"
#include "afm/scan/experiment.hpp"

namespace afm::jobs {
namespace {

double SampleRateHz(const scan::Job& job) {
  return job.profile.kind == "modal" ? job.profile.modal.sample_rate_hz : job.profile.physical.sample_rate_hz;
}

// Samples of one pass at speed v: RasterPlanner::PassSamples in double, since admission sees jobs
// whose counts overflow the planner's int (it runs only on admitted jobs).
double PassSamples(double size_x_m, double v_m_s, double T) { return std::max(1.0, std::round(size_x_m / (v_m_s * T))); }

// The one table of the ceilings: each option's name on afm-scan's command line (--name), what it
// sets, its range; whole: a count. IsValid and the command line both check these ranges.
struct CeilingOption {
  const char* name;   // the flag, without --
  const char* field;  // the member of AdmissionOptions
  const char* help;
  double lo, hi;
  bool whole;
  double (*get)(const AdmissionOptions&);
  void (*set)(AdmissionOptions&, double);
};

const CeilingOption kCeilingOptions[] = {
    {"max-samples", "max_samples", "samples of a whole job", 1, 1e12, false, [](const AdmissionOptions& o) { return o.max_samples; },
     [](AdmissionOptions& o, double v) { o.max_samples = v; }},
    {"max-duration-s", "max_duration_s", "instrument time of a whole job, s", 1, 1e7, false,
     [](const AdmissionOptions& o) { return o.max_duration_s; }, [](AdmissionOptions& o, double v) { o.max_duration_s = v; }},
    {"max-image-bytes", "max_image_bytes", "image memory of a running job, bytes", 1, 1e12, false,
     [](const AdmissionOptions& o) { return o.max_image_bytes; }, [](AdmissionOptions& o, double v) { o.max_image_bytes = v; }},
    {"max-disk-bytes", "max_disk_bytes", "files a job writes, bytes", 1, 1e14, false,
     [](const AdmissionOptions& o) { return o.max_disk_bytes; }, [](AdmissionOptions& o, double v) { o.max_disk_bytes = v; }},
    {"queue-capacity", "queue_capacity", "accepted and unfinished jobs", 1, 1e6, true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.queue_capacity); },
     [](AdmissionOptions& o, double v) { o.queue_capacity = static_cast<int>(v); }},
    {"retained-finished", "retained_finished", "finished jobs kept in memory", 0, 1e7, true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.retained_finished); },
     [](AdmissionOptions& o, double v) { o.retained_finished = static_cast<int>(v); }},
    {"data-quota-bytes", "data_quota_bytes", "what the data folder may hold with a new job's files, bytes", 1048576, 1e15, false,
     [](const AdmissionOptions& o) { return o.data_quota_bytes; }, [](AdmissionOptions& o, double v) { o.data_quota_bytes = v; }},
    {"max-job-bytes", "json.max_bytes", "size of a job document, bytes", 2, static_cast<double>(kJobJsonCeiling.max_bytes), true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.json.max_bytes); },
     [](AdmissionOptions& o, double v) { o.json.max_bytes = static_cast<uint64_t>(v); }},
    {"max-job-depth", "json.max_depth", "nesting depth of a job document", 1, static_cast<double>(kJobJsonCeiling.max_depth), true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.json.max_depth); },
     [](AdmissionOptions& o, double v) { o.json.max_depth = static_cast<int>(v); }},
};

}  // namespace

bool AdmissionOptions::IsValid(std::string* why) const {
  if (!json.IsValid(why)) return false;
  for (const auto& c : kCeilingOptions) {
    const double v = c.get(*this);
    if (!(std::isfinite(v) && v >= c.lo && v <= c.hi)) {
      *why = std::string("admission.") + c.field + ": value " + FormatNumber(v) + " out of range " + FormatRange(c.lo, c.hi) + " (--" +
             c.name + ")";
      return false;
    }
  }
  return true;
}

void DeclareAdmissionOptions(ArgParser* a) {
  const AdmissionOptions d;
  for (const auto& c : kCeilingOptions)
    a->opt(c.name, FormatNumber(c.get(d), 17),
           std::string("admission.") + c.field + ": " + c.help + ", " + FormatRange(c.lo, c.hi) + (c.whole ? ", whole" : ""));
}

Status AdmissionOptionsOf(const ArgParser& a, AdmissionOptions* out) {
  AdmissionOptions o;
  for (const auto& c : kCeilingOptions) {
    double v = 0;
    AFM_RETURN_IF_ERROR(a.number_in(c.name, c.lo, c.hi, c.whole, &v));
    c.set(o, v);
  }
  *out = o;
  return Status::Ok();
}

Json JobEstimate::ToJson() const {
  return {{"samples", samples},
          {"raster_samples", raster_samples},
          {"duration_s", duration_s},
          {"image_bytes", image_bytes},
          {"disk_bytes", disk_bytes}};
}

JobEstimate EstimateJob(const scan::Job& job) {
  JobEstimate e;
  const double fs = SampleRateHz(job);
  const double T = fs > 0 ? 1.0 / fs : 1.0 / 60000.0;
  const scan::RasterParams& p = job.scan;
  const bool var = p.variable.enabled;
  const double v = p.trace_speed() * (var ? p.variable.min_factor : 1.0);
  const double n_trace = PassSamples(p.size_x_m, v, T);
  const double n_retrace = PassSamples(p.size_x_m, p.kind == "ramp" ? v * p.flyback_factor : v, T);
  const double n_turn = std::round((var ? p.variable.hold1_s : p.turn_hold_s) / T);
  const double n_hold = std::round((var ? p.variable.hold2_s : p.line_hold_s) / T);
  const double L = p.lines;
  e.raster_samples = L * (n_trace + n_retrace + n_turn) + (L - 1) * n_hold;
  const scan::EngageParams& g = job.engage;
  const double engage_s = g.baseline_s + g.max_travel_m / g.speed_m_s + g.settle_s;
  const double retract_s = job.retract_m / job.retract_speed_m_s;
  e.samples = e.raster_samples + std::ceil(engage_s / T) + std::ceil(retract_s / T);
  e.duration_s = e.samples * T;
  const double pixels = L * p.pixels;
  e.image_bytes = pixels * (2 * 5 * 8 + 2 * 4 + 2 * 8);
  // Images (10 channels, 4-byte GSF pixels and 4 of PNG), the persisted lines (2 height rows of
  // about 25 characters a pixel), a recording (18 channels a sample); a "resume" job persists all
  // 10 rows a line, and each of up to 4 attempts writes the whole raster into its lines file.
  e.disk_bytes =
      pixels * (10 * (4 + 4) + (job.interruption == "resume" ? 4 * 10 * 25 : 2 * 25)) + (job.record ? e.raster_samples * 18 * 25 : 0.0);
  if (job.auto_tune.enabled) {
    // The tuning's experiments before the scan (scan/auto_tune.hpp, open_loop_frf.hpp): an approach
    // (engage_s) and the FRF experiment - closed loop: its injection's duration (12 s unless given)
    // and settle, one engage and retract; open loop: every round, first_duration_s (2^max_rounds - 1)
    // (3 s x 15 by default), each with its engage and retract - recorded with 18 channels of about
    // 25 characters a sample under afm-tuner's recordings folder. The scan is the job's own speed's.
    const Json& inj = job.auto_tune.injection;
    auto num = [&](const char* k, double def) { return inj.contains(k) && inj[k].is_number() ? inj[k].get<double>() : def; };
    const double settle = num("settle_s", 0.05);
    const int runs = job.auto_tune.open_loop_frf ? 4 : 1;
    const double inject_s = job.auto_tune.open_loop_frf ? num("duration_s", 3.0) * 15 : num("duration_s", 12.0);
    const double x_samples = std::ceil((inject_s + runs * settle) / T);
    e.samples += std::ceil(engage_s / T) + x_samples + runs * (std::ceil(engage_s / T) + std::ceil(retract_s / T));
    e.disk_bytes += x_samples * 18 * 25;
    if (job.auto_tune.air) {
      // Step 1 (scan/air_run.hpp): the hold's settle and baseline, the air injection's settle and
      // duration (AirProcedureInjection's defaults), the retract; recorded like the FRF experiment.
      const Json air = scan::AirProcedureInjection(Json::object());
      const double air_samples =
          std::ceil((scan::kAirSettleS + scan::kAirBaselineS + air["settle_s"].get<double>() + air["duration_s"].get<double>()) / T);
      e.samples += air_samples + std::ceil(retract_s / T);
      e.disk_bytes += air_samples * 18 * 25;
    }
    e.duration_s = e.samples * T;
  }
  return e;
}

Status CheckAdmission(const scan::Job& job, const AdmissionOptions& o, double data_used_bytes) {
  const JobEstimate e = EstimateJob(job);
  auto over = [](const char* field, const char* what, double est, double limit, const char* option) {
    return Status::ResourceExhausted(std::string(field) + ": estimated " + what + " " + FormatNumber(est) + " exceed" + " the limit " +
                                     FormatNumber(limit) + " (" + option + ")");
  };
  if (e.samples > o.max_samples) return over("job.scan", "samples", e.samples, o.max_samples, "max_samples");
  if (e.duration_s > o.max_duration_s) return over("job.scan", "duration_s", e.duration_s, o.max_duration_s, "max_duration_s");
  if (e.image_bytes > o.max_image_bytes)
    return over("job.scan.pixels", "image memory bytes", e.image_bytes, o.max_image_bytes, "max_image_bytes");
  if (e.disk_bytes > o.max_disk_bytes) return over("job.scan", "disk bytes", e.disk_bytes, o.max_disk_bytes, "max_disk_bytes");
  // The controller as afm-controller configures it for this job (Configure's pass bound).
  const double T = 1.0 / SampleRateHz(job);
  const scan::RasterParams& p = job.scan;
  const double vmin = p.trace_speed() * (p.variable.enabled ? p.variable.min_factor : 1.0);
  const double pass = std::min(PassSamples(p.size_x_m, vmin, T), 2e9);
  auto c = scan::CreateJobController(job.EffectiveControllerSpec(), T, static_cast<int>(pass) + 16);
  if (!c.ok()) return c.status();
  if (data_used_bytes + e.disk_bytes > o.data_quota_bytes)
    return Status::ResourceExhausted("data folder: " + FormatNumber(data_used_bytes) + " bytes held and the job's estimated " +
                                     FormatNumber(e.disk_bytes) + " exceed the quota " + FormatNumber(o.data_quota_bytes) +
                                     " (data_quota_bytes); fetch and remove finished jobs' folders");
  return Status::Ok();
}

Status CheckTunedJob(const scan::Job& tuned, const AdmissionOptions& o) {
  scan::Job j = tuned;
  j.auto_tune.enabled = false;
  const Status st = CheckAdmission(j, o, 0.0);
  if (st.ok()) return st;
  return st.WithPrefix("auto_tune: the tuned job (speed " + FormatNumber(tuned.scan.trace_speed() * 1e6) + " um/s) is refused");
}

}  // namespace afm::jobs
