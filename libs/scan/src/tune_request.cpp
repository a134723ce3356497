#include "afm/scan/tune_request.hpp"

#include "afm/core/json_limits.hpp"

namespace afm::scan {

Result<Json> ReadTuneEnvelope(const TuneRequestFields& f) {
  if (!IsSafeId(f.request_id))
    return Status::InvalidArgument("request_id: '" + f.request_id.substr(0, 80) + "' (allowed: 1 to 63 of A-Z a-z 0-9 - _ .)");
  if (f.kind != kTuneDoctor && f.kind != kTuneFrf && f.kind != kTuneApproach)
    return Status::InvalidArgument("kind: " + std::to_string(f.kind) + " (supported: TUNE_DOCTOR, TUNE_FRF, TUNE_APPROACH)");
  // The request id names the recording's folder; the document is bounded before it is parsed.
  return ParseJsonText(f.request_json, kJobJsonLimits, "request_json");
}

Result<ExperimentFields> ReadFrfRequest(const Json& req) {
  if (!req.is_object()) return Status::InvalidArgument("request_json: expected an object");
  JsonReader r(req, "request");
  const Json* job = r.object("job", true);
  const Json* inj = r.object("injection", false);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  ExperimentFields x;
  x.job = *job;
  if (inj) x.injection = *inj;
  return x;
}

Result<Json> ReadApproachRequest(const Json& req) {
  if (!req.is_object()) return Status::InvalidArgument("request_json: expected an object");
  JsonReader r(req, "request");
  const Json* job = r.object("job", true);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  return *job;
}

Result<ExperimentPlan> ReadExperimentPlan(const ExperimentFields& x, const std::string& path, const PathPolicy& files) {
  auto j = Job::FromJson(x.job, path + ".job", &files);
  if (!j.ok()) return j.status();
  auto spec = InjectionSpec::FromJson(x.injection, path + ".injection");
  if (!spec.ok()) return spec.status();
  return ExperimentPlan{std::move(*j), *spec};
}

}  // namespace afm::scan
