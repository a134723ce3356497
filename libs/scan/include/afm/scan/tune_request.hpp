// afm-tuner's TuneRequest as decisions (no messages, no plant): the request's fields as a plain
// struct; the envelope (request id, kind, document bounds), the FRF request's shape and the
// experiment (job and injection) both kinds may ask afm-plant to run. The doctor's part of a
// request is doctor/request.hpp. afm-tuner (services/tuner) answers every refusal as
// TuneResult {ok false, reason}.
#pragma once
#include <cstdint>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/core/status.hpp"
#include "afm/scan/experiment.hpp"
#include "afm/scan/job.hpp"

namespace afm::scan {

// TuneKind of idl/afm.idl: 0 TUNE_DOCTOR, 1 TUNE_FRF, 2 TUNE_APPROACH, 3 TUNE_GAIN, 4 TUNE_RAOC, 5 TUNE_AIR,
// 6 TUNE_CREEP.
inline constexpr uint32_t kTuneDoctor = 0;
inline constexpr uint32_t kTuneFrf = 1;
inline constexpr uint32_t kTuneApproach = 2;
inline constexpr uint32_t kTuneGain = 3;
inline constexpr uint32_t kTuneRaoc = 4;
inline constexpr uint32_t kTuneAir = 5;
inline constexpr uint32_t kTuneCreep = 6;

struct TuneRequestFields {
  std::string request_id;  // names the recording's folder <data>/recordings/<request_id>/
  uint32_t kind = kTuneDoctor;
  std::string request_json;
};

// The request's document, or the refusal in this order: an unsafe request id ("request_id: ..."),
// a document over 1 MiB / depth 64 or not JSON (kinds doctor and frf), an unknown kind
// ("kind: N (supported: TUNE_DOCTOR, TUNE_FRF, TUNE_APPROACH, TUNE_GAIN, TUNE_RAOC, TUNE_AIR, TUNE_CREEP)").
Result<Json> ReadTuneEnvelope(const TuneRequestFields& f);

// What afm-plant is asked to run: the job and the injection as given (the plant reads them again).
struct ExperimentFields {
  Json job;
  Json injection = Json::object();
};
// TUNE_FRF's document {"job": afm-job/1, "injection"?: InjectionSpec, "open_loop"?: bool,
// "open_loop_options"?: object (scan/open_loop_frf.hpp OpenLoopFrfOptions, read by its FromJson)};
// unknown fields refused. open_loop null (TUNE_AIR's document): the last two are unknown fields.
Result<ExperimentFields> ReadFrfRequest(const Json& req, bool* open_loop = nullptr, Json* open_loop_options = nullptr);

// TUNE_APPROACH's document {"job": afm-job/1}; unknown fields refused. The job, as given.
Result<Json> ReadApproachRequest(const Json& req);

// TUNE_GAIN's document {"job", "injection"?, "delta"? (0.001-1, default 0.4), "setpoint"?:
// "job" (default: the job's set-point) | "smallest" (pull-off + 3 noise p-p), "frf"?:
// "closed_loop" (default) | "open_loop", "open_loop_options"? (only with "open_loop")}.
struct GainRequest {
  ExperimentFields experiment;
  double delta = 0.4;
  bool smallest_setpoint = false;
  double min_gain_margin_db = 6.0;          // TUNE_RAOC only
  bool open_loop_frf = false;               // "frf": "closed_loop" (default) | "open_loop" (6.5 step 3 at the set-point)
  Json open_loop_options = Json::object();  // "open_loop_options" (with "frf": "open_loop"; OpenLoopFrfOptions::FromJson)
  bool air = false;                         // "air": true: 6.5 step 1 first, its w_r1 for the bisection (auto_tune.hpp)
};
Result<GainRequest> ReadGainRequest(const Json& req);
// TUNE_RAOC's document: TUNE_GAIN's (its measurements) and "min_gain_margin_db"? ([0, 40] dB,
// default 6: the frozen-estimate loop's required gain margin, scan/raoc_procedure.hpp).
Result<GainRequest> ReadRaocRequest(const Json& req);

// TUNE_CREEP's document {"job": afm-job/1, "options"?: object (scan/creep_procedure.hpp
// CreepProcedureOptions, read by its FromJson)}; unknown fields refused.
struct CreepRequest {
  Json job;
  Json options = Json::object();
};
Result<CreepRequest> ReadCreepRequest(const Json& req);

// The experiment checked before afm-plant is asked: the job (its names through files) and the
// injection spec; path names the fields ("request", "request.experiment").
struct ExperimentPlan {
  Job job;
  InjectionSpec injection;
};
Result<ExperimentPlan> ReadExperimentPlan(const ExperimentFields& x, const std::string& path, const PathPolicy& files);

}  // namespace afm::scan
