// The transport boundary of the job library (libs/jobs knows no DDS types): its enums
// (jobs/state.hpp) to and from the IDL enums (idl/afm.idl, schema kSchemaVersion).
#pragma once
#include "afm/jobs/state.hpp"
#include "afm/transport/dds.hpp"

namespace afm::services {

// A job's state on the wire (JobStatus.state, JobResult.state).
inline msg::JobState WireStateOf(jobs::JobState s) {
  switch (s) {
    case jobs::JobState::kQueued:
      return msg::JOB_QUEUED;
    case jobs::JobState::kEngaging:
      return msg::JOB_ENGAGING;
    case jobs::JobState::kScanning:
      return msg::JOB_SCANNING;
    case jobs::JobState::kRetracting:
      return msg::JOB_RETRACTING;
    case jobs::JobState::kDone:
      return msg::JOB_DONE;
    case jobs::JobState::kFailed:
      return msg::JOB_FAILED;
    case jobs::JobState::kCancelled:
      return msg::JOB_CANCELLED;
    case jobs::JobState::kUnknown:
      return msg::JOB_UNKNOWN;
  }
  return msg::JOB_UNKNOWN;
}

// Why a submission was refused, on the wire (JobAck.refusal).
inline msg::JobRefusal WireRefusalOf(jobs::Refusal r) {
  switch (r) {
    case jobs::Refusal::kNone:
      return msg::REFUSAL_NONE;
    case jobs::Refusal::kInvalidJob:
      return msg::REFUSAL_INVALID_JOB;
    case jobs::Refusal::kLimit:
      return msg::REFUSAL_LIMIT;
    case jobs::Refusal::kQueueFull:
      return msg::REFUSAL_QUEUE_FULL;
    case jobs::Refusal::kDuplicateId:
      return msg::REFUSAL_DUPLICATE_ID;
    case jobs::Refusal::kUnsafeId:
      return msg::REFUSAL_UNSAFE_ID;
    case jobs::Refusal::kStore:
      return msg::REFUSAL_STORE;
    case jobs::Refusal::kSchema:
      return msg::REFUSAL_SCHEMA;
  }
  return msg::REFUSAL_INVALID_JOB;
}

// The plant-run states an attempt acts on (false: none of them, e.g. PLANT_ACCEPTED: ignored).
inline bool PlantStateOf(msg::PlantRunState s, jobs::PlantRunState* out) {
  switch (s) {
    case msg::PLANT_ENGAGING:
      *out = jobs::PlantRunState::kEngaging;
      return true;
    case msg::PLANT_DONE:
      *out = jobs::PlantRunState::kDone;
      return true;
    case msg::PLANT_FAILED:
      *out = jobs::PlantRunState::kFailed;
      return true;
    default:
      return false;
  }
}

// The job library's fault of a failed plant run: the faults of the instrument (a peer or a
// transport lost; transport::CodeOf gives kUnavailable for exactly these) interrupt the attempt,
// the others (refused request or controller spec, cancelled, internal) are the job's: kNone.
inline jobs::Fault JobFaultOf(msg::Fault f) {
  switch (f) {
    case msg::FAULT_CONTROLLER_ABSENT:
      return jobs::Fault::kControllerUnarmed;
    case msg::FAULT_CONTROLLER_UNSUBSCRIBED:
      return jobs::Fault::kControllerUnsubscribed;
    case msg::FAULT_CONTROLLER_SILENT:
      return jobs::Fault::kControllerLost;
    case msg::FAULT_PLAN_LOST:
      return jobs::Fault::kPlanLost;
    case msg::FAULT_INJECTION_LOST:
      return jobs::Fault::kInjectionLost;
    case msg::FAULT_PLANT_STOPPING:
      return jobs::Fault::kPlantStopped;
    case msg::FAULT_RECORD_STALLED:
      return jobs::Fault::kRecordStalled;
    default:
      return jobs::Fault::kNone;
  }
}

}  // namespace afm::services
