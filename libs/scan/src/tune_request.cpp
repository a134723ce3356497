#include "afm/scan/tune_request.hpp"

#include "afm/core/json_limits.hpp"

namespace afm::scan {

Result<Json> ReadTuneEnvelope(const TuneRequestFields& f) {
  if (!IsSafeId(f.request_id))
    return Status::InvalidArgument("request_id: '" + f.request_id.substr(0, 80) + "' (allowed: 1 to 63 of A-Z a-z 0-9 - _ .)");
  if (f.kind != kTuneDoctor && f.kind != kTuneFrf && f.kind != kTuneApproach && f.kind != kTuneGain && f.kind != kTuneRaoc &&
      f.kind != kTuneAir && f.kind != kTuneCreep)
    return Status::InvalidArgument("kind: " + std::to_string(f.kind) +
                                   " (supported: TUNE_DOCTOR, TUNE_FRF, TUNE_APPROACH, TUNE_GAIN, TUNE_RAOC, TUNE_AIR, TUNE_CREEP)");
  // The request id names the recording's folder; the document is bounded before it is parsed.
  return ParseJsonText(f.request_json, kJobJsonLimits, "request_json");
}

Result<ExperimentFields> ReadFrfRequest(const Json& req, bool* open_loop, Json* open_loop_options) {
  if (!req.is_object()) return Status::InvalidArgument("request_json: expected an object");
  JsonReader r(req, "request");
  const Json* job = r.object("job", true);
  const Json* inj = r.object("injection", false);
  if (open_loop != nullptr) {
    *open_loop = r.boolean_or("open_loop", false);
    const Json* oo = r.object("open_loop_options", false);
    if (open_loop_options != nullptr) *open_loop_options = oo ? *oo : Json::object();
    if (oo && !*open_loop) r.fail("open_loop_options", "needs \"open_loop\": true");
  }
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

Result<CreepRequest> ReadCreepRequest(const Json& req) {
  if (!req.is_object()) return Status::InvalidArgument("request_json: expected an object");
  JsonReader r(req, "request");
  const Json* job = r.object("job", true);
  const Json* opt = r.object("options", false);
  r.reject_unknown();
  if (!r.ok()) return r.status();
  CreepRequest c;
  c.job = *job;
  if (opt) c.options = *opt;
  return c;
}

namespace {
Result<GainRequest> ReadGainOrRaoc(const Json& req, bool raoc) {
  if (!req.is_object()) return Status::InvalidArgument("request_json: expected an object");
  JsonReader r(req, "request");
  const Json* job = r.object("job", true);
  const Json* inj = r.object("injection", false);
  GainRequest g;
  g.delta = r.number_or("delta", g.delta, 1e-3, 1.0);
  if (raoc) g.min_gain_margin_db = r.number_or("min_gain_margin_db", g.min_gain_margin_db, 0.0, 40.0);
  const std::string sp = r.string_or("setpoint", "job");
  g.open_loop_frf = r.choice_or("frf", "closed_loop", {"closed_loop", "open_loop"}) == "open_loop";
  g.air = r.boolean_or("air", false);
  if (const Json* oo = r.object("open_loop_options", false)) {
    if (!g.open_loop_frf) r.fail("open_loop_options", "needs \"frf\": \"open_loop\"");
    g.open_loop_options = *oo;
  }
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (sp != "job" && sp != "smallest")
    return Status::InvalidArgument("request.setpoint: '" + sp.substr(0, 40) + "' (allowed: job, smallest)");
  g.smallest_setpoint = sp == "smallest";
  g.experiment.job = *job;
  if (inj) g.experiment.injection = *inj;
  return g;
}
}  // namespace

Result<GainRequest> ReadGainRequest(const Json& req) { return ReadGainOrRaoc(req, false); }
Result<GainRequest> ReadRaocRequest(const Json& req) { return ReadGainOrRaoc(req, true); }

Result<ExperimentPlan> ReadExperimentPlan(const ExperimentFields& x, const std::string& path, const PathPolicy& files) {
  auto j = Job::FromJson(x.job, path + ".job", &files);
  if (!j.ok()) return j.status();
  auto spec = InjectionSpec::FromJson(x.injection, path + ".injection");
  if (!spec.ok()) return spec.status();
  return ExperimentPlan{std::move(*j), *spec};
}

}  // namespace afm::scan
