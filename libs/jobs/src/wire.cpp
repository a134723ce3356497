#include "afm/jobs/wire.hpp"

#include <iterator>

namespace afm::jobs {
namespace {

template <class E, size_t N>
bool Lookup(const char* const (&names)[N], const std::string& name, E* out) {
  for (size_t i = 0; i < N; ++i)
    if (name == names[i]) {
      *out = static_cast<E>(i);
      return true;
    }
  return false;
}

// Indexed by the enums' values (state.hpp).
constexpr const char* kJobStates[] = {"queued", "engaging", "scanning", "retracting", "done", "failed", "cancelled", "unknown"};
constexpr const char* kFaults[] = {"",
                                   "plant_absent",
                                   "plant_silent",
                                   "plant_stopped",
                                   "plant_restarted",
                                   "record_block_lost",
                                   "controller_unarmed",
                                   "controller_unsubscribed",
                                   "controller_lost",
                                   "plan_lost",
                                   "planner_rejected",
                                   "injection_lost",
                                   "storage",
                                   "scan_restarted",
                                   "record_stalled"};
constexpr const char* kRefusals[] = {"", "invalid_job", "limit", "queue_full", "duplicate_id", "unsafe_id", "store", "schema"};
static_assert(std::size(kRefusals) == static_cast<size_t>(Refusal::kSchema) + 1);
static_assert(std::size(kJobStates) == static_cast<size_t>(JobState::kUnknown) + 1);
static_assert(std::size(kFaults) == static_cast<size_t>(Fault::kRecordStalled) + 1);

}  // namespace

const char* ToWire(JobState s) { return kJobStates[static_cast<size_t>(s)]; }
const char* ToWire(Fault f) { return kFaults[static_cast<size_t>(f)]; }
const char* ToWire(Refusal r) { return kRefusals[static_cast<size_t>(r)]; }
bool FromWire(const std::string& name, JobState* out) { return Lookup(kJobStates, name, out); }
bool FromWire(const std::string& name, Fault* out) { return !name.empty() && Lookup(kFaults, name, out); }

}  // namespace afm::jobs
