#include "afm/jobs/admission.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "afm/core/validate.hpp"

namespace afm::jobs {
namespace {

bool InRange(double v, double lo, double hi, const char* name, std::string* why) {
  if (std::isfinite(v) && v >= lo && v <= hi) return true;
  *why = std::string("admission.") + name + ": value " + FormatNumber(v) + " out of range [" + FormatNumber(lo) + ", " + FormatNumber(hi) +
         "]";
  return false;
}

double SampleRateHz(const scan::Job& job) {
  return job.profile.kind == "modal" ? job.profile.modal.sample_rate_hz : job.profile.physical.sample_rate_hz;
}

// Samples of one pass at speed v (RasterPlanner::PassSamples).
double PassSamples(double size_x_m, double v_m_s, double T) { return std::max(1.0, std::round(size_x_m / (v_m_s * T))); }

}  // namespace

bool AdmissionOptions::IsValid(std::string* why) const {
  if (!json.IsValid(why)) return false;
  return InRange(max_samples, 1, 1e12, "max_samples", why) && InRange(max_duration_s, 1, 1e7, "max_duration_s", why) &&
         InRange(max_image_bytes, 1, 1e12, "max_image_bytes", why) && InRange(max_disk_bytes, 1, 1e14, "max_disk_bytes", why) &&
         InRange(queue_capacity, 1, 1e6, "queue_capacity", why) && InRange(retained_finished, 0, 1e7, "retained_finished", why);
}

namespace {

// One option of the command line: its name, what it sets, its range; whole: a count.
struct CeilingOption {
  const char* name;
  const char* help;
  double lo, hi;
  bool whole;
  double (*get)(const AdmissionOptions&);
  void (*set)(AdmissionOptions&, double);
};

// The ranges are those of IsValid and JsonLimits::IsValid.
const CeilingOption kCeilingOptions[] = {
    {"max-samples", "samples of a whole job", 1, 1e12, false, [](const AdmissionOptions& o) { return o.max_samples; },
     [](AdmissionOptions& o, double v) { o.max_samples = v; }},
    {"max-duration-s", "instrument time of a whole job, s", 1, 1e7, false, [](const AdmissionOptions& o) { return o.max_duration_s; },
     [](AdmissionOptions& o, double v) { o.max_duration_s = v; }},
    {"max-image-bytes", "image memory of a running job, bytes", 1, 1e12, false, [](const AdmissionOptions& o) { return o.max_image_bytes; },
     [](AdmissionOptions& o, double v) { o.max_image_bytes = v; }},
    {"max-disk-bytes", "files a job writes, bytes", 1, 1e14, false, [](const AdmissionOptions& o) { return o.max_disk_bytes; },
     [](AdmissionOptions& o, double v) { o.max_disk_bytes = v; }},
    {"queue-capacity", "accepted and unfinished jobs", 1, 1e6, true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.queue_capacity); },
     [](AdmissionOptions& o, double v) { o.queue_capacity = static_cast<int>(v); }},
    {"retained-finished", "finished jobs kept in memory", 0, 1e7, true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.retained_finished); },
     [](AdmissionOptions& o, double v) { o.retained_finished = static_cast<int>(v); }},
    {"max-job-bytes", "size of a job document, bytes", 2, 2147483648.0, true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.json.max_bytes); },
     [](AdmissionOptions& o, double v) { o.json.max_bytes = static_cast<uint64_t>(v); }},
    {"max-job-depth", "nesting depth of a job document", 1, 1e4, true,
     [](const AdmissionOptions& o) { return static_cast<double>(o.json.max_depth); },
     [](AdmissionOptions& o, double v) { o.json.max_depth = static_cast<int>(v); }},
};

}  // namespace

void DeclareAdmissionOptions(ArgParser* a) {
  const AdmissionOptions d;
  for (const auto& c : kCeilingOptions)
    a->opt(c.name, FormatNumber(c.get(d), 17),
           std::string("admission: ") + c.help + ", [" + FormatNumber(c.lo) + ", " + FormatNumber(c.hi) + "]" + (c.whole ? ", whole" : ""));
}

Status AdmissionOptionsOf(const ArgParser& a, AdmissionOptions* out) {
  AdmissionOptions o;
  for (const auto& c : kCeilingOptions) {
    const std::string text = a.get(c.name);
    char* end = nullptr;
    const double v = std::strtod(text.c_str(), &end);
    const std::string opt = std::string("--") + c.name;
    if (text.empty() || end == nullptr || *end != '\0' || !std::isfinite(v))
      return Status::InvalidArgument(opt + ": must be a number, got \"" + text.substr(0, 64) + "\"");
    if (!(v >= c.lo && v <= c.hi))
      return Status::InvalidArgument(opt + ": value " + FormatNumber(v) + " out of range [" + FormatNumber(c.lo) + ", " +
                                     FormatNumber(c.hi) + "]");
    if (c.whole && v != std::floor(v)) return Status::InvalidArgument(opt + ": must be a whole number, got " + FormatNumber(v));
    c.set(o, v);
  }
  if (std::string why; !o.IsValid(&why)) return Status::InvalidArgument(why);  // the ranges above are IsValid's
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
  e.disk_bytes = pixels * (10 * (4 + 4) + 2 * 25) + (job.record ? e.raster_samples * 18 * 25 : 0.0);
  return e;
}

Status CheckAdmission(const scan::Job& job, const AdmissionOptions& o) {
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
  return Status::Ok();
}

}  // namespace afm::jobs
