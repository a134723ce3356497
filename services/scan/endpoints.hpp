// afm-scan's DDS and shared-memory endpoints, and the messages it builds from the job library's
// records (jobs::JobRecord -> JobStatus / JobResult). The transport boundary of the job library:
// the only place that maps its enums (jobs/state.hpp) to and from the IDL enums (idl/afm.idl,
// schema 2); libs/jobs knows no DDS types.
#pragma once
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "../common/service.hpp"
#include "afm/jobs/attempt.hpp"
#include "afm/jobs/state.hpp"
#include "afm/jobs/store.hpp"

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
    default:
      return jobs::Fault::kNone;
  }
}

// A plant status of this instrument for the attempt's run, given to the attempt.
inline void DeliverPlantStatus(const transport::DdsNode& n, const msg::PlantRunStatus& ps, const std::string& run_id, jobs::Attempt* a,
                               double now_s) {
  jobs::PlantRunState st;
  if (transport::ForMe(n, ps) && ps.job_id() == run_id && PlantStateOf(ps.state(), &st))
    a->OnPlantStatus(st, JobFaultOf(ps.fault()), ps.reason(), ps.result_json(), now_s);
}

struct ScanEndpoints {
  transport::Reader<msg::JobSubmit> submit;
  transport::Reader<msg::JobCancel> cancel;
  transport::Reader<msg::JobQuery> query;
  transport::Reader<msg::PlantRunStatus> plant_status;
  transport::Writer<msg::JobAck> ack;
  transport::Writer<msg::JobStatus> status;
  transport::Writer<msg::ImageLine> line;
  transport::Writer<msg::JobResult> result;
  transport::Writer<msg::JobList> list;
  transport::Writer<msg::PlantRun> plant_run;
  transport::Writer<msg::PlantCancel> plant_cancel;
  std::unique_ptr<transport::ShmRecordSubscriber> records;
  std::unique_ptr<transport::ShmPlanPublisher> plans;

  Status Create(transport::DdsNode& n) {
    using namespace transport;
#define AFM_MAKE(var, kind, T, topic)       \
  {                                         \
    auto r = n.kind<msg::T>(topics::topic); \
    if (!r.ok()) return r.status();         \
    var = *r;                               \
  }
    AFM_MAKE(submit, MakeReader, JobSubmit, kJobSubmit)
    AFM_MAKE(cancel, MakeReader, JobCancel, kJobCancel)
    AFM_MAKE(query, MakeReader, JobQuery, kJobQuery)
    AFM_MAKE(plant_status, MakeReader, PlantRunStatus, kPlantRunStatus)
    AFM_MAKE(ack, MakeWriter, JobAck, kJobAck)
    AFM_MAKE(status, MakeWriter, JobStatus, kJobStatus)
    AFM_MAKE(line, MakeWriter, ImageLine, kImageLine)
    AFM_MAKE(result, MakeWriter, JobResult, kJobResult)
    AFM_MAKE(list, MakeWriter, JobList, kJobList)
    AFM_MAKE(plant_run, MakeWriter, PlantRun, kPlantRun)
    AFM_MAKE(plant_cancel, MakeWriter, PlantCancel, kPlantCancel)
#undef AFM_MAKE
    auto sub = ShmRecordSubscriber::Create(n.instrument());
    if (!sub.ok()) return sub.status();
    records = std::move(*sub);
    auto pp = ShmPlanPublisher::Create(n.instrument());
    if (!pp.ok()) return pp.status();
    plans = std::move(*pp);
    return Status::Ok();
  }
};

// The refusal of a JobSubmit of another schema version (names `schema` and the supported one).
inline std::string SchemaRefusal(const msg::JobSubmit& s) {
  return "schema: " + std::to_string(s.schema()) + " (supported: " + std::to_string(transport::kSchemaVersion) +
         "; regenerate the client's types from idl/afm.idl)";
}

inline msg::JobAck AckOf(const transport::DdsNode& n, const msg::JobSubmit& s, jobs::Refusal refusal, const std::string& reason,
                         uint32_t position) {
  auto a = transport::NewMessage<msg::JobAck>(n);
  a.job_id(s.job_id());
  a.client_id(s.client_id());
  a.accepted(refusal == jobs::Refusal::kNone);
  a.refusal(WireRefusalOf(refusal));
  a.reason(reason);
  a.queue_position(position);
  return a;
}

inline msg::JobList ListOf(const transport::DdsNode& n, const msg::JobQuery& q, const Json& jobs) {
  auto r = transport::NewMessage<msg::JobList>(n);
  r.request_id(q.request_id());
  r.jobs_json(jobs.dump());
  return r;
}

inline msg::PlantCancel PlantCancelOf(const transport::DdsNode& n, const std::string& run_id) {
  auto c = transport::NewMessage<msg::PlantCancel>(n);
  c.job_id(run_id);
  return c;
}

// A job's attempt as a plant run (RUN_CLOCK_DEFAULT: afm-plant's clock, afm up --clock).
inline msg::PlantRun PlantRunOf(const transport::DdsNode& n, const std::string& run_id, const std::string& document) {
  auto run = transport::NewMessage<msg::PlantRun>(n);
  run.job_id(run_id);
  run.kind(msg::PLANT_RUN_JOB);
  run.job_json(document);
  run.mode(msg::RUN_CLOCK_DEFAULT);
  return run;
}

inline msg::ImageLine ImageLineOf(const transport::DdsNode& n, const std::string& id, int line, int lines,
                                  const std::vector<double>& trace_m, const std::vector<double>& retrace_m) {
  auto m = transport::NewMessage<msg::ImageLine>(n);
  m.job_id(id);
  m.line(line);
  m.lines(lines);
  m.pixels(static_cast<int32_t>(trace_m.size()));
  m.trace_height_m(trace_m);
  m.retrace_height_m(retrace_m);
  return m;
}

inline msg::JobStatus StatusOf(const transport::DdsNode& n, const jobs::JobRecord& e) {
  auto s = transport::NewMessage<msg::JobStatus>(n);
  s.job_id(e.id);
  s.state(WireStateOf(e.state));
  s.line(e.line);
  s.lines(e.lines);
  s.progress(e.progress);
  s.eta_s(e.eta_s);
  s.reason(e.reason);
  s.out_dir(e.out_dir);
  return s;
}

// Waits until the writer has a matched reader (afm-plant may start after afm-scan), up to
// timeout_s, polling every poll_s; false: none (or the service stops).
template <class W>
bool WaitForReader(const W& w, double timeout_s, double poll_s) {
  for (const double t0 = NowS(); w.matched() == 0 && NowS() - t0 < timeout_s && !g_stop.load();)
    std::this_thread::sleep_for(std::chrono::duration<double>(poll_s));
  return w.matched() > 0;
}

// The result with every plain file of the job folder (the store's).
inline msg::JobResult ResultOf(const transport::DdsNode& n, const jobs::JobRecord& e, jobs::Store* store) {
  auto r = transport::NewMessage<msg::JobResult>(n);
  r.job_id(e.id);
  r.ok(e.state == jobs::JobState::kDone);
  r.state(WireStateOf(e.state));
  r.reason(e.reason);
  r.out_dir(e.out_dir);
  if (!e.out_dir.empty()) {
    r.summary_json(store->Summary(e.out_dir));
    for (auto& [name, data] : store->ResultFiles(e.out_dir)) {
      msg::ResultFile rf;
      rf.name(name);
      rf.data(std::vector<uint8_t>(data.begin(), data.end()));
      r.files().push_back(std::move(rf));
    }
  }
  return r;
}

}  // namespace afm::services
