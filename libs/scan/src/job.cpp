#include "afm/scan/job.hpp"

#include <cmath>

#include "afm/control/registry.hpp"
#include "afm/scan/experiment.hpp"

namespace afm::scan {

Json Job::EffectiveControllerSpec() const {
  Json spec = controller;
  if (feedforward) {
    Json p = feedforward_params.is_object() ? feedforward_params : Json::object();
    p["inner"] = spec;
    spec = Json{{"name", "feedforward"}, {"params", p}};
  }
  if (creep_compensation) {
    Json p = creep_params;
    p["inner"] = spec;
    spec = Json{{"name", "creep_comp"}, {"params", p}};
  }
  return spec;
}

Result<std::unique_ptr<control::Controller>> CreateJobController(const Json& spec, double sample_period_s, int max_samples_per_pass) {
  control::ControllerContext ctx;
  ctx.sample_period_s = sample_period_s;
  ctx.max_samples_per_pass = max_samples_per_pass;
  ctx.path = "job.controller";
  return control::ControllerRegistry::CreateFromSpec(spec, ctx);
}

namespace {
// {"schema", "replay": {"recording"}, "controller"?, "seed"?}: the recorded job with the overrides.
Result<Job> ReplayJobFromJson(const Json& j, const std::string& path, const PathPolicy* files) {
  JsonReader r(j, path);
  const std::string schema = r.string("schema");
  if (r.ok() && schema != kJobSchema) r.fail("schema", "unsupported \"" + schema + "\" (allowed \"" + std::string(kJobSchema) + "\")");
  std::string rec;
  if (const Json* rp = r.object("replay", true)) {
    JsonReader rr(*rp, r.path_of("replay"));
    rec = rr.string("recording");
    rr.reject_unknown();
    r.merge(rr.status());
  }
  const Json* ctl = r.object("controller", false);
  const bool has_seed = r.has("seed");
  if (has_seed) r.number("seed", 0, 9007199254740992.0);
  const std::string interruption = r.choice_or("interruption", "restart", {"restart", "fail", "resume"});
  if (interruption == "resume")
    r.fail("interruption", "\"resume\" is not possible for a replay job (the recording is replayed whole; allowed \"restart\", \"fail\")");
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (files != nullptr) {
    auto allowed = files->ResolveFile(rec, path + ".replay.recording");
    if (!allowed.ok()) return allowed.status();
  }
  auto side = ReadJsonFile(rec);
  if (!side.ok()) return side.status().WithPrefix(path + ".replay.recording");
  if (!side->is_object() || !side->contains("job") || !(*side)["job"].is_object())
    return Status::InvalidArgument(path + ".replay.recording: " + rec +
                                   " holds no \"job\" (only recordings of scan jobs with options.record can be replayed)");
  Json recorded = (*side)["job"];
  if (ctl) recorded["controller"] = *ctl;
  if (has_seed) recorded["seed"] = j["seed"];
  if (recorded.contains("options") && recorded["options"].is_object()) recorded["options"].erase("record");
  auto job = Job::FromJson(recorded, path + ".replay.recording.job", files);
  if (!job.ok()) return job.status();
  job->replay_recording = rec;
  job->interruption = interruption;
  job->doc = recorded;  // the job that ran (the summary names the recording)
  return job;
}
}  // namespace

Result<Job> Job::FromJson(const Json& j, const std::string& path, const PathPolicy* files) {
  if (!j.is_object()) return Status::InvalidArgument(path + ": expected a JSON object");
  if (j.contains("replay")) return ReplayJobFromJson(j, path, files);
  Job job;
  job.doc = j;
  JsonReader r(j, path);
  const std::string schema = r.string("schema");
  if (r.ok() && schema != kJobSchema) r.fail("schema", "unsupported \"" + schema + "\" (allowed \"" + std::string(kJobSchema) + "\")");
  job.profile_name = r.string("profile");
  if (r.ok()) {
    auto prof = physics::LoadProfile(job.profile_name, files);
    if (!prof.ok())
      r.fail("profile", prof.message());
    else
      job.profile = *prof;
  }
  if (const Json* s = r.object("sample", true)) {
    auto sp = physics::SampleParams::FromJson(*s, r.path_of("sample"));
    if (!sp.ok())
      r.merge(sp.status());
    else
      job.sample = *sp;
    if (sp.ok() && files != nullptr && sp->kind == physics::SampleKind::kHeightMap) {
      auto allowed = files->ResolveFile(sp->path, r.path_of("sample") + ".path");
      if (!allowed.ok()) r.merge(allowed.status());
    }
  }
  // Tip: the profile's unless given.
  job.tip.radius_m = job.profile.tip_radius_m;
  job.tip.half_angle_deg = job.profile.tip_half_angle_rad * 180.0 / 3.14159265358979323846;
  if (const Json* t = r.object("tip", false)) {
    auto tp = physics::TipParams::FromJson(*t, r.path_of("tip"));
    if (!tp.ok())
      r.merge(tp.status());
    else
      job.tip = *tp;
  }
  if (const Json* s = r.object("scan", true)) {
    auto sp = RasterParams::FromJson(*s, r.path_of("scan"));
    if (!sp.ok())
      r.merge(sp.status());
    else
      job.scan = *sp;
  }
  if (const Json* s = r.object("setpoint", true)) {
    JsonReader sr(*s, r.path_of("setpoint"));
    const bool v = sr.has("psd_V"), f = sr.has("force_nN");
    if (v == f) sr.fail("psd_V", "give exactly one of psd_V (deflection signal above the free baseline, V) or force_nN");
    if (v) job.setpoint.value = sr.number("psd_V", 1e-6, 10.0);
    if (f) {
      job.setpoint.is_force = true;
      job.setpoint.value = sr.number("force_nN", 1e-6, 1e5) * 1e-9;
    }
    sr.reject_unknown();
    r.merge(sr.status());
  }
  if (const Json* e = r.object("engage", false)) {
    auto ep = EngageParams::FromJson(*e, r.path_of("engage"));
    if (!ep.ok())
      r.merge(ep.status());
    else
      job.engage = *ep;
  }
  if (const Json* e = r.object("retract", false)) {
    JsonReader rr(*e, r.path_of("retract"));
    job.retract_m = rr.number_or("distance_nm", job.retract_m * 1e9, 1, 1e5) * 1e-9;
    job.retract_speed_m_s = rr.number_or("speed_um_s", job.retract_speed_m_s * 1e6, 1e-3, 1000) * 1e-6;
    rr.reject_unknown();
    r.merge(rr.status());
  }
  if (const Json* c = r.object("controller", true)) {
    JsonReader cr(*c, r.path_of("controller"));
    cr.string("name");
    cr.object("params", false);
    cr.reject_unknown();
    r.merge(cr.status());
    job.controller = *c;
  }
  if (const Json* o = r.object("options", false)) {
    // The three option fields of several shapes are read by hand; the reader sees the rest.
    Json rest = *o;
    for (const char* k : {"creep_compensation", "feedforward", "variable_speed", "image_png"}) rest.erase(k);
    JsonReader orr(rest, r.path_of("options"));
    auto has = [&](const char* k) { return o->contains(k); };
    if (has("creep_compensation")) {
      const Json& cc = (*o)["creep_compensation"];
      if (cc.is_boolean()) {
        if (cc.get<bool>()) orr.fail("creep_compensation", "true needs the identified model: give {\"pole_hz\": [..], \"zero_hz\": [..]}");
      } else if (cc.is_object()) {
        JsonReader cr(cc, orr.path_of("creep_compensation"));
        const bool en = cr.boolean_or("enabled", true);
        cr.numbers_or("pole_hz", 1e-9, 1e6);
        cr.numbers_or("zero_hz", 1e-9, 1e6);
        if (!cc.contains("pole_hz")) cr.fail("pole_hz", "missing (the identified creep model's poles, Hz)");
        if (!cc.contains("zero_hz")) cr.fail("zero_hz", "missing (the identified creep model's zeros, Hz)");
        cr.number_or("rolloff_hz", 1e4, 10, 1e6);
        cr.reject_unknown();
        orr.merge(cr.status());
        job.creep_compensation = en;
        job.creep_params = cc;
        job.creep_params.erase("enabled");
      } else {
        orr.fail("creep_compensation", "expected false or an object");
      }
    }
    if (has("feedforward")) {
      const Json& ff = (*o)["feedforward"];
      if (ff.is_boolean()) {
        job.feedforward = ff.get<bool>();
        job.feedforward_params = Json::object();
      } else if (ff.is_object()) {
        JsonReader fr(ff, orr.path_of("feedforward"));
        job.feedforward = fr.boolean_or("enabled", true);
        fr.number_or("gain", 1, 0, 2);
        fr.choice_or("mirror", "position", {"position", "index"});
        fr.reject_unknown();
        orr.merge(fr.status());
        job.feedforward_params = ff;
        job.feedforward_params.erase("enabled");
      } else {
        orr.fail("feedforward", "expected a boolean or an object");
      }
    }
    if (has("variable_speed")) {
      auto vs = VariableSpeedParams::FromJson((*o)["variable_speed"], orr.path_of("variable_speed"));
      if (!vs.ok())
        orr.merge(vs.status());
      else
        job.scan.variable = *vs;
    }
    if (has("image_png")) {  // the PNG figures' colour map and size (afm/scan/image_png.hpp)
      auto ip = ImagePngOptions::FromJson((*o)["image_png"], orr.path_of("image_png"));
      if (!ip.ok())
        orr.merge(ip.status());
      else
        job.image_png = *ip;
    }
    job.tip_dilation = orr.choice_or("tip_dilation", "none", {"none", "profile", "full"});
    job.record = orr.boolean_or("record", false);
    orr.reject_unknown();
    r.merge(orr.status());
  }
  if (!r.has("seed")) {
    r.fail("seed", "missing (an integer in [0, 2^53])");
  } else {
    const Json& s = j["seed"];
    const double sd = r.number("seed", 0, 9007199254740992.0);
    if (r.ok() && (!s.is_number_integer() || sd != std::floor(sd))) r.fail("seed", "must be an integer in [0, 2^53]");
    if (r.ok()) job.seed = s.get<uint64_t>();
  }
  job.interruption = r.choice_or("interruption", "restart", {"restart", "fail", "resume"});
  if (r.has("auto_tune")) {
    const Json& at = j["auto_tune"];
    if (at.is_boolean()) {
      job.auto_tune.enabled = r.boolean_or("auto_tune", false);
    } else if (at.is_object()) {
      r.object("auto_tune", false);
      JsonReader ar(at, r.path_of("auto_tune"));
      job.auto_tune.enabled = ar.boolean_or("enabled", true);
      job.auto_tune.delta = ar.number_or("delta", 0.4, 0.001, 1.0);
      // The smallest safe set-point of 6.5 (pull-off + 3 noise p-p) lies below the free baseline,
      // where a job's set-point (psd_V > 0 above it) cannot be: it is reported, not applied.
      ar.choice_or("setpoint", "job", {"job"});
      job.auto_tune.tuned_speed = ar.choice_or("speed", "tuned", {"tuned", "job"}) == "tuned";
      job.auto_tune.speed_fraction = ar.number_or("speed_fraction", 0.5, 1e-6, 1.0);
      job.auto_tune.open_loop_frf = ar.choice_or("frf", "closed_loop", {"closed_loop", "open_loop"}) == "open_loop";
      job.auto_tune.air = ar.boolean_or("air", false);
      if (const Json* inj = ar.object("injection", false)) {
        // The closed-loop experiment's defaults (the open-loop one sizes its amplitude itself).
        auto spec = InjectionSpec::FromJson(GainProcedureInjection(*inj), ar.path_of("injection"));
        if (!spec.ok()) {
          ar.merge(spec.status());
        } else if (job.profile.kind == "modal" || job.profile.kind == "physical") {
          const double fs = job.profile.kind == "modal" ? job.profile.modal.sample_rate_hz : job.profile.physical.sample_rate_hz;
          if (auto st = spec->Validate(fs); !st.ok()) ar.merge(st.WithPrefix(r.path_of("auto_tune")));
        }
        job.auto_tune.injection = *inj;
      }
      ar.reject_unknown();
      r.merge(ar.status());
    } else {
      r.fail("auto_tune",
             "expected a boolean or an object {\"delta\", \"speed\", \"speed_fraction\", \"injection\", \"frf\", \"enabled\"}");
    }
    if (job.auto_tune.enabled && job.interruption == "resume")
      r.fail("interruption",
             "\"resume\" is not possible with auto_tune (every attempt tunes again, and its lines would join those of another tuning; "
             "allowed \"restart\", \"fail\")");
  }
  if (job.interruption == "resume" && job.record)
    r.fail("interruption",
           "\"resume\" is not possible with options.record (a recording is one uninterrupted raster; allowed \"restart\", \"fail\")");
  r.reject_unknown();
  if (!r.ok()) return r.status();
  if (job.tip_dilation != "none" && job.scan.angle_deg != 0.0)
    return Status::InvalidArgument(path + ".options.tip_dilation: needs scan.angle_deg = 0");
  AFM_RETURN_IF_ERROR(job.scan.Validate(path + ".scan"));
  return job;
}

Result<Job> Job::Load(const std::string& file) {
  auto j = ReadJsonFile(file);
  if (!j.ok()) return j.status();
  return FromJson(*j, "job");
}

}  // namespace afm::scan
