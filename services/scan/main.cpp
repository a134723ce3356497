// afm-scan: scan orchestration of the networked instrument. Accepts jobs over DDS (JobSubmit ->
// JobAck; validated with scan::Job::FromJson before acceptance), queues them (persisted under
// <data>/queue/ before the acknowledgement, so an accepted job survives a restart), runs them one
// at a time on afm-plant (PlantRun), plans the raster and sends its line plans to the plant
// (LinePlan over shared memory; scan::RasterPlanner, fed back by the recorded samples for the
// variable-speed rules), assembles the images from the plant's RecordBlocks
// (scan::ImageAssembler), streams each finished line (ImageLine) and the progress (JobStatus),
// then writes the job folder <data>/jobs/<job_id>/ (the files of `afm sim`) and sends JobResult
// with every file. JobQuery answers with the job list or a finished job's result again.
#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <optional>
#include <cstdio>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <string>
#include <thread>

#include "../common/service.hpp"
#include "afm/core/json.hpp"
#include "afm/scan/image.hpp"
#include "afm/scan/job.hpp"
#include "afm/scan/recorder.hpp"
#include "afm/scan/sim.hpp"
#include "afm/scan/trajectory.hpp"
#include "afm/transport/messages.hpp"
#include "afm/transport/shm.hpp"

