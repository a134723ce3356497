// afm-tuner's procedures (the request kinds of services/tuner/main.cpp): each runs its experiments
// through afm-plant (PlantRun over DDS, the injection waveform over shared memory) and returns its
// result document or a refusal; the math is in libs (scan, tune, doctor). Included once, by main.cpp.
#pragma once
#include <atomic>
#include <filesystem>
#include <string>
#include <thread>
#include "../common/service.hpp"
#include "afm/core/json_limits.hpp"
#include "afm/core/validate.hpp"
#include "afm/doctor/request.hpp"
#include "afm/recording/recording.hpp"
#include "afm/scan/air_run.hpp"
#include "afm/scan/auto_tune.hpp"
#include "afm/scan/creep_procedure.hpp"
#include "afm/scan/open_loop_frf.hpp"
#include "afm/scan/raoc_procedure.hpp"
#include "afm/scan/tune_request.hpp"
#include "afm/transport/messages.hpp"
#include "afm/tune/curve_file.hpp"
#include "afm/tune/force_curve.hpp"

namespace afm_tuner {

constexpr const char* kSvc = "afm-tuner";

struct PlantPort {
  afm::transport::Writer<afm::msg::PlantRun> run;
  afm::transport::Reader<afm::msg::PlantRunStatus> status;
  std::unique_ptr<afm::transport::ShmInjectionPublisher> injection;  // the injection port's waveform
};

// Loads a recording of this machine; input (non-empty): the column taken as u; nominal (non-null):
// the nominal model instead of the recording's.
inline afm::Result<afm::recording::Recording> Load(const std::string& sidecar, const std::string& input, const afm::Json* nominal) {
  auto j = afm::ReadJsonFile(sidecar);  // a regular file within kFileJsonLimits
  if (!j.ok()) return j.status().WithPrefix("request.recording");
  if (!input.empty()) (*j)["input"] = input;
  if (nominal != nullptr) (*j)["nominal"] = *nominal;
  return afm::recording::ParseRecording(*j, std::filesystem::path(sidecar).parent_path().string(), sidecar);
}

// An injection experiment run and recorded by afm-plant (engage, hold with r[k] added to Vz):
// returns the plant's result ({"recording": sidecar, "sequence", ...}).
// Waits for the end of afm-plant's run id: its result document, or the plant's failure, a
// deadline (limit_s, "what" names the run) or the service's stop.
inline afm::Result<afm::Json> WaitPlantEnd(afm::transport::DdsNode& n, PlantPort& p, const std::string& id, double limit_s,
                                           const char* what) {
  using namespace afm;
  msg::PlantRunStatus st;
  const double t0 = services::NowS();
  Result<Json> out =
      Status::DeadlineExceeded(std::string("afm-plant did not finish the ") + what + " within " + std::to_string(limit_s) + " s");
  for (bool ended = false; !ended && services::NowS() - t0 < limit_s && !services::g_stop.load();) {
    p.status.Wait(std::chrono::milliseconds(100));
    while (p.status.Take(&st)) {
      if (!transport::ForMe(n, st) || st.job_id() != id) continue;
      if (st.state() == msg::PLANT_FAILED) {
        out = Status::Make(transport::CodeOf(st.fault()), "afm-plant: " + st.reason());
        ended = true;
      } else if (st.state() == msg::PLANT_DONE) {
        out = ParseJsonText(st.result_json(), kSequenceResultJsonLimits, "afm-plant result");
        ended = true;
      }
    }
  }
  return out;
}

inline afm::Result<afm::Json> RunExperiment(afm::transport::DdsNode& n, PlantPort& p, const afm::scan::ExperimentFields& x,
                                            const std::string& path, const std::string& id, const afm::PathPolicy& files,
                                            afm::scan::InjectionSpec* spec_out,
                                            afm::msg::PlantRunKind kind = afm::msg::PLANT_RUN_EXPERIMENT) {
  using namespace afm;
  auto plan = scan::ReadExperimentPlan(x, path, files);
  if (!plan.ok()) return plan.status();
  const scan::InjectionSpec* spec = &plan->injection;
  if (spec_out) *spec_out = *spec;
  if (p.run.matched() == 0) return Status::Unavailable("afm-plant is not running");
  // The signal analyser's source (thesis Fig. 4-7) is here: the waveform at the instrument's
  // sample rate, streamed to afm-plant's injection port as InjectionBlocks.
  auto setup = scan::Configure(plan->job);
  if (!setup.ok()) return setup.status();
  const double fs = 1.0 / setup->plant->sample_period_s();
  AFM_RETURN_IF_ERROR(spec->Validate(fs));
  const std::vector<double> wave = scan::InjectionWaveform(*spec, fs);
  auto run = transport::NewMessage<msg::PlantRun>(n);
  run.job_id(id);
  run.kind(kind);
  run.job_json(
      Json{{"job", x.job}, {"injection", x.injection}, {"record_dir", files.write_root + "/recordings"}, {"injection_source", "shm"}}
          .dump());
  run.mode(msg::RUN_CLOCK_DEFAULT);
  std::atomic<bool> stop_stream{false};
  std::thread streamer([&] { p.injection->Stream(id, wave, &stop_stream); });
  p.run.Write(run);
  Result<Json> out = WaitPlantEnd(n, p, id, 120 + 20 * (spec->duration_s + spec->settle_s), "experiment");
  stop_stream.store(true);
  streamer.join();
  return out;
}

inline afm::Result<afm::Json> OpenLoopFrf(afm::transport::DdsNode& n, PlantPort& p, const afm::scan::ExperimentFields& x,
                                          const afm::Json& options, const std::string& id, const afm::PathPolicy& files);

// An injection experiment's record from afm-plant's result ({"recording": sidecar inside the data
// folder, "sequence"}), read back as scan::RunGainProcedure reads its own.
inline afm::Result<afm::scan::ExperimentRecord> ReadPlantExperiment(const afm::Json& res, const afm::PathPolicy& files) {
  using namespace afm;
  auto allowed = files.ResolveFile(res.value("recording", std::string()), "afm-plant result.recording");
  if (!allowed.ok()) return allowed.status();
  auto er = scan::ReadExperimentRecord(*allowed);
  if (!er.ok()) return er.status();
  auto seq = scan::SequenceResult::FromJson(res.contains("sequence") ? res["sequence"] : Json());
  if (!seq.ok()) return seq.status().WithPrefix("afm-plant result.sequence");
  er->sequence = std::move(*seq);
  return er;
}

inline afm::Result<afm::Json> Frf(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                  const afm::PathPolicy& files) {
  using namespace afm;
  bool open_loop = false;
  Json options;
  auto x = scan::ReadFrfRequest(req, &open_loop, &options);
  if (!x.ok()) return x.status();
  if (open_loop) return OpenLoopFrf(n, p, *x, options, id, files);
  scan::InjectionSpec spec;
  auto res = RunExperiment(n, p, *x, "request", id, files, &spec);
  if (!res.ok()) return res.status();
  const std::string sidecar = res->at("recording").get<std::string>();
  auto by_r = Load(sidecar, "r_V", nullptr);
  auto by_vz = Load(sidecar, "vz_V", nullptr);
  if (!by_r.ok()) return by_r.status();
  if (!by_vz.ok()) return by_vz.status();
  scan::ExperimentRecord er;
  er.sample_rate_hz = by_r->sample_rate_hz;
  er.r_V = by_r->u;
  er.psd_V = by_r->y;
  er.vz_V = by_vz->u;
  const scan::MeasuredFrf frf = scan::FrfFromInjection(er, spec.f_min_hz, spec.f_max_hz);
  Json out;
  out["schema"] = "afm-frf/1";
  out["recording"] = sidecar;
  out["samples"] = er.r_V.size();
  out["sample_rate_hz"] = er.sample_rate_hz;
  out["injection"] = x->injection;
  out["engage_dc_gain_V_per_V"] = (*res)["sequence"]["engage"]["dc_gain_V_per_V"];
  out["injection_source"] = res->value("injection_source", std::string());
  out["injection_late_samples"] = res->value("injection_late_samples", uint64_t{0});
  out["frf"] = scan::ToJson(frf);
  return out;
}

// The model doctor on a recording of this machine, or on an experiment recorded first; the
// nominal model is the recording's unless the request gives one.
// TUNE_APPROACH (thesis 6.5 step 2): afm-plant runs one open-loop approach/retract
// (scan/approach_run.hpp) and writes it; the curve is read back from the file and analysed here
// (tune/force_curve.hpp) from the measured control volts and PSD volts only.
inline afm::Result<afm::Json> Approach(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                       const afm::PathPolicy& files) {
  using namespace afm;
  auto job = scan::ReadApproachRequest(req);
  if (!job.ok()) return job.status();
  auto checked = scan::Job::FromJson(*job, "request.job", &files);
  if (!checked.ok()) return checked.status();
  if (p.run.matched() == 0) return Status::Unavailable("afm-plant is not running");
  auto run = transport::NewMessage<msg::PlantRun>(n);
  run.job_id(id);
  run.kind(msg::PLANT_RUN_APPROACH);
  run.job_json(Json{{"job", *job}, {"record_dir", files.write_root + "/recordings"}}.dump());
  run.mode(msg::RUN_CLOCK_DEFAULT);
  p.run.Write(run);
  auto res = WaitPlantEnd(n, p, id, 120, "approach");
  if (!res.ok()) return res.status();
  const std::string csv = res->value("curve", std::string());
  auto allowed = files.ResolveFile(csv, "afm-plant result.curve");  // a file of the data folder
  if (!allowed.ok()) return allowed.status();
  auto curve = tune::ReadForceCurveFile(*allowed);
  if (!curve.ok()) return curve.status();
  auto a = tune::AnalyzeForceCurve(*curve);
  // Stop reasons (the plant has retracted the probe in every case).
  if (!res->value("triggered", false)) {
    if (!a.ok())
      return Status::FailedPrecondition(
          "no contact: the approach reached the end of the Z range (+10 V) without touching the sample; the probe is retracted "
          "(bring the sample closer or lower job.engage.start_gap_nm)");
    return Status::FailedPrecondition("set-point not reached: contact at Vz " + FormatFixed(a->contact_z, 3) +
                                      " V, but the deflection rose only " + FormatFixed(a->rise, 3) +
                                      " V before +10 V; the probe is retracted (lower job.setpoint)");
  }
  if (!a.ok()) return a.status();
  Json out;
  out["schema"] = "afm-approach/1";
  out["curve"] = *allowed;
  out["instrument_s"] = res->value("instrument_s", 0.0);
  out["analysis"] = a->ToJson();
  // The thesis's names (6.5 step 2): DC gain near zero force, pull-off deflection, noise.
  out["dc_gain_V_per_V"] = a->slope;
  out["pull_off_V"] = a->pull_off_y;
  out["noise_pp_V"] = a->noise_pp;
  out["noise_rms_V"] = a->noise_rms;
  out["contact_vz_V"] = a->contact_z;
  return out;
}

// TUNE_GAIN (thesis 6.5 steps 2-5; scan/auto_tune.hpp): the approach (as TUNE_APPROACH), the
// injection experiment (as TUNE_FRF, 12 s by default), then scan::SelectFromMeasurements on what
// was measured, read back from afm-plant's files exactly as scan::RunGainProcedure does in one
// process. With "air": true step 1 runs first (as TUNE_AIR) and gives w_r1; without it w_r1 is
// the in-contact FRF's resonance.
struct OpenLoopMeasurement {
  afm::scan::OpenLoopFrfResult result;
  afm::Json extra;  // curve, recordings, recording (the passing round's), instrument_s, wall_s
};
inline afm::Result<OpenLoopMeasurement> OpenLoopMeasured(afm::transport::DdsNode& n, PlantPort& p, const afm::scan::ExperimentFields& x,
                                                         const afm::Json& options, const std::string& id, const afm::PathPolicy& files);

inline afm::Result<afm::scan::AirProcedureResult> AirMeasured(afm::transport::DdsNode& n, PlantPort& p, afm::scan::ExperimentFields x,
                                                              const std::string& id, const afm::PathPolicy& files);

// GainMeasured: those steps, returning the selection and the report's paths and times (`extra`);
// with "frf": "open_loop" the approach and the open-loop FRF of 6.5 step 3 (OpenLoopMeasured).
struct GainMeasurement {
  afm::scan::GainProcedureResult result;
  afm::Json extra;  // curve, frf.recording, frf.injection, inputs.setpoint, instrument_s, wall_s
};
inline afm::Result<GainMeasurement> GainMeasured(afm::transport::DdsNode& n, PlantPort& p, const afm::scan::GainRequest& g,
                                                 const std::string& id, const afm::PathPolicy& files) {
  using namespace afm;
  auto job = scan::Job::FromJson(g.experiment.job, "request.job", &files);
  if (!job.ok()) return job.status();
  scan::GainProcedureOptions o;
  o.delta = g.delta;
  o.smallest_setpoint = g.smallest_setpoint;
  // Step 1 with "air": true (as TUNE_AIR, plant run <id>-air), its w_r1 for the bisection.
  Json air_report;
  double air_s = 0;
  if (g.air) {
    auto air = AirMeasured(n, p, scan::ExperimentFields{g.experiment.job, Json::object()}, id.substr(0, 58) + "-air", files);
    if (!air.ok()) return air.status().WithPrefix("air");
    o.air_f_r1_hz = air->air.f_r1_hz;
    air_report = air->ToJson();
    air_report.erase("frf");
    air_s = air->instrument_s;
  }
  auto with_air = [&](GainMeasurement m) {
    if (g.air) {
      m.result.air = air_report;
      m.result.instrument_s += air_s;
      m.extra["instrument_s"] = m.extra.value("instrument_s", 0.0) + air_s;
    }
    return m;
  };
  if (g.open_loop_frf) {  // 6.5 step 3 at the set-point (scan::RunGainProcedure's open-loop branch)
    auto ol = OpenLoopMeasured(n, p, g.experiment, g.open_loop_options, id, files);
    if (!ol.ok()) return ol.status();
    auto sel = scan::SelectFromOpenLoop(ol->result, *job, o);
    if (!sel.ok()) return sel.status();
    GainMeasurement m;
    m.result = std::move(*sel);
    m.extra = ol->extra;
    m.extra["frf"] = {{"recording", ol->extra["recording"]}, {"recordings", ol->extra["recordings"]}, {"injection", ol->result.injection}};
    m.extra.erase("recordings");
    m.extra.erase("recording");
    m.extra["inputs"] = {{"setpoint", g.smallest_setpoint ? "smallest" : "job"}};
    return with_air(std::move(m));
  }
  const double t0 = services::NowS();
  auto ap = Approach(n, p, Json{{"job", g.experiment.job}}, id.substr(0, 60) + "-a", files);
  if (!ap.ok()) return ap.status().WithPrefix("approach");
  auto curve = tune::ReadForceCurveFile((*ap)["curve"].get<std::string>());
  if (!curve.ok()) return curve.status();
  auto a = tune::AnalyzeForceCurve(*curve);
  if (!a.ok()) return a.status();
  scan::ExperimentFields x = g.experiment;
  x.injection = scan::GainProcedureInjection(x.injection);
  scan::InjectionSpec spec;
  auto res = RunExperiment(n, p, x, "request", id, files, &spec);
  if (!res.ok()) return res.status().WithPrefix("frf");
  const std::string sidecar = res->at("recording").get<std::string>();
  auto er = ReadPlantExperiment(*res, files);
  if (!er.ok()) return er.status();
  auto sel = scan::SelectFromMeasurements(*a, *er, spec, *job, o);
  if (!sel.ok()) return sel.status();
  GainMeasurement m;
  m.result = std::move(*sel);
  m.extra["curve"] = (*ap)["curve"];
  m.extra["frf"] = {{"recording", sidecar}, {"injection", x.injection}};
  m.extra["inputs"] = {{"setpoint", g.smallest_setpoint ? "smallest" : "job"}};
  m.extra["instrument_s"] = (*ap)["instrument_s"].get<double>() + static_cast<double>(er->sequence.samples) / er->sample_rate_hz;
  m.extra["wall_s"] = services::NowS() - t0;
  return with_air(std::move(m));
}

// TUNE_FRF with "open_loop": true (thesis 6.5 step 3; scan/open_loop_frf.hpp): the approach (as
// TUNE_APPROACH), then rounds of open-loop injection experiments (plant runs <id>-r<k>, the job's
// controller replaced by an I of gain 0 that holds Vz) sized from it, each read back from
// afm-plant's recording and judged by scan::OpenLoopFrfFromApproach exactly as
// scan::RunOpenLoopFrf does in one process (afm-open-loop-frf/1 with the recordings' paths).
inline afm::Result<OpenLoopMeasurement> OpenLoopMeasured(afm::transport::DdsNode& n, PlantPort& p, const afm::scan::ExperimentFields& x,
                                                         const afm::Json& options, const std::string& id, const afm::PathPolicy& files) {
  using namespace afm;
  auto o = scan::OpenLoopFrfOptions::FromJson(options, "request.open_loop_options");
  if (!o.ok()) return o.status();
  if (std::string why; !o->IsValid(&why)) return Status::InvalidArgument("request.open_loop_options." + why);
  auto job = scan::Job::FromJson(x.job, "request.job", &files);
  if (!job.ok()) return job.status();
  const double t0 = services::NowS();
  auto ap = Approach(n, p, Json{{"job", x.job}}, id.substr(0, 60) + "-a", files);
  if (!ap.ok()) return ap.status().WithPrefix("approach");
  auto curve = tune::ReadForceCurveFile((*ap)["curve"].get<std::string>());
  if (!curve.ok()) return curve.status();
  auto a = tune::AnalyzeForceCurve(*curve);
  if (!a.ok()) return a.status();
  Json recordings = Json::array();
  auto run_round = [&](const Json& xjob, const Json& inj, int round) -> Result<scan::ExperimentRecord> {
    scan::InjectionSpec spec;
    auto res = RunExperiment(n, p, {xjob, inj}, "request", id.substr(0, 56) + "-r" + std::to_string(round), files, &spec);
    if (!res.ok()) return res.status();
    auto er = ReadPlantExperiment(*res, files);
    if (er.ok()) recordings.push_back(res->value("recording", std::string()));
    return er;
  };
  auto r = scan::OpenLoopFrfFromApproach(*a, (*ap)["instrument_s"].get<double>(), *job, x.injection, *o, run_round);
  if (!r.ok()) return r.status();
  OpenLoopMeasurement m;
  m.result = std::move(*r);
  m.extra["curve"] = (*ap)["curve"];
  m.extra["recordings"] = recordings;
  m.extra["recording"] = recordings.empty() ? Json("") : recordings.back();
  m.extra["instrument_s"] = m.result.instrument_s;
  m.extra["wall_s"] = services::NowS() - t0;
  return m;
}

inline afm::Result<afm::Json> OpenLoopFrf(afm::transport::DdsNode& n, PlantPort& p, const afm::scan::ExperimentFields& x,
                                          const afm::Json& options, const std::string& id, const afm::PathPolicy& files) {
  auto m = OpenLoopMeasured(n, p, x, options, id, files);
  if (!m.ok()) return m.status();
  afm::Json out = m->result.ToJson();
  out.merge_patch(m->extra);
  return out;
}

inline afm::Result<afm::Json> Gain(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                   const afm::PathPolicy& files) {
  auto g = afm::scan::ReadGainRequest(req);
  if (!g.ok()) return g.status();
  auto m = GainMeasured(n, p, *g, id, files);
  if (!m.ok()) return m.status();
  afm::Json out = m->result.ToJson();
  out.merge_patch(m->extra);
  return out;
}

// TUNE_RAOC (thesis 6.9.1; scan/raoc_procedure.hpp): TUNE_GAIN's measurements, then
// scan::RaocFromMeasurements - the pair with its dampings, the RAOC's parameters and bounds, the
// frozen loop's margin, the speed and the smallest set-point (afm-raoc/1).
inline afm::Result<afm::Json> Raoc(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                   const afm::PathPolicy& files) {
  auto g = afm::scan::ReadRaocRequest(req);
  if (!g.ok()) return g.status();
  auto m = GainMeasured(n, p, *g, id, files);
  if (!m.ok()) return m.status();
  afm::scan::RaocProcedureOptions o;
  o.min_gain_margin_db = g->min_gain_margin_db;
  auto r = afm::scan::RaocFromMeasurements(m->result, o);
  if (!r.ok()) return r.status();
  afm::Json out = r->ToJson();
  out["measured"].merge_patch(m->extra);
  out["instrument_s"] = m->extra["instrument_s"];
  out["wall_s"] = m->extra["wall_s"];
  return out;
}

// TUNE_AIR (thesis 6.5 step 1; scan/air_run.hpp): afm-plant holds the probe retracted at the
// job's engage start and adds the waveform streamed from here to Vz (PLANT_RUN_AIR, no controller
// armed); the recording is read back and analysed here exactly as scan::RunAirProcedure does.
inline afm::Result<afm::scan::AirProcedureResult> AirMeasured(afm::transport::DdsNode& n, PlantPort& p, afm::scan::ExperimentFields x,
                                                              const std::string& id, const afm::PathPolicy& files) {
  using namespace afm;
  x.injection = scan::AirProcedureInjection(x.injection);
  scan::InjectionSpec spec;
  auto res = RunExperiment(n, p, x, "request", id, files, &spec, msg::PLANT_RUN_AIR);
  if (!res.ok()) return res.status();
  auto allowed = files.ResolveFile(res->value("recording", std::string()), "afm-plant result.recording");
  if (!allowed.ok()) return allowed.status();
  auto a = scan::AnalyzeAirRun(*allowed, *res, spec);
  if (!a.ok()) return a.status();
  a->injection = x.injection;
  return a;
}

inline afm::Result<afm::Json> Air(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                  const afm::PathPolicy& files) {
  auto x = afm::scan::ReadFrfRequest(req);  // {"job", "injection"?}, as TUNE_FRF
  if (!x.ok()) return x.status();
  const double t0 = afm::services::NowS();
  auto a = AirMeasured(n, p, *x, id, files);
  if (!a.ok()) return a.status();
  afm::Json out = a->ToJson();
  out["wall_s"] = afm::services::NowS() - t0;
  return out;
}

// TUNE_CREEP (thesis 5.2.3; scan/creep_procedure.hpp): the approach (as TUNE_APPROACH, plant run
// <id>-a), the drift out of contact (PLANT_RUN_AIR, <id>-drift) and the step in contact
// (PLANT_RUN_EXPERIMENT, <id>-step), each read back from afm-plant's recording and judged by
// scan::CreepFromApproach exactly as scan::RunCreepProcedure does in one process (afm-creep/1
// with the recordings' paths and the job with the filter, "job_with_creep_compensation").
inline afm::Result<afm::Json> Creep(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                    const afm::PathPolicy& files) {
  using namespace afm;
  auto c = scan::ReadCreepRequest(req);
  if (!c.ok()) return c.status();
  auto o = scan::CreepProcedureOptions::FromJson(c->options, "request.options");
  if (!o.ok()) return o.status();
  auto job = scan::Job::FromJson(c->job, "request.job", &files);
  if (!job.ok()) return job.status();
  const double t0 = services::NowS();
  auto ap = Approach(n, p, Json{{"job", c->job}}, id.substr(0, 60) + "-a", files);
  if (!ap.ok()) return ap.status().WithPrefix("approach");
  auto curve = tune::ReadForceCurveFile((*ap)["curve"].get<std::string>());
  if (!curve.ok()) return curve.status();
  auto a = tune::AnalyzeForceCurve(*curve);
  if (!a.ok()) return a.status();
  Json recordings = Json::object();
  auto run = [&](const Json& xjob, const Json& inj, const std::string& name) -> Result<scan::CreepRecord> {
    const bool air = name == "drift";
    auto res = RunExperiment(n, p, {xjob, inj}, "request", id.substr(0, 56) + "-" + name, files, nullptr,
                             air ? msg::PLANT_RUN_AIR : msg::PLANT_RUN_EXPERIMENT);
    if (!res.ok()) return res.status();
    scan::CreepRecord out;
    if (air) {
      auto allowed = files.ResolveFile(res->value("recording", std::string()), "afm-plant result.recording");
      if (!allowed.ok()) return allowed.status();
      auto er = scan::ReadExperimentRecord(*allowed);
      if (!er.ok()) return er.status();
      out.rec = std::move(*er);
      out.seconds = res->value("instrument_s", 0.0);
    } else {
      auto er = ReadPlantExperiment(*res, files);
      if (!er.ok()) return er.status();
      out.rec = std::move(*er);
      out.seconds = static_cast<double>(out.rec.sequence.samples) / (out.rec.sample_rate_hz * inj.value("record_block", 1));
    }
    recordings[name] = res->value("recording", std::string());
    return out;
  };
  auto r = scan::CreepFromApproach(*a, (*ap)["instrument_s"].get<double>(), *job, *o, run);
  if (!r.ok()) return r.status();
  Json out = r->ToJson(o->rolloff_hz);
  out["curve"] = (*ap)["curve"];
  out["recordings"] = recordings;
  out["job_with_creep_compensation"] = scan::JobWithCreepCompensation(c->job, *r, o->rolloff_hz);
  out["wall_s"] = services::NowS() - t0;
  return out;
}

inline afm::Result<afm::Json> Doctor(afm::transport::DdsNode& n, PlantPort& p, const afm::Json& req, const std::string& id,
                                     const afm::PathPolicy& files) {
  using namespace afm;
  auto d = doctor::ReadDoctorRequest(req, files);
  if (!d.ok()) return d.status();
  std::string rec_path = d->recording;
  if (d->experiment) {
    auto res = RunExperiment(n, p, {d->experiment_job, d->experiment_injection}, "request.experiment", id, files, nullptr);
    if (!res.ok()) return res.status();
    rec_path = res->at("recording").get<std::string>();
    auto allowed = files.ResolveFile(rec_path, "request.recording");  // a recording of an allowed folder
    if (!allowed.ok()) return allowed.status();
  }
  auto rec = Load(rec_path, "", d->has_nominal ? &d->nominal : nullptr);
  if (!rec.ok()) return rec.status();
  auto rep = doctor::Diagnose(*rec, d->options);
  if (!rep.ok()) return rep.status();
  Json out = rep->ToJson();
  out["recording"] = rec_path;
  return out;
}

}  // namespace afm_tuner
