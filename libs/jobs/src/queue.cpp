#include "afm/jobs/queue.hpp"

#include <algorithm>

#include "afm/core/json_limits.hpp"
#include "afm/jobs/wire.hpp"
#include "afm/scan/job.hpp"

namespace afm::jobs {

Store::Recovered Queue::Recover() {
  Store::Recovered r = store_->Recover();
  std::lock_guard<std::mutex> l(mu_);
  next_order_ = std::max(next_order_, r.next_order);
  for (const JobRecord& e : r.jobs) {
    jobs_[e.id] = e;
    queue_.push_back(e.id);
  }
  return r;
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
  {
    std::lock_guard<std::mutex> l(mu_);
    if (jobs_.count(id)) return refuse(Refusal::kDuplicateId, "job_id: '" + id + "' was already submitted");
    const size_t unfinished = queue_.size() + (running_.empty() ? 0 : 1);
    if (unfinished >= static_cast<size_t>(o_.queue_capacity))
      return refuse(Refusal::kQueueFull, "queue_full: " + std::to_string(unfinished) + " unfinished jobs, the limit " +
                                             std::to_string(o_.queue_capacity) + " (queue_capacity); submit again later");
  }
  if (store_->FindRetired(id)) return refuse(Refusal::kDuplicateId, "job_id: '" + id + "' was already submitted");
  // Size and depth first (non-recursive pre-scan): nothing deeper than the limit is parsed, copied,
  // dumped or persisted.
  if (auto st = CheckJsonText(job_json, o_.json, "job"); !st.ok()) return refuse(Refusal::kLimit, st.message());
  auto doc = ParseJsonText(job_json, o_.json, "job");
  if (!doc.ok()) return refuse(Refusal::kInvalidJob, doc.message());
  auto job = scan::Job::FromJson(*doc, "job", files_);
  if (!job.ok()) return refuse(Refusal::kInvalidJob, job.message());
  if (auto st = CheckAdmission(*job, o_); !st.ok())
    return refuse(st.code() == StatusCode::kResourceExhausted ? Refusal::kLimit : Refusal::kInvalidJob, st.message());
  JobRecord e;
  e.id = id;
  e.client = client;
  e.document = doc->dump();
  e.lines = job->scan.lines;
  std::lock_guard<std::mutex> l(mu_);
  if (jobs_.count(id)) return refuse(Refusal::kDuplicateId, "job_id: '" + id + "' was already submitted");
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
    store_->Retire(e);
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

void Queue::ClearCancel() {
  std::lock_guard<std::mutex> l(mu_);
  cancel_requested_ = false;
}

JobRecord Queue::Finish(const std::string& id, JobState state, const std::string& reason) {
  std::lock_guard<std::mutex> l(mu_);
  JobRecord& j = jobs_[id];
  j.state = state;
  j.reason = reason;
  j.eta_s = 0;
  if (state == JobState::kDone) j.progress = 1;
  store_->Retire(j);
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
                    {"client_id", e->client}});
  return list;
}

std::string Queue::Describe(bool* busy) const {
  std::lock_guard<std::mutex> l(mu_);
  *busy = !running_.empty();
  return (*busy ? "running " + running_ : std::string("idle")) + ", queued " + std::to_string(queue_.size());
}

}  // namespace afm::jobs