namespace {

constexpr const char* kSvc = "afm-scan";
using afm::Json;

struct JobEntry {
  std::string id, client, job_json, state = "queued", reason, out_dir;
  int line = -1, lines = 0;
  double progress = 0, eta_s = -1;
  uint64_t order = 0;
};

// The wire enum of a job's state name (JOB_UNKNOWN for a name that is none of them).
afm::msg::JobState StateOf(const JobEntry& e) {
  afm::msg::JobState st = afm::msg::JOB_UNKNOWN;
  afm::transport::Parse(e.state, &st);
  return st;
}

bool MakeDirs(const std::string& d) {
  std::string cur;
  std::stringstream ss(d);
  std::string part;
  if (!d.empty() && d[0] == '/') cur = "/";
  while (std::getline(ss, part, '/')) {
    if (part.empty()) continue;
    cur += part + "/";
    mkdir(cur.c_str(), 0755);
  }
  struct stat st;
  return stat(d.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

bool SafeId(const std::string& id) {
  if (id.empty() || id.size() > 63) return false;
  for (char c : id)
    if (!((c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '-' || c == '_' || c == '.'))
      return false;
  return id[0] != '.';
}

std::vector<std::string> ListDir(const std::string& d) {
  std::vector<std::string> v;
  if (DIR* dir = opendir(d.c_str())) {
    while (dirent* e = readdir(dir))
      if (e->d_name[0] != '.') v.push_back(e->d_name);
    closedir(dir);
  }
  std::sort(v.begin(), v.end());
  return v;
}

std::string ReadFile(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

bool WriteFileAtomic(const std::string& p, const std::string& data) {
  const std::string tmp = p + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) return false;
    f << data;
    f.flush();
    if (!f) return false;
  }
  return std::rename(tmp.c_str(), p.c_str()) == 0;
}

class ScanService {
 public:
  ScanService(afm::transport::DdsNode* n, std::string data) : n_(*n), data_(std::move(data)), hb_(n, kSvc) {}

  afm::Status Init() {
    using namespace afm::transport;
    if (!MakeDirs(data_ + "/queue") || !MakeDirs(data_ + "/jobs"))
      return afm::Status::Error("data directory " + data_ + " cannot be created");
#define AFM_MAKE(var, kind, T, topic)                           \
  {                                                             \
    auto r = n_.kind<afm::msg::T>(topics::topic);               \
    if (!r.ok()) return r.status();                             \
    var = *r;                                                   \
  }
    AFM_MAKE(submit_r_, MakeReader, JobSubmit, kJobSubmit)
    AFM_MAKE(cancel_r_, MakeReader, JobCancel, kJobCancel)
    AFM_MAKE(query_r_, MakeReader, JobQuery, kJobQuery)
    AFM_MAKE(plant_status_r_, MakeReader, PlantRunStatus, kPlantRunStatus)
    AFM_MAKE(heartbeat_r_, MakeReader, Heartbeat, kHeartbeat)
    AFM_MAKE(ack_w_, MakeWriter, JobAck, kJobAck)
    AFM_MAKE(status_w_, MakeWriter, JobStatus, kJobStatus)
    AFM_MAKE(line_w_, MakeWriter, ImageLine, kImageLine)
    AFM_MAKE(result_w_, MakeWriter, JobResult, kJobResult)
    AFM_MAKE(list_w_, MakeWriter, JobList, kJobList)
    AFM_MAKE(plant_run_w_, MakeWriter, PlantRun, kPlantRun)
    AFM_MAKE(plant_cancel_w_, MakeWriter, PlantCancel, kPlantCancel)
#undef AFM_MAKE
    auto sub = ShmRecordSubscriber::Create(n_.instrument());
    if (!sub.ok()) return sub.status();
    records_ = std::move(*sub);
    auto pp = afm::transport::ShmPlanPublisher::Create(n_.instrument());
    if (!pp.ok()) return pp.status();
    plans_ = std::move(*pp);
    // Jobs accepted before a restart run again (their folder is rewritten).
    for (const auto& f : ListDir(data_ + "/queue")) {
      if (f.size() < 6 || f.substr(f.size() - 5) != ".json") continue;
      try {
        Json q = Json::parse(ReadFile(data_ + "/queue/" + f));
        JobEntry e;
        e.id = q.at("job_id").get<std::string>();
        e.client = q.value("client_id", std::string());
        e.job_json = q.at("job").dump();
        e.order = q.value("order", uint64_t{0});
        next_order_ = std::max(next_order_, e.order + 1);
        jobs_[e.id] = e;
        queue_.push_back(e.id);
        AFM_LOG(kSvc, "recovered queued job %s", e.id.c_str());
      } catch (const std::exception& ex) {
        AFM_LOG(kSvc, "ignoring unreadable queue file %s: %s", f.c_str(), ex.what());
      }
    }
    return afm::Status::Ok();
  }

  void Loop() {
    std::thread worker([this] { Worker(); });
    afm::msg::JobSubmit sub;
    afm::msg::JobCancel can;
    afm::msg::JobQuery q;
    while (!afm::services::g_stop.load()) {
      submit_r_.Wait(std::chrono::milliseconds(20));
      while (submit_r_.Take(&sub))
        if (sub.instrument() == n_.instrument() && !afm::transport::SchemaOk(sub))
          SendAck(sub, false,
                  "schema: " + std::to_string(sub.schema()) + " (supported: " + std::to_string(afm::transport::kSchemaVersion) +
                      "; regenerate the client's types from idl/afm.idl)",
                  0);
        else if (afm::transport::ForMe(n_, sub)) OnSubmit(sub);
      while (cancel_r_.Take(&can))
        if (afm::transport::ForMe(n_, can)) OnCancel(can);
      while (query_r_.Take(&q))
        if (afm::transport::ForMe(n_, q)) OnQuery(q);
      std::string detail;
      bool busy;
      {
        std::lock_guard<std::mutex> l(mu_);
        busy = !running_.empty();
        detail = (busy ? "running " + running_ : std::string("idle")) + ", queued " + std::to_string(queue_.size());
      }
      hb_.Tick(busy ? afm::msg::SERVICE_BUSY : afm::msg::SERVICE_IDLE, detail);
    }
    worker.join();
  }

 private:
  void SendAck(const afm::msg::JobSubmit& s, bool ok, const std::string& reason, uint32_t pos) {
    auto a = afm::transport::NewMessage<afm::msg::JobAck>(n_);
    a.job_id(s.job_id());
    a.client_id(s.client_id());
    a.accepted(ok);
    a.reason(reason);
    a.queue_position(pos);
    ack_w_.Write(a);
  }

  void SendStatus(const JobEntry& e) {
    auto s = afm::transport::NewMessage<afm::msg::JobStatus>(n_);
    s.job_id(e.id);
    s.state(StateOf(e));
    s.line(e.line);
    s.lines(e.lines);
    s.progress(e.progress);
    s.eta_s(e.eta_s);
    s.reason(e.reason);
    s.out_dir(e.out_dir);
    status_w_.Write(s);
  }

  void OnSubmit(const afm::msg::JobSubmit& s) {
    if (!SafeId(s.job_id()))
      return SendAck(s, false, "job_id: '" + s.job_id() + "' (allowed: 1 to 63 of A-Z a-z 0-9 - _ ., not starting with .)", 0);
    {
      std::lock_guard<std::mutex> l(mu_);
      if (jobs_.count(s.job_id())) return SendAck(s, false, "job_id: '" + s.job_id() + "' was already submitted", 0);
    }
    Json doc;
    try {
      doc = Json::parse(s.job_json());
    } catch (const std::exception& e) {
      return SendAck(s, false, std::string("job: not JSON: ") + e.what(), 0);
    }
    auto job = afm::scan::Job::FromJson(doc, "job");
    if (!job.ok()) return SendAck(s, false, job.message(), 0);
    JobEntry e;
    e.id = s.job_id();
    e.client = s.client_id();
    e.job_json = doc.dump();
    e.lines = job->scan.lines;
    uint32_t pos;
    {
      std::lock_guard<std::mutex> l(mu_);
      e.order = next_order_++;
      Json q = {{"job_id", e.id}, {"client_id", e.client}, {"order", e.order}, {"job", doc}};
      char name[32];
      std::snprintf(name, sizeof(name), "%012llu-", static_cast<unsigned long long>(e.order));
      if (!WriteFileAtomic(data_ + "/queue/" + name + e.id + ".json", q.dump(1)))
        return SendAck(s, false, "the instrument cannot persist the job (" + data_ + "/queue)", 0);
      pos = static_cast<uint32_t>(queue_.size() + (running_.empty() ? 0 : 1));
      jobs_[e.id] = e;
      queue_.push_back(e.id);
    }
    SendAck(s, true, "", pos);
    SendStatus(e);
    AFM_LOG(kSvc, "accepted %s from %s (position %u)", e.id.c_str(), e.client.c_str(), pos);
  }

  void OnCancel(const afm::msg::JobCancel& c) {
    std::lock_guard<std::mutex> l(mu_);
    auto it = jobs_.find(c.job_id());
    if (it == jobs_.end()) return;
    JobEntry& e = it->second;
    // The running job first: it may show "queued" while it waits to be run again.
    if (running_ != e.id && e.state == "queued") {
      queue_.erase(std::remove(queue_.begin(), queue_.end(), e.id), queue_.end());
      RemoveQueueFile(e);
      e.state = "cancelled";
      e.reason = "cancelled before it started";
      SendStatus(e);
      AFM_LOG(kSvc, "cancelled queued %s", e.id.c_str());
    } else if (running_ == e.id) {
      cancel_requested_ = true;
      auto pc = afm::transport::NewMessage<afm::msg::PlantCancel>(n_);
      pc.job_id(run_id_);
      plant_cancel_w_.Write(pc);
      AFM_LOG(kSvc, "cancelling running %s", e.id.c_str());
    }
  }

  void OnQuery(const afm::msg::JobQuery& q) {
    if (q.what() == afm::msg::QUERY_RESULT) {
      JobEntry e;
      {
        std::lock_guard<std::mutex> l(mu_);
        auto it = jobs_.find(q.job_id());
        if (it != jobs_.end()) e = it->second;
      }
      if (e.id.empty()) {
        // A job of an earlier session: its folder.
        const std::string dir = data_ + "/jobs/" + q.job_id();
        if (!SafeId(q.job_id()) || ReadFile(dir + "/status.json").empty()) {
          auto r = afm::transport::NewMessage<afm::msg::JobResult>(n_);
          r.job_id(q.job_id());
          r.ok(false);
          r.state(afm::msg::JOB_UNKNOWN);
          r.reason("no such job on this instrument");
          result_w_.Write(r);
          return;
        }
        e.id = q.job_id();
        try {
          Json st = Json::parse(ReadFile(dir + "/status.json"));
          e.state = st.value("state", std::string("done"));
          e.reason = st.value("reason", std::string());
        } catch (...) {
          e.state = "done";
        }
        e.out_dir = dir;
      }
      SendResult(e);
      return;
    }
    Json list = Json::array();
    {
      std::lock_guard<std::mutex> l(mu_);
      std::vector<const JobEntry*> v;
      for (auto& kv : jobs_)
        if (q.job_id().empty() || kv.first == q.job_id()) v.push_back(&kv.second);
      std::sort(v.begin(), v.end(), [](auto* a, auto* b) { return a->order < b->order; });
      for (auto* e : v)
        list.push_back({{"job_id", e->id}, {"state", e->state}, {"line", e->line}, {"lines", e->lines},
                        {"progress", e->progress}, {"eta_s", e->eta_s}, {"reason", e->reason}, {"out_dir", e->out_dir},
                        {"client_id", e->client}});
    }
    auto r = afm::transport::NewMessage<afm::msg::JobList>(n_);
    r.request_id(q.request_id());
    r.jobs_json(list.dump());
    list_w_.Write(r);
  }

  void RemoveQueueFile(const JobEntry& e) {
    char name[32];
    std::snprintf(name, sizeof(name), "%012llu-", static_cast<unsigned long long>(e.order));
    std::remove((data_ + "/queue/" + name + e.id + ".json").c_str());
  }

  void SendResult(const JobEntry& e) {
    auto r = afm::transport::NewMessage<afm::msg::JobResult>(n_);
    r.job_id(e.id);
    r.ok(e.state == "done");
    r.state(StateOf(e));
    r.reason(e.reason);
    r.out_dir(e.out_dir);
    if (!e.out_dir.empty()) {
      r.summary_json(ReadFile(e.out_dir + "/summary.json"));
      for (const auto& f : ListDir(e.out_dir)) {
        // Plain files only: the recording (recording/, possibly hundreds of MB) stays on the
        // instrument machine under out_dir.
        struct stat stt;
        if (stat((e.out_dir + "/" + f).c_str(), &stt) != 0 || !S_ISREG(stt.st_mode)) continue;
        afm::msg::ResultFile rf;
        rf.name(f);
        const std::string d = ReadFile(e.out_dir + "/" + f);
        rf.data(std::vector<uint8_t>(d.begin(), d.end()));
        r.files().push_back(std::move(rf));
      }
    }
    result_w_.Write(r);
  }

  // Updates a job under the lock and publishes its status.
  template <class F>
  void Update(const std::string& id, F f) {
    JobEntry copy;
    {
      std::lock_guard<std::mutex> l(mu_);
      JobEntry& e = jobs_[id];
      f(e);
      copy = e;
    }
    SendStatus(copy);
  }

  void Worker() {
    while (!afm::services::g_stop.load()) {
      std::string id;
      {
        std::lock_guard<std::mutex> l(mu_);
        if (!queue_.empty()) {
          id = queue_.front();
          queue_.pop_front();
          running_ = id;
          cancel_requested_ = false;
        }
      }
      if (id.empty()) {
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
        continue;
      }
      RunJob(id);
      std::lock_guard<std::mutex> l(mu_);
      running_.clear();
    }
  }

  // Heartbeats of this instrument's services (worker thread).
  void PollHeartbeats() {
    afm::msg::Heartbeat h;
    while (heartbeat_r_.Take(&h)) {
      if (!afm::transport::ForMe(n_, h)) continue;
      Seen& s = seen_[h.service()];
      s.t = afm::services::NowS();
      s.pid = h.pid();
    }
  }
  bool Fresh(const std::string& svc, double max_age_s) const {
    auto it = seen_.find(svc);
    return it != seen_.end() && afm::services::NowS() - it->second.t < max_age_s;
  }

  // A job interrupted by the instrument (a service killed or frozen, a lost plan or block) stays
  // accepted: it runs again from its start (a new plant run) once afm-plant, and afm-controller
  // if it sends heartbeats, are back, up to kMaxAttempts attempts. Other failures are final.
  static constexpr int kMaxAttempts = 4;
  void RunJob(const std::string& id) {
    for (int attempt = 1;; ++attempt) {
      std::string fault;
      if (RunAttempt(id, attempt, &fault) || afm::services::g_stop.load()) return;
      AFM_LOG(kSvc, "%s: attempt %d interrupted: %s", id.c_str(), attempt, fault.c_str());
      if (attempt >= kMaxAttempts) {
        FinishJob(id, "failed", "interrupted " + std::to_string(attempt) + " times; last: " + fault);
        return;
      }
      const bool had_controller = seen_.count("afm-controller") > 0;
      const double t0 = afm::services::NowS();
      for (;;) {
        PollHeartbeats();
        {
          std::lock_guard<std::mutex> l(mu_);
          if (cancel_requested_) {
            cancel_requested_ = false;
            goto cancelled;
          }
        }
        if (afm::services::g_stop.load()) return;
        const bool plant_ok = Fresh("afm-plant", 2.5), ctl_ok = !had_controller || Fresh("afm-controller", 2.5);
        // Back-off 2, 4, 8 s: a service that is up but broken does not use up the attempts at once.
        if (plant_ok && ctl_ok && afm::services::NowS() - t0 > 2.0 * (1 << (attempt - 1))) break;
        const std::string waiting = !plant_ok ? "afm-plant" : !ctl_ok ? "afm-controller" : "";
        Update(id, [&](JobEntry& j) {
          j.state = "queued";
          j.reason = "attempt " + std::to_string(attempt) + " of " + std::to_string(kMaxAttempts) + " interrupted: " + fault +
                     (waiting.empty() ? "; retrying" : "; waiting for " + waiting);
        });
        std::this_thread::sleep_for(std::chrono::milliseconds(200));
      }
      continue;
    cancelled:
      FinishJob(id, "cancelled", "cancelled while waiting to retry (attempt " + std::to_string(attempt) + ": " + fault + ")");
      return;
    }
  }

  void FinishJob(const std::string& id, const std::string& state, const std::string& reason) {
    Update(id, [&](JobEntry& j) {
      j.state = state;
      j.reason = reason;
      j.eta_s = 0;
      if (state == "done") j.progress = 1;
    });
    JobEntry done;
    {
      std::lock_guard<std::mutex> l(mu_);
      done = jobs_[id];
      RemoveQueueFile(done);
    }
    if (!done.out_dir.empty())
      WriteFileAtomic(done.out_dir + "/status.json", Json({{"job_id", id}, {"state", state}, {"reason", reason}}).dump(1));
    SendResult(done);
    AFM_LOG(kSvc, "%s %s%s%s", id.c_str(), state.c_str(), reason.empty() ? "" : ": ", reason.c_str());
  }

  // One attempt: true when the job ended (done, failed, cancelled: FinishJob was called), false
  // when the instrument interrupted it (*fault says how; the plant's partial result, if any, is
  // kept as <job dir>/interrupted-<attempt>.json).
  bool RunAttempt(const std::string& id, int attempt, std::string* fault) {
    JobEntry e;
    {
      std::lock_guard<std::mutex> l(mu_);
      e = jobs_[id];
    }
    auto finish = [&](const std::string& state, const std::string& reason) {
      FinishJob(id, state, reason);
      return true;
    };
    auto interrupted = [&](const std::string& why, const std::string& result) {
      *fault = why;
      const std::string d = data_ + "/jobs/" + id;
      if (MakeDirs(d)) {
        Json j = {{"attempt", attempt}, {"reason", why}};
        if (!result.empty()) {
          try {
            j["sequence"] = Json::parse(result);
          } catch (const std::exception&) {
          }
        }
        WriteFileAtomic(d + "/interrupted-" + std::to_string(attempt) + ".json", j.dump(1));
      }
      return false;
    };
    PollHeartbeats();
    auto job = afm::scan::Job::FromJson(Json::parse(e.job_json), "job");
    if (!job.ok()) return finish("failed", job.message());
    const int lines = job->scan.lines;
    Update(id, [&](JobEntry& j) { j.state = "engaging"; j.progress = 0; });
    auto run = afm::transport::NewMessage<afm::msg::PlantRun>(n_);
    // Each attempt of a job is its own plant run (after a restart of afm-scan the plant may still
    // be finishing the previous attempt, whose status and samples must not be taken for this one).
    const std::string run_id = "run-" + std::to_string(getpid()) + "-" + std::to_string(++runs_);
    {
      std::lock_guard<std::mutex> l(mu_);
      run_id_ = run_id;
    }
    run.job_id(run_id);
    run.kind(afm::msg::PLANT_RUN_JOB);
    run.job_json(e.job_json);
    run.mode(afm::msg::RUN_CLOCK_DEFAULT);  // afm-plant's clock (afm up --clock)
    // Wait for afm-plant to be there (it may start after us).
    const double t_wait = afm::services::NowS();
    while (plant_run_w_.matched() == 0 && afm::services::NowS() - t_wait < 10 && !afm::services::g_stop.load())
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    if (plant_run_w_.matched() == 0) return interrupted("afm-plant is not running", "");
    plant_run_w_.Write(run);

    std::unique_ptr<afm::scan::ImageAssembler> img;
    static afm::frames::RecordBlock block;  // 39 KB: not on the stack
    // The raster's line plans (plan_frames.hpp): planned here from the calibration the plant
    // measured at engage (first block's header), at most kPlanWindow plans ahead of the plant.
    std::optional<afm::scan::RasterPlanner> planner;
    // options.record: the raster as afm-recording/1 in the job folder (the file afm sim writes).
    const std::string dir = data_ + "/jobs/" + id;
    std::unique_ptr<afm::scan::RasterRecorder> recorder;
    uint64_t plans_sent = 0, plans_started = 0;
    bool plans_ended = false;
    auto pump_plans = [&]() {
      while (planner && !plans_ended && plans_sent < plans_started + afm::transport::kPlanWindow) {
        afm::frames::LinePlan lp{};
        const auto poll = planner->Next(&lp);
        if (poll == afm::scan::RasterPlanner::Poll::kWait) break;
        if (poll == afm::scan::RasterPlanner::Poll::kDone) {
          lp = afm::frames::LinePlan{};
          lp.sequence = planner->plans_issued();
          lp.segment = afm::frames::kPlanEnd;
          plans_ended = true;
        }
        std::strncpy(lp.run_id, run_id.c_str(), sizeof(lp.run_id) - 1);
        plans_->Publish(lp);
        ++plans_sent;
      }
    };
    bool last_block = false, plant_done = false, plant_failed = false;
    // Why the run failed: kUnavailable for a fault of the instrument (a peer or a transport lost,
    // the attempt is repeated), any other code ends the job.
    afm::StatusCode plant_fault = afm::StatusCode::kOk;
    std::string plant_reason, result_json;
    int cur_line = -1, emitted = 0;
    const double t0 = afm::services::NowS();
    double t_raster = 0, t_last_event = t0;
    uint64_t next_block = 0;
    auto emit_line = [&](int l) {
      auto m = afm::transport::NewMessage<afm::msg::ImageLine>(n_);
      m.job_id(id);
      m.line(l);
      m.lines(lines);
      m.pixels(job->scan.pixels);
      m.trace_height_m(img->Row(afm::scan::kTrace, afm::scan::kHeightVz, l));
      m.retrace_height_m(img->Row(afm::scan::kRetrace, afm::scan::kHeightVz, l));
      line_w_.Write(m);
      ++emitted;
      const double el = afm::services::NowS() - t_raster;
      Update(id, [&](JobEntry& j) {
        j.state = "scanning";
        j.line = l + 1;
        j.progress = static_cast<double>(l + 1) / lines;
        j.eta_s = el / (l + 1) * (lines - l - 1);
      });
    };
    afm::msg::PlantRunStatus ps;
    long plant_pid = 0;
    while (!(last_block && (plant_done || plant_failed)) && !afm::services::g_stop.load()) {
      while (plant_status_r_.Take(&ps)) {
        if (!afm::transport::ForMe(n_, ps) || ps.job_id() != run_id) continue;
        t_last_event = afm::services::NowS();
        if (ps.state() == afm::msg::PLANT_DONE) {
          plant_done = true;
          result_json = ps.result_json();
          plant_reason = ps.reason();
        } else if (ps.state() == afm::msg::PLANT_FAILED) {
          plant_failed = true;
          plant_fault = afm::transport::CodeOf(ps.fault());
          plant_reason = ps.reason();
          result_json = ps.result_json();
        }
      }
      if (plant_failed && result_json.empty()) break;  // failed before or without a raster
      if (!last_block && records_->Take(&block, 20)) {
        if (std::string(block.run_id) != run_id) continue;  // another run's leftovers
        t_last_event = afm::services::NowS();
        if (block.block_seq != next_block) {
          plant_failed = true;
          plant_fault = afm::StatusCode::kUnavailable;
          plant_reason = "record block " + std::to_string(next_block) + " lost (got " + std::to_string(block.block_seq) + ")";
          break;
        }
        ++next_block;
        if (!img) {
          img = std::make_unique<afm::scan::ImageAssembler>(job->scan, block.k_zp_m_per_V, block.vz_ref_V, block.z_ref_m);
          img->set_sample_period(block.sample_period_s);
          const afm::scan::RasterStart rs = afm::transport::RasterStartOf(block);
          // A replay job's trajectory is the recording's: nothing to plan.
          auto pl = afm::scan::RasterPlanner::Create(job->scan, rs.cal);
          if (!pl.ok() && job->replay_recording.empty()) {
            plant_failed = true;
            plant_fault = afm::StatusCode::kUnavailable;  // as before the codes: repeated
            plant_reason = "line plans: " + pl.message();
            afm::frames::LinePlan end{};  // ends the plant's raster at once (it retracts)
            end.segment = afm::frames::kPlanEnd;
            std::strncpy(end.run_id, run_id.c_str(), sizeof(end.run_id) - 1);
            plans_->Publish(end);
            break;
          }
          if (job->replay_recording.empty()) planner.emplace(std::move(*pl));
          if (job->record) {
            auto rr = afm::scan::RasterRecorder::Open(dir + "/" + afm::scan::kRecordingRelPath, *job, rs);
            if (!rr.ok()) {
              plant_failed = true;
              plant_reason = rr.message();
              afm::frames::LinePlan end{};
              end.segment = afm::frames::kPlanEnd;
              std::strncpy(end.run_id, run_id.c_str(), sizeof(end.run_id) - 1);
              plans_->Publish(end);
              break;
            }
            recorder = std::move(*rr);
          }
          t_raster = afm::services::NowS();
          Update(id, [&](JobEntry& j) { j.state = "scanning"; j.line = 0; });
        }
        for (uint32_t k = 0; k < block.count; ++k) {
          const auto& s = block.samples[k];
          const int l = s.sensor.line;
          if (l > cur_line && l >= 0) {
            for (int done_line = std::max(cur_line, 0); done_line < l && cur_line >= 0; ++done_line) emit_line(done_line);
            cur_line = l;
          }
          const afm::physics::PlantOutput truth = afm::transport::TruthOf(s);
          img->OnSample(s.sensor, s.actuator, truth);
          if (recorder) recorder->OnSample(s.sensor, s.actuator, truth);
          if (planner) planner->Observe(s.sensor);
          if (s.plan_seq != afm::frames::kNoPlan) plans_started = std::max<uint64_t>(plans_started, s.plan_seq + 1ull);
        }
        pump_plans();
        if (block.flags & afm::frames::kBlockLast) {
          last_block = true;
          if (cur_line >= 0) emit_line(cur_line);
          Update(id, [&](JobEntry& j) { j.state = "retracting"; });
        }
      }
      if (afm::services::NowS() - t_last_event > 30.0) {
        plant_failed = true;
        plant_fault = afm::StatusCode::kUnavailable;
        plant_reason = "afm-plant silent for 30 s";
        break;
      }
      // A killed (or frozen) plant: its heartbeat stops (or its pid changes: restarted).
      PollHeartbeats();
      if (!plant_done && !plant_failed && seen_.count("afm-plant")) {
        const Seen& sp = seen_["afm-plant"];
        if (plant_pid == 0) plant_pid = sp.pid;
        if (afm::services::NowS() - sp.t > 6.0 || sp.pid != plant_pid) {
          plant_failed = true;
          plant_fault = afm::StatusCode::kUnavailable;
          plant_reason = sp.pid != plant_pid ? "afm-plant restarted during the run (pid " + std::to_string(plant_pid) + " -> " +
                                                   std::to_string(sp.pid) + ")"
                                             : "afm-plant stopped during the run (no heartbeat for 6 s)";
          result_json.clear();
          break;
        }
      }
    }
    if (afm::services::g_stop.load()) return false;  // stays queued on disk: runs again after a restart
    if (plant_failed && plant_fault == afm::StatusCode::kUnavailable) return interrupted(plant_reason, result_json);
    bool cancelled;
    {
      std::lock_guard<std::mutex> l(mu_);
      cancelled = cancel_requested_;
    }
    if ((plant_failed && result_json.empty()) || !img) return finish("failed", plant_reason.empty() ? "no raster samples" : plant_reason);
    auto q = afm::scan::SequenceResult::FromJson(Json::parse(result_json));
    if (!q.ok()) return finish("failed", q.message());
    if (q->raster_samples != img->samples())
      return finish("failed", "sample count mismatch: plant " + std::to_string(q->raster_samples) + ", recorded " +
                                  std::to_string(img->samples()));
    if (recorder) {
      if (auto st = recorder->Close(); !st.ok()) return finish("failed", st.message());
    }
    afm::scan::SimResult r = afm::scan::AssembleResult(*job, *q, *img);
    if (!MakeDirs(dir)) return finish("failed", "cannot create " + dir);
    Json sum = r.summary;
    if (auto st = afm::scan::WriteOutputs(*job, r, dir); !st.ok()) return finish("failed", st.message());
    WriteFileAtomic(dir + "/job.json", Json::parse(e.job_json).dump(1));
    Update(id, [&](JobEntry& j) { j.out_dir = dir; });
    if (plant_failed) return finish("failed", plant_reason);
    if (cancelled || q->stopped) return finish("cancelled", q->stop_reason.empty() ? "cancelled" : q->stop_reason);
    return finish("done", "");
  }

  afm::transport::DdsNode& n_;
  std::string data_;
  afm::services::Heartbeat hb_;
  afm::transport::Reader<afm::msg::JobSubmit> submit_r_;
  afm::transport::Reader<afm::msg::JobCancel> cancel_r_;
  afm::transport::Reader<afm::msg::JobQuery> query_r_;
  afm::transport::Reader<afm::msg::PlantRunStatus> plant_status_r_;
  afm::transport::Reader<afm::msg::Heartbeat> heartbeat_r_;
  struct Seen {
    double t = -1e9;  // receive time of the latest heartbeat, s
    long pid = 0;
  };
  std::map<std::string, Seen> seen_;  // service -> latest heartbeat (worker thread only)
  afm::transport::Writer<afm::msg::JobAck> ack_w_;
  afm::transport::Writer<afm::msg::JobStatus> status_w_;
  afm::transport::Writer<afm::msg::ImageLine> line_w_;
  afm::transport::Writer<afm::msg::JobResult> result_w_;
  afm::transport::Writer<afm::msg::JobList> list_w_;
  afm::transport::Writer<afm::msg::PlantRun> plant_run_w_;
  afm::transport::Writer<afm::msg::PlantCancel> plant_cancel_w_;
  std::unique_ptr<afm::transport::ShmRecordSubscriber> records_;
  std::unique_ptr<afm::transport::ShmPlanPublisher> plans_;
  std::mutex mu_;
  std::map<std::string, JobEntry> jobs_;
  std::deque<std::string> queue_;
  std::string running_, run_id_;
  uint64_t runs_ = 0;
  bool cancel_requested_ = false;
  uint64_t next_order_ = 0;
};

int Main(int argc, char** argv) {
  using namespace afm;
  services::InstallSignals();
  std::string data = std::getenv("AFM_DATA_DIR") ? std::getenv("AFM_DATA_DIR") : "out/instrument";
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::printf("usage: afm-scan [--data DIR]\n"
                  "  --data  results root: DIR/jobs/<job_id>/, queue in DIR/queue/ (default $AFM_DATA_DIR or out/instrument)\n"
                  "Environment: AFM_INSTRUMENT, AFM_DDS_DOMAIN, AFM_DDS_INTERFACES, AFM_DDS_PEERS, AFM_DATA_DIR.\n");
      return 0;
    } else if (a == "--data" && i + 1 < argc) {
      data = argv[++i];
    } else {
      std::fprintf(stderr, "afm-scan: unknown option '%s' (see --help)\n", a.c_str());
      return 2;
    }
  }
  auto cfg = transport::DdsConfig::FromEnv();
  if (!cfg.ok()) {
    std::fprintf(stderr, "afm-scan: %s\n", cfg.message().c_str());
    return 2;
  }
  if (auto st = transport::InitShm(std::string(kSvc) + "-" + cfg->instrument); !st.ok()) {
    std::fprintf(stderr, "afm-scan: %s\n", st.message().c_str());
    return 1;
  }
  auto node = transport::DdsNode::Create(*cfg, kSvc);
  if (!node.ok()) {
    std::fprintf(stderr, "afm-scan: %s\n", node.message().c_str());
    return 1;
  }
  ScanService svc(node->get(), data);
  if (auto st = svc.Init(); !st.ok()) {
    std::fprintf(stderr, "afm-scan: %s\n", st.message().c_str());
    return 1;
  }
  AFM_LOG(kSvc, "ready (instrument %s, DDS domain %d, data %s)", cfg->instrument.c_str(), cfg->domain_id, data.c_str());
  svc.Loop();
  AFM_LOG(kSvc, "stopped");
  return 0;
}

}  // namespace

int main(int argc, char** argv) { return Main(argc, argv); }
