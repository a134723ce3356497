// afm-scan's DDS and shared-memory endpoints, and the messages it builds from the job library's
// records (jobs::JobRecord -> JobStatus / JobResult; the enums mapped by ../common/job_wire.hpp),
// and the feed of an attempt from afm-plant's statuses, record blocks and heartbeats.
#pragma once
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "../common/job_wire.hpp"
#include "../common/peers.hpp"
#include "../common/service.hpp"
#include "afm/jobs/access.hpp"
#include "afm/jobs/attempt.hpp"
#include "afm/jobs/state.hpp"
#include "afm/jobs/store.hpp"

namespace afm::services {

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
  transport::Writer<msg::TuneRequest> tune;        // a job's auto_tune (tuning.hpp)
  transport::Reader<msg::TuneResult> tune_result;  // its answer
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
    AFM_MAKE(tune, MakeWriter, TuneRequest, kTuneRequest)
    AFM_MAKE(tune_result, MakeReader, TuneResult, kTuneResult)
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

// The writers of replies to one identity. On a --secure instrument each identity's replies go in
// its own partition to/<name> (transport "Partitions"): created at its first request (acks and
// lists are transient local; a result or image line is written once the writer matched, within
// kReplyMatchWait_s); on a plain instrument every identity shares the default writers.
class ReplyWriters {
 public:
  struct To {
    transport::Writer<msg::JobAck> ack;
    transport::Writer<msg::JobList> list;
    transport::Writer<msg::JobResult> result;
    transport::Writer<msg::ImageLine> line;
    double created_s = -1e300;  // NowS() when made (the shared ones: never fresh)
  };
  static constexpr double kReplyMatchWait_s = 2.0;
  ReplyWriters(transport::DdsNode* n, const ScanEndpoints* io) : n_(*n), io_(*io) {}
  // The writers to `name` (empty or a plain instrument: the shared ones).
  To Get(const std::string& name) {
    if (!n_.secure() || name.empty()) return {io_.ack, io_.list, io_.result, io_.line};
    std::lock_guard<std::mutex> l(mu_);
    auto it = to_.find(name);
    if (it != to_.end()) return it->second;
    To t;
    t.created_s = NowS();
    auto a = n_.MakeWriterTo(transport::topics::kJobAck, name);
    auto li = n_.MakeWriterTo(transport::topics::kJobList, name);
    auto r = n_.MakeWriterTo(transport::topics::kJobResult, name);
    auto ln = n_.MakeWriterTo(transport::topics::kImageLine, name);
    if (a.ok()) t.ack = *a;
    if (li.ok()) t.list = *li;
    if (r.ok()) t.result = *r;
    if (ln.ok()) t.line = *ln;
    if (!a.ok() || !li.ok() || !r.ok() || !ln.ok())
      AFM_LOG("afm-scan", "cannot create the reply writers to %s: %s", name.c_str(), (a.ok() ? r.status() : a.status()).message().c_str());
    to_[name] = t;
    return t;
  }
  // A volatile reply (result) on writers made a moment ago: wait until it matched the reader.
  static void AwaitMatch(const To& to) {
    if (NowS() - to.created_s > kReplyMatchWait_s) return;
    for (const double t0 = NowS(); to.result.valid() && to.result.matched() == 0 && NowS() - t0 < kReplyMatchWait_s;)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }

 private:
  transport::DdsNode& n_;
  const ScanEndpoints& io_;
  std::mutex mu_;
  std::map<std::string, To> to_;
};

inline jobs::Requester RequesterOf(const transport::Requester& r) { return {r.role, r.name}; }

// Feeds the attempt what afm-plant sends (statuses, record blocks, heartbeats) until it is over,
// the service stops (while_running), or until_s (NowS clock) passes.
inline void DriveAttempt(const transport::DdsNode& n, ScanEndpoints& io, PeerHeartbeats& peers, jobs::Attempt& a, const std::string& run_id,
                         double block_wait_s, bool while_running, double until_s) {
  static frames::RecordBlock block;  // 39 KB: not on the stack (one worker thread)
  msg::PlantRunStatus ps;
  const int block_wait_ms = static_cast<int>(block_wait_s * 1000);
  while (!a.over() && !(while_running && g_stop.load()) && NowS() < until_s) {
    while (io.plant_status.Take(&ps)) DeliverPlantStatus(n, ps, run_id, &a, NowS());
    if (a.over()) break;
    if (a.wants_blocks() && io.records->Take(&block, block_wait_ms) && !a.OnBlock(block, NowS())) continue;
    if (a.over()) break;
    a.OnTick(NowS());
    if (a.over()) break;
    peers.Poll();  // a killed (or frozen) plant: its heartbeat stops, or its pid changes
    a.OnPlantHeartbeat(peers.peers().Last("afm-plant"), NowS());
  }
}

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
  r.jobs_json(jobs.dump(-1, ' ', false, Json::error_handler_t::replace));  // a reason that is not UTF-8: U+FFFD, never a throw
  return r;
}

inline msg::PlantCancel PlantCancelOf(const transport::DdsNode& n, const std::string& run_id) {
  auto c = transport::NewMessage<msg::PlantCancel>(n);
  c.job_id(run_id);
  return c;
}

// A job's attempt as a plant run (RUN_CLOCK_DEFAULT: afm-plant's clock, afm up --clock).
inline msg::PlantRun PlantRunOf(const transport::DdsNode& n, const std::string& run_id, const std::string& document, int start_line = 0) {
  auto run = transport::NewMessage<msg::PlantRun>(n);
  run.start_line(start_line);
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
