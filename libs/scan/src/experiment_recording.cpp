// The plant's side of an injection experiment (experiment.hpp): its request and its recording.
#include <filesystem>

#include "afm/core/json_limits.hpp"
#include "afm/recording/recording.hpp"
#include "afm/scan/experiment.hpp"

namespace afm::scan {

Result<ExperimentRequest> ExperimentRequest::FromJson(const Json& doc) {
  if (!doc.is_object() || !doc.contains("job") || !doc.contains("injection"))
    return Status::InvalidArgument("experiment: expected {\"job\", \"injection\", \"record_dir\"}");
  ExperimentRequest r;
  auto i = InjectionSpec::FromJson(doc["injection"], "experiment.injection");
  if (!i.ok()) return i.status();
  r.injection = *i;
  auto text = [&](const char* key, const std::string& def) {
    return doc.contains(key) && doc[key].is_string() ? doc[key].get<std::string>() : doc.contains(key) ? std::string("?") : def;
  };
  r.record_dir = text("record_dir", "");
  const std::string src = text("injection_source", "generated");
  if (src != "generated" && src != "shm")
    return Status::InvalidArgument("experiment.injection_source: '" + src + "' (allowed: generated, shm)");
  r.streamed = src == "shm";
  if (r.record_dir.empty() || r.record_dir[0] != '/')
    return Status::InvalidArgument("experiment.record_dir: an absolute directory is required");
  r.job = doc["job"];
  return r;
}

Result<PlantRunRequest> ReadPlantRun(const std::string& run_id, bool experiment, const std::string& json, const PathPolicy& files) {
  if (!IsSafeId(run_id)) return Status::InvalidArgument("job_id: '" + run_id.substr(0, 80) + "' (allowed: 1 to 63 of A-Z a-z 0-9 - _ .)");
  // An experiment wraps the job in one more object.
  auto doc = ParseJsonText(json, kPlantRunJsonLimits, "job_json");
  if (!doc.ok()) return doc.status();
  PlantRunRequest out;
  out.experiment = experiment;
  if (experiment) {
    auto r = ExperimentRequest::FromJson(*doc);
    if (!r.ok()) return r.status();
    out.x = std::move(*r);
    auto dir = files.ResolveWriteDir(out.x.record_dir, "experiment.record_dir");
    if (!dir.ok()) return dir.status();
    out.x.record_dir = *dir;
    *doc = out.x.job;
  }
  auto job = Job::FromJson(*doc, "job", &files);
  if (!job.ok()) return job.status();
  out.job = std::move(*job);
  return out;
}

Result<std::string> WriteExperimentRecording(const ExperimentRecord& xr, const InjectionSpec& inj, const Job& job,
                                             const std::string& run_id, const std::string& dir) {
  recording::Recording r;
  r.sample_rate_hz = xr.sample_rate_hz;
  r.input_name = "vz_V";
  r.output_name = "psd_V";
  r.time_name = "t_s";
  r.experiment = "injection experiment " + run_id + " (" + inj.kind + ", " + std::to_string(inj.amplitude_V) + " V, " +
                 std::to_string(inj.f_min_hz) + " - " + std::to_string(inj.f_max_hz) + " Hz) on " + job.profile_name + ", controller " +
                 job.EffectiveControllerSpec().dump();
  r.u = xr.vz_V;
  r.y = xr.psd_V;
  r.t = xr.t_s;
  r.nominal_json = Json{{"profile", job.profile_name}};
  std::vector<double> contact(xr.contact.begin(), xr.contact.end());
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  const std::string sidecar = dir + "/recording.json";
  AFM_RETURN_IF_ERROR(recording::WriteRecording(sidecar, r,
                                                {{"r_V", xr.r_V},
                                                 {"controller_V", xr.controller_V},
                                                 {"x_m", xr.x_m},
                                                 {"y_m", xr.y_m},
                                                 {"z_m", xr.z_m},
                                                 {"lateral_V", xr.lateral_V},
                                                 {"force_N_truth", xr.force_N},
                                                 {"in_contact_truth", contact}}));
  return sidecar;
}

}  // namespace afm::scan
