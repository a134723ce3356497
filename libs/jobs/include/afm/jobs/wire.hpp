// The names of the job states and faults in JSON documents: the job list (JobList.jobs_json), the
// journal's status files, interruption records and logs. The one place that maps the enums of
// state.hpp to text; the messages themselves carry IDL enums (mapped in services/scan/endpoints.hpp).
#pragma once
#include <string>

#include "afm/jobs/state.hpp"

namespace afm::jobs {

const char* ToWire(JobState s);  // "queued", "engaging", ..., "unknown"
const char* ToWire(Fault f);     // "" for kNone, else e.g. "controller_lost"
const char* ToWire(Refusal r);   // "" for kNone, else "invalid_job", "limit", "queue_full", ...
// False (and *out unchanged) for a name that is not one of the above.
bool FromWire(const std::string& name, JobState* out);
bool FromWire(const std::string& name, Fault* out);

}  // namespace afm::jobs
