// The enums of idl/afm.idl (schema 4) by name, and what a receiver concludes from a fault.
// Names are the lower-case words people and JSON documents use ("queued", "lockstep", ...): the
// CLI prints them, afm-scan's job list (JobList.jobs_json) and persisted queue carry them.
#pragma once
#include <string>

#include "afm/core/status.hpp"
#include "afmPubSubTypes.h"

namespace afm::transport {

const char* ToString(msg::ServiceState v);   // idle, busy, fault
const char* ToString(msg::JobState v);       // queued, engaging, scanning, retracting, done, failed, cancelled, unknown
const char* ToString(msg::JobQueryWhat v);   // status, result
const char* ToString(msg::PlantRunKind v);   // job, experiment
const char* ToString(msg::RunClock v);       // default, lockstep, realtime
const char* ToString(msg::PlantRunState v);  // accepted, engaging, scanning, retracting, done, failed
const char* ToString(msg::Fault v);          // none, invalid_request, controller_refused, ...
const char* ToString(msg::TuneKind v);       // doctor, frf
// A job state no later state follows: done, failed, cancelled.
inline bool IsFinal(msg::JobState s) { return s == msg::JOB_DONE || s == msg::JOB_FAILED || s == msg::JOB_CANCELLED; }
const char* ToString(msg::JobRefusal v);  // none, invalid_job, limit, queue_full, duplicate_id, unsafe_id, store, schema

// The enumerator named s (one of the names above); false (out unchanged) for any other text.
bool Parse(const std::string& s, msg::ServiceState* out);
bool Parse(const std::string& s, msg::JobState* out);
bool Parse(const std::string& s, msg::JobQueryWhat* out);
bool Parse(const std::string& s, msg::PlantRunKind* out);
bool Parse(const std::string& s, msg::RunClock* out);
bool Parse(const std::string& s, msg::PlantRunState* out);
bool Parse(const std::string& s, msg::Fault* out);
bool Parse(const std::string& s, msg::TuneKind* out);
bool Parse(const std::string& s, msg::JobRefusal* out);

// The StatusCode of a failed run's fault: kUnavailable for a fault of the instrument (a peer or a
// transport lost: the controller absent, unsubscribed or silent, a lost plan or injection block;
// the job runs again), kInvalidArgument for a refused request (job, controller spec),
// kCancelled, kInternal; kOk for FAULT_NONE.
StatusCode CodeOf(msg::Fault f);

}  // namespace afm::transport
