#include "afm/transport/messages.hpp"

#include <cstddef>

namespace afm::transport {
namespace {

// Names indexed by the enumerator's value (the IDL order).
constexpr const char* kServiceState[] = {"idle", "busy", "fault"};
constexpr const char* kJobState[] = {"queued", "engaging", "scanning", "retracting", "done", "failed", "cancelled", "unknown"};
constexpr const char* kJobQueryWhat[] = {"status", "result"};
constexpr const char* kPlantRunKind[] = {"job", "experiment", "approach", "air"};
constexpr const char* kRunClock[] = {"default", "lockstep", "realtime"};
constexpr const char* kPlantRunState[] = {"accepted", "engaging", "scanning", "retracting", "done", "failed"};
constexpr const char* kFault[] = {"none",
                                  "invalid_request",
                                  "controller_refused",
                                  "controller_absent",
                                  "controller_unsubscribed",
                                  "controller_silent",
                                  "plan_lost",
                                  "injection_lost",
                                  "cancelled",
                                  "internal",
                                  "queue_full",
                                  "plant_stopping",
                                  "record_stalled"};
constexpr const char* kJobRefusal[] = {"none", "invalid_job", "limit", "queue_full", "duplicate_id", "unsafe_id", "store", "schema"};
constexpr const char* kTuneKind[] = {"doctor", "frf", "approach", "gain", "raoc", "air", "creep"};

static_assert(sizeof(kJobState) / sizeof(*kJobState) == msg::JOB_UNKNOWN + 1u, "JobState names");
static_assert(sizeof(kPlantRunState) / sizeof(*kPlantRunState) == msg::PLANT_FAILED + 1u, "PlantRunState names");
static_assert(sizeof(kFault) / sizeof(*kFault) == msg::FAULT_RECORD_STALLED + 1u, "Fault names");
static_assert(sizeof(kJobRefusal) / sizeof(*kJobRefusal) == msg::REFUSAL_SCHEMA + 1u, "JobRefusal names");
static_assert(sizeof(kRunClock) / sizeof(*kRunClock) == msg::RUN_CLOCK_REALTIME + 1u, "RunClock names");
static_assert(sizeof(kPlantRunKind) / sizeof(*kPlantRunKind) == msg::PLANT_RUN_AIR + 1u, "PlantRunKind names");
static_assert(sizeof(kTuneKind) / sizeof(*kTuneKind) == msg::TUNE_CREEP + 1u, "TuneKind names");

template <std::size_t N>
const char* Name(const char* const (&names)[N], unsigned v) {
  return v < N ? names[v] : "invalid";
}
template <class E, std::size_t N>
bool Find(const char* const (&names)[N], const std::string& s, E* out) {
  for (std::size_t i = 0; i < N; ++i)
    if (s == names[i]) {
      *out = static_cast<E>(i);
      return true;
    }
  return false;
}

}  // namespace

const char* ToString(msg::ServiceState v) { return Name(kServiceState, v); }
const char* ToString(msg::JobState v) { return Name(kJobState, v); }
const char* ToString(msg::JobQueryWhat v) { return Name(kJobQueryWhat, v); }
const char* ToString(msg::PlantRunKind v) { return Name(kPlantRunKind, v); }
const char* ToString(msg::RunClock v) { return Name(kRunClock, v); }
const char* ToString(msg::PlantRunState v) { return Name(kPlantRunState, v); }
const char* ToString(msg::Fault v) { return Name(kFault, v); }
const char* ToString(msg::TuneKind v) { return Name(kTuneKind, v); }
const char* ToString(msg::JobRefusal v) { return Name(kJobRefusal, v); }

bool Parse(const std::string& s, msg::ServiceState* out) { return Find(kServiceState, s, out); }
bool Parse(const std::string& s, msg::JobState* out) { return Find(kJobState, s, out); }
bool Parse(const std::string& s, msg::JobQueryWhat* out) { return Find(kJobQueryWhat, s, out); }
bool Parse(const std::string& s, msg::PlantRunKind* out) { return Find(kPlantRunKind, s, out); }
bool Parse(const std::string& s, msg::RunClock* out) { return Find(kRunClock, s, out); }
bool Parse(const std::string& s, msg::PlantRunState* out) { return Find(kPlantRunState, s, out); }
bool Parse(const std::string& s, msg::Fault* out) { return Find(kFault, s, out); }
bool Parse(const std::string& s, msg::TuneKind* out) { return Find(kTuneKind, s, out); }
bool Parse(const std::string& s, msg::JobRefusal* out) { return Find(kJobRefusal, s, out); }

StatusCode CodeOf(msg::Fault f) {
  switch (f) {
    case msg::FAULT_NONE:
      return StatusCode::kOk;
    case msg::FAULT_INVALID_REQUEST:
      return StatusCode::kInvalidArgument;
    case msg::FAULT_CONTROLLER_REFUSED:
      return StatusCode::kInvalidArgument;
    case msg::FAULT_CONTROLLER_ABSENT:
    case msg::FAULT_CONTROLLER_UNSUBSCRIBED:
    case msg::FAULT_CONTROLLER_SILENT:
    case msg::FAULT_PLAN_LOST:
    case msg::FAULT_INJECTION_LOST:
    case msg::FAULT_PLANT_STOPPING:
    case msg::FAULT_RECORD_STALLED:
      return StatusCode::kUnavailable;
    case msg::FAULT_CANCELLED:
      return StatusCode::kCancelled;
    case msg::FAULT_INTERNAL:
      return StatusCode::kInternal;
    case msg::FAULT_QUEUE_FULL:
      return StatusCode::kResourceExhausted;
  }
  return StatusCode::kInternal;
}

}  // namespace afm::transport
