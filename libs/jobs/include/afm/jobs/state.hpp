// States of a job and reasons of a fault, as C++ enums (no DDS types: libs/ include no Fast DDS).
// Their names in JSON documents (the job list, the journal, logs) are given by wire.hpp only; the
// IDL enums of the messages (JobStatus.state, JobResult.state, PlantRunStatus.state and .fault)
// are mapped to and from these at afm-scan's transport boundary (services/scan/endpoints.hpp).
#pragma once
#include <cstdint>

namespace afm::jobs {

// A job's life: kQueued -> kEngaging -> kScanning -> kRetracting -> one of the final states
// kDone, kFailed, kCancelled. A job interrupted by the instrument goes back to kQueued while it
// waits to run again (RetryPolicy). kUnknown: no such job on this instrument (query answers).
enum class JobState : uint8_t { kQueued, kEngaging, kScanning, kRetracting, kDone, kFailed, kCancelled, kUnknown };
inline bool IsFinal(JobState s) { return s == JobState::kDone || s == JobState::kFailed || s == JobState::kCancelled; }

// A plant run's state as afm-plant reports it (PlantRunStatus).
enum class PlantRunState : uint8_t { kEngaging, kDone, kFailed };

// Why an attempt of a job ended without its result, when the instrument (not the job) is the
// cause: the attempt is repeated (RetryPolicy). kNone: the job itself failed (bad job, refused
// controller spec, ...) or nothing failed.
enum class Fault : uint8_t {
  kNone,
  kPlantAbsent,             // afm-plant has no PlantRun reader (not running)
  kPlantSilent,             // no status, record block or progress (heartbeat) from afm-plant for plant_silence_s
  kPlantStopped,            // afm-plant's heartbeat stopped during the run
  kPlantRestarted,          // afm-plant's heartbeat came from a new pid during the run
  kRecordBlockLost,         // a gap in the RecordBlock sequence
  kControllerUnarmed,       // no controller answered ControllerArm in time
  kControllerUnsubscribed,  // armed, but no controller subscribes to the sensor frames
  kControllerLost,          // the controller fell silent during the run (Z retracted)
  kPlanLost,                // a line plan was lost or late at the plant (Z retracted)
  kPlannerRejected,         // afm-scan could not plan the raster from the measured calibration
  kInjectionLost,           // an injection block was lost or late at the plant (experiments)
  kStorage,                 // the data folder refused a write (disk full, unwritable folder)
  kScanRestarted,           // afm-scan itself stopped during the attempt (found in the journal at start)
  kRecordStalled,           // afm-plant stopped the run: afm-scan took no record blocks (Z retracted)
};
inline bool IsInstrumentFault(Fault f) { return f != Fault::kNone; }

// Why a submission was refused (JobAck.refusal), beside the human-readable reason.
enum class Refusal : uint8_t {
  kNone,         // accepted
  kInvalidJob,   // the document is not an acceptable afm-job/1 job (reason names the field)
  kLimit,        // the job exceeds a ceiling (size, depth, samples, duration, memory, disk)
  kQueueFull,    // the queue holds queue_capacity unfinished jobs
  kDuplicateId,  // the job id was already used on this instrument
  kUnsafeId,     // the job id cannot be a file name (IsSafeJobId), or the client id is not one (IsValidClientId)
  kStore,        // the store cannot persist the job
  kSchema,       // the message is of another schema version
};

}  // namespace afm::jobs
