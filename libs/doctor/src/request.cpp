#include "afm/doctor/request.hpp"

namespace afm::doctor {

Result<DoctorRequest> ReadDoctorRequest(const Json& req, const PathPolicy& files) {
  if (!req.is_object()) return Status::InvalidArgument("request_json: expected an object");
  DoctorRequest d;
  JsonReader r(req, "request");
  d.recording = r.string_or("recording", "");
  const Json* exp = r.object("experiment", false);
  const Json* nominal = r.object("nominal", false);
  if (const Json* oj = r.object("options", false)) {
    auto parsed = Options::FromJson(*oj, "request.options");  // the fields `afm doctor` accepts
    if (!parsed.ok()) return parsed.status();
    d.options = *parsed;
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (d.recording.empty() == (exp == nullptr))
    return Status::InvalidArgument(
        "request: give either \"recording\" (path of an afm-recording/1 sidecar) or \"experiment\" "
        "({\"job\", \"injection\"}: recorded by afm-plant first)");
  AFM_RETURN_IF_ERROR(d.options.Validate());
  if (nominal != nullptr) {
    d.has_nominal = true;
    d.nominal = *nominal;
  }
  if (exp != nullptr) {
    JsonReader er(*exp, "request.experiment");
    const Json* job = er.object("job", true);
    const Json* inj = er.object("injection", false);
    er.reject_unknown();
    if (!er.ok()) return er.status();
    d.experiment = true;
    d.experiment_job = *job;
    if (inj) d.experiment_injection = *inj;
    return d;
  }
  auto allowed = files.ResolveFile(d.recording, "request.recording");  // a recording of an allowed folder
  if (!allowed.ok()) return allowed.status();
  return d;
}

}  // namespace afm::doctor
