// afm-scan's DDS and shared-memory endpoints, and the messages it builds from the job library's
// records (jobs::JobRecord -> JobStatus / JobResult, wire names from jobs/wire.hpp).
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "../common/service.hpp"
#include "afm/jobs/store.hpp"
#include "afm/jobs/wire.hpp"

namespace afm::services {

struct ScanEndpoints {
  transport::Reader<msg::JobSubmit> submit;
  transport::Reader<msg::JobCancel> cancel;
  transport::Reader<msg::JobQuery> query;
  transport::Reader<msg::PlantRunStatus> plant_status;
  transport::Reader<msg::Heartbeat> heartbeat;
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
#define AFM_MAKE(var, kind, T, topic)           \
  {                                             \
    auto r = n.kind<msg::T>(topics::topic);     \
    if (!r.ok()) return r.status();             \
    var = *r;                                   \
  }
    AFM_MAKE(submit, MakeReader, JobSubmit, kJobSubmit)
    AFM_MAKE(cancel, MakeReader, JobCancel, kJobCancel)
    AFM_MAKE(query, MakeReader, JobQuery, kJobQuery)
    AFM_MAKE(plant_status, MakeReader, PlantRunStatus, kPlantRunStatus)
    AFM_MAKE(heartbeat, MakeReader, Heartbeat, kHeartbeat)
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

inline msg::JobAck AckOf(const transport::DdsNode& n, const msg::JobSubmit& s, bool accepted, const std::string& reason,
                         uint32_t position) {
  auto a = Stamped<msg::JobAck>(n);
  a.job_id(s.job_id());
  a.client_id(s.client_id());
  a.accepted(accepted);
  a.reason(reason);
  a.queue_position(position);
  return a;
}

inline msg::JobList ListOf(const transport::DdsNode& n, const msg::JobQuery& q, const Json& jobs) {
  auto r = Stamped<msg::JobList>(n);
  r.request_id(q.request_id());
  r.jobs_json(jobs.dump());
  return r;
}

inline msg::PlantCancel PlantCancelOf(const transport::DdsNode& n, const std::string& run_id) {
  auto c = Stamped<msg::PlantCancel>(n);
  c.job_id(run_id);
  return c;
}

// A job's attempt as a plant run (mode "": afm-plant's clock, afm up --clock).
inline msg::PlantRun PlantRunOf(const transport::DdsNode& n, const std::string& run_id, const std::string& document) {
  auto run = Stamped<msg::PlantRun>(n);
  run.job_id(run_id);
  run.kind("job");
  run.job_json(document);
  run.mode("");
  return run;
}

inline msg::ImageLine ImageLineOf(const transport::DdsNode& n, const std::string& id, int line, int lines,
                                  const std::vector<double>& trace_m, const std::vector<double>& retrace_m) {
  auto m = Stamped<msg::ImageLine>(n);
  m.job_id(id);
  m.line(line);
  m.lines(lines);
  m.pixels(static_cast<int32_t>(trace_m.size()));
  m.trace_height_m(trace_m);
  m.retrace_height_m(retrace_m);
  return m;
}

inline msg::JobStatus StatusOf(const transport::DdsNode& n, const jobs::JobRecord& e) {
  auto s = Stamped<msg::JobStatus>(n);
  s.job_id(e.id);
  s.state(jobs::ToWire(e.state));
  s.line(e.line);
  s.lines(e.lines);
  s.progress(e.progress);
  s.eta_s(e.eta_s);
  s.reason(e.reason);
  s.out_dir(e.out_dir);
  return s;
}

// The result of a job unknown to this instrument.
inline jobs::JobRecord UnknownJob(const std::string& id) {
  jobs::JobRecord e;
  e.id = id;
  e.state = jobs::JobState::kUnknown;
  e.reason = "no such job on this instrument";
  return e;
}

// The result with every plain file of the job folder (the store's).
inline msg::JobResult ResultOf(const transport::DdsNode& n, const jobs::JobRecord& e, jobs::Store* store) {
  auto r = Stamped<msg::JobResult>(n);
  r.job_id(e.id);
  r.ok(e.state == jobs::JobState::kDone);
  r.state(jobs::ToWire(e.state));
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
