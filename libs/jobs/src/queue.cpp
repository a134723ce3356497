#include "afm/jobs/queue.hpp"

#include <algorithm>

#include "afm/core/json_limits.hpp"
#include "afm/jobs/wire.hpp"
#include "afm/scan/job.hpp"

namespace afm::jobs {

void MarkEngaging(JobRecord& j) {
  j.state = JobState::kEngaging;
  j.progress = 0;
}

void MarkRasterStarted(JobRecord& j) {
  j.state = JobState::kScanning;
  j.line = 0;
}

void MarkRetracting(JobRecord& j) { j.state = JobState::kRetracting; }

void MarkTuning(JobRecord& j) {
  j.state = JobState::kEngaging;
  j.reason = "auto_tune: measuring the instrument (approach, in-contact FRF; thesis 6.5)";
}

void MarkTuned(JobRecord& j) {
  j.state = JobState::kEngaging;
  j.reason.clear();
}

void MarkLineFinished(JobRecord& j, int line, int lines, double eta_s) {
  j.state = JobState::kScanning;
  j.line = line + 1;
  j.progress = static_cast<double>(line + 1) / lines;
  j.eta_s = eta_s;
}

void MarkWaiting(JobRecord& j, const std::string& reason) {
  j.state = JobState::kQueued;
  j.reason = reason;
}

Store::Recovered Queue::Recover() {
  Store::Recovered r = store_->Recover();
  std::lock_guard<std::mutex> l(mu_);
  next_order_ = std::max(next_order_, r.next_order);
  for (JobRecord e : r.jobs) {
    if (e.attempts > 0) e.reason = "recovered from the journal after " + std::to_string(e.attempts) + " attempt(s)";
    queue_.push_back(e.id);
    jobs_[e.id] = std::move(e);
  }
  return r;
}

std::string Queue::SubmitAnswer::Describe(const std::string& id, const std::string& client) const {
  const char* outcome = !accepted ? "refused" : (duplicate ? "again" : "accepted");
  const std::string tag = accepted ? "position " + std::to_string(position) : ToWire(refusal);
  return std::string(outcome) + " " + id.substr(0, 63) + " from " + client.substr(0, 63) + " (" + tag + ") " + reason.substr(0, 300);
}

Queue::SubmitAnswer Queue::Submit(const std::string& id, const std::string& client, const std::string& job_json) {
  SubmitAnswer a;
  auto refuse = [&](Refusal r, std::string why) {
    a.refusal = r;
    a.reason = std::move(why);
    return a;
  };
  if (!IsSafeJobId(id))
    return refuse(Refusal::kUnsafeId, "job_id: '" + id.substr(0, 80) + "' (allowed: 1 to 63 of A-Z a-z 0-9 - _ ., not starting with .)");
  if (!IsValidClientId(client))
    return refuse(Refusal::kUnsafeId, "client_id: " + std::to_string(client.size()) + " bytes (allowed: 1 to " +
                                          std::to_string(kMaxClientIdLength) + " printable ASCII characters, 0x21 to 0x7e)");
  // Size and depth first (non-recursive pre-scan): nothing deeper than the limit is parsed, copied,
  // dumped or persisted.
  if (auto st = CheckJsonText(job_json, o_.json, "job"); !st.ok()) return refuse(Refusal::kLimit, st.message());
  auto doc = ParseJsonText(job_json, o_.json, "job");
  if (!doc.ok()) return refuse(Refusal::kInvalidJob, doc.message());
  const std::string canonical = doc->dump();
  const std::string hash = DocumentHash(canonical);
  if (Known(id, hash, &a)) {
    if (!a.accepted) a.refusal = Refusal::kDuplicateId;
    return a;
  }
  {
    std::lock_guard<std::mutex> l(mu_);
    const size_t unfinished = queue_.size() + (running_.empty() ? 0 : 1);
    if (unfinished >= static_cast<size_t>(o_.queue_capacity))
      return refuse(Refusal::kQueueFull, "queue_full: " + std::to_string(unfinished) + " unfinished jobs, the limit " +
                                             std::to_string(o_.queue_capacity) + " (queue_capacity); submit again later");
  }
  auto job = scan::Job::FromJson(*doc, "job", files_);
  if (!job.ok()) return refuse(Refusal::kInvalidJob, job.message());
  if (auto st = CheckAdmission(*job, o_, static_cast<double>(store_->UsedBytes())); !st.ok())
    return refuse(st.code() == StatusCode::kResourceExhausted ? Refusal::kLimit : Refusal::kInvalidJob, st.message());
  JobRecord e;
  e.id = id;
  e.client = client;
  e.document = canonical;
  e.document_hash = hash;
  e.lines = job->scan.lines;
  e.fail_on_interruption = job->interruption == "fail";
  e.resume_on_interruption = job->interruption == "resume";
  std::lock_guard<std::mutex> l(mu_);
  if (jobs_.count(id)) return refuse(Refusal::kDuplicateId, "job_id: '" + id + "' was submitted at the same time");
  e.order = next_order_++;
  if (auto st = store_->Accept(e); !st.ok()) return refuse(Refusal::kStore, st.message());
  a.position = static_cast<uint32_t>(queue_.size() + (running_.empty() ? 0 : 1));
  jobs_[e.id] = e;
  queue_.push_back(e.id);
  a.accepted = true;
  a.record = e;
  return a;
}

void Queue::RetainFinished(const std::string& id) {
  finished_.push_back(id);
  while (finished_.size() > static_cast<size_t>(o_.retained_finished)) {
    jobs_.erase(finished_.front());
    finished_.pop_front();
  }
}

bool Queue::Known(const std::string& id, const std::string& hash, SubmitAnswer* a) const {
  std::optional<JobRecord> known;
  {
    std::lock_guard<std::mutex> l(mu_);
    auto it = jobs_.find(id);
    if (it != jobs_.end()) {
      known = it->second;
      if (!IsFinal(known->state) && running_ != id) {
        const auto q = std::find(queue_.begin(), queue_.end(), id);
        a->position = static_cast<uint32_t>((q - queue_.begin()) + (running_.empty() ? 0 : 1));
      }
    }
  }
  if (!known) known = store_->FindRetired(id);
  if (!known) return false;
  if (known->document_hash != hash) {
    a->reason = "job_id: '" + id + "' was already submitted with a different document (" +
                (known->document_hash.empty() ? std::string("not known") : known->document_hash) + ", this one " + hash +
                "); a job id is never reused: choose another";
    return true;
  }
  a->accepted = true;
  a->duplicate = true;
  a->record = *known;
  a->reason = std::string("already accepted with this document (") + ToWire(known->state) + ")";
  return true;
}

Queue::CancelAnswer Queue::Cancel(const std::string& id) {
  CancelAnswer a;
  std::lock_guard<std::mutex> l(mu_);
  auto it = jobs_.find(id);
  if (it == jobs_.end()) return a;
  JobRecord& e = it->second;
  // The running job first: it may show "queued" while it waits to be run again.
  if (running_ != e.id && e.state == JobState::kQueued) {
    queue_.erase(std::remove(queue_.begin(), queue_.end(), e.id), queue_.end());
    e.state = JobState::kCancelled;
    e.reason = "cancelled before it started";
    if (auto st = store_->Retire(e); !st.ok()) e.reason += "; not retired: " + st.message();
    a.action = CancelAction::kCancelledQueued;
    a.record = e;
    RetainFinished(id);
  } else if (running_ == e.id) {
    cancel_requested_ = true;
    a.action = CancelAction::kStopRunning;
    a.run_id = run_id_;
  }
  return a;
}

Status Queue::BeginAttempt(const std::string& id, int* attempt) {
  std::lock_guard<std::mutex> l(mu_);
  JobRecord& e = jobs_[id];
  *attempt = ++e.attempts;
  return store_->Accept(e);
}

std::optional<std::string> Queue::StartNext() {
  std::lock_guard<std::mutex> l(mu_);
  if (queue_.empty()) return std::nullopt;
  running_ = queue_.front();
  queue_.pop_front();
  cancel_requested_ = false;
  return running_;
}

void Queue::EndRunning() {
  std::lock_guard<std::mutex> l(mu_);
  running_.clear();
}

void Queue::SetRunId(const std::string& run_id) {
  std::lock_guard<std::mutex> l(mu_);
  run_id_ = run_id;
}

bool Queue::cancel_requested() const {
  std::lock_guard<std::mutex> l(mu_);
  return cancel_requested_;
}

bool Queue::TakeCancel() {
  std::lock_guard<std::mutex> l(mu_);
  const bool c = cancel_requested_;
  cancel_requested_ = false;
  return c;
}

JobRecord Queue::Finish(const std::string& id, JobState state, const std::string& reason, int incomplete_attempt) {
  std::lock_guard<std::mutex> l(mu_);
  JobRecord& j = jobs_[id];
  j.state = state;
  j.reason = reason;
  if (incomplete_attempt > 0) {
    if (auto st = store_->MarkIncomplete(j, incomplete_attempt); st.ok())
      j.out_dir = store_->JobDir(id);
    else
      j.reason += "; not marked incomplete: " + st.message();
  }
  j.eta_s = 0;
  if (state == JobState::kDone) j.progress = 1;
  if (auto st = store_->Retire(j); !st.ok()) j.reason += (j.reason.empty() ? "" : "; ") + ("not retired: " + st.message());
  const JobRecord done = j;
  RetainFinished(id);
  return done;
}

std::optional<JobRecord> Queue::Find(const std::string& id) const {
  {
    std::lock_guard<std::mutex> l(mu_);
    auto it = jobs_.find(id);
    if (it != jobs_.end()) return it->second;
  }
  return store_->FindRetired(id);
}

JobRecord Queue::ResultAnswer(const std::string& id) const {
  std::optional<JobRecord> f = Find(id);
  if (!f) {
    JobRecord u;
    u.id = id;
    u.state = JobState::kUnknown;
    u.reason = "no such job on this instrument";
    return u;
  }
  if (IsFinal(f->state)) return *f;
  std::string where = ToWire(f->state);
  if (f->state == JobState::kScanning && f->lines > 0)
    where += ", line " + std::to_string(std::max(f->line, 0)) + " of " + std::to_string(f->lines);
  f->reason = "not finished: " + where + (f->reason.empty() ? "" : " (" + f->reason + ")");
  f->out_dir.clear();
  return *f;
}

Json Queue::List(const std::string& only_id) const {
  Json list = Json::array();
  std::lock_guard<std::mutex> l(mu_);
  std::vector<const JobRecord*> v;
  for (auto& kv : jobs_)
    if (only_id.empty() || kv.first == only_id) v.push_back(&kv.second);
  std::sort(v.begin(), v.end(), [](auto* a, auto* b) { return a->order < b->order; });
  for (auto* e : v)
    list.push_back({{"job_id", e->id},
                    {"state", ToWire(e->state)},
                    {"line", e->line},
                    {"lines", e->lines},
                    {"progress", e->progress},
                    {"eta_s", e->eta_s},
                    {"reason", e->reason},
                    {"out_dir", e->out_dir},
                    {"client_id", e->client},
                    {"attempts", e->attempts}});
  return list;
}

std::string Queue::Describe(bool* busy) const {
  std::lock_guard<std::mutex> l(mu_);
  *busy = !running_.empty();
  return (*busy ? "running " + running_ : std::string("idle")) + ", queued " + std::to_string(queue_.size());
}

}  // namespace afm::jobs
