// The doctor's part of afm-tuner's TuneRequest (kind TUNE_DOCTOR) as a decision, before anything
// runs: request_json {"recording": sidecar path | "experiment": {"job", "injection"?},
// "nominal"?: nominal model, "options"?: Options::FromJson}. Exactly one of recording and
// experiment; a given recording must be a file the instrument allows (PathPolicy). The
// experiment's job and injection are checked by scan::ReadExperimentPlan (scan/tune_request.hpp)
// when afm-plant is asked to record it; that recording's path is then checked like a given one.
#pragma once
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/core/status.hpp"
#include "afm/doctor/doctor.hpp"

namespace afm::doctor {

struct DoctorRequest {
  std::string recording;  // the given sidecar's path (as given; empty: an experiment is recorded first)
  bool experiment = false;
  Json experiment_job;                         // experiment: the afm-job/1 document
  Json experiment_injection = Json::object();  // experiment: the injection spec (default {})
  bool has_nominal = false;
  Json nominal;     // has_nominal: replaces the recording's nominal
  Options options;  // validated
};

// Refusals name the field ("request.options.min_z: ...", "request.recording: ...").
Result<DoctorRequest> ReadDoctorRequest(const Json& req, const PathPolicy& files);

}  // namespace afm::doctor
