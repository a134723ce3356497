// The jobs of one instrument: accepted jobs in acceptance order, the one running, and the
// finished ones of this session, each with its state. Submissions and cancellations are decisions
// on the queue's state (no messages here: a service turns the answers into its replies). Every
// accepted job is in the Store's journal before Submit returns its acceptance. Bounded: at most
// AdmissionOptions::queue_capacity unfinished jobs (past it: Refusal::kQueueFull), and the last
// retained_finished finished jobs in memory (older ones are found through the store's tombstone,
// Store::FindRetired). Thread-safe (the command thread and the worker of a service share it).
#pragma once
#include <cstdint>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/jobs/admission.hpp"
#include "afm/jobs/store.hpp"

namespace afm::jobs {

class Queue {
 public:
  // files: the names a job may use (null: any path); o: the ceilings (valid, IsValid).
  explicit Queue(Store* store, AdmissionOptions o = {}, const PathPolicy* files = nullptr) : store_(store), o_(o), files_(files) {}
  // The journal's jobs, queued again in their order; returns what was recovered and skipped.
  Store::Recovered Recover();

  struct SubmitAnswer {
    bool accepted = false;
    Refusal refusal = Refusal::kNone;
    std::string reason;     // why refused (names the field, the limit and the value)
    uint32_t position = 0;  // jobs before it (the running one included)
    JobRecord record;       // the accepted job
  };
  // Refuses an unsafe or already used id (also one retired in an earlier session), a full queue,
  // a document over the JSON limits or not an afm-job/1 job, names outside the allowed folders,
  // a job over the ceilings or with an unknown controller (CheckAdmission), or a job the store
  // cannot persist; the reason names the field.
  SubmitAnswer Submit(const std::string& id, const std::string& client, const std::string& job_json);

  enum class CancelAction { kNone, kCancelledQueued, kStopRunning };
  struct CancelAnswer {
    CancelAction action = CancelAction::kNone;
    JobRecord record;    // kCancelledQueued: the job, now cancelled
    std::string run_id;  // kStopRunning: the plant run to stop
  };
  // A queued job is cancelled at once (it leaves the journal); the running one, also while it
  // waits to run again, is asked to stop (cancel_requested()).
  CancelAnswer Cancel(const std::string& id);

  // The next queued job becomes the running one (nullopt: none queued).
  std::optional<std::string> StartNext();
  void EndRunning();
  void SetRunId(const std::string& run_id);
  bool cancel_requested() const;
  void ClearCancel();

  // Applies f to the job's record; returns the record after it.
  template <class F>
  JobRecord Update(const std::string& id, F f) {
    std::lock_guard<std::mutex> l(mu_);
    JobRecord& e = jobs_[id];
    f(e);
    return e;
  }
  // The job ends in a final state (it leaves the journal, Store::Retire); returns its record. The
  // oldest finished jobs beyond retained_finished leave the memory.
  JobRecord Finish(const std::string& id, JobState state, const std::string& reason);
  // This session's job, or a retired one of an earlier session (the store's), or nullopt.
  std::optional<JobRecord> Find(const std::string& id) const;
  // The jobs (all, or the one named) in acceptance order as a JSON array of
  // {"job_id", "state", "line", "lines", "progress", "eta_s", "reason", "out_dir", "client_id"}.
  Json List(const std::string& only_id) const;
  // "running <id>, queued <n>" or "idle, queued <n>"; busy: a job runs.
  std::string Describe(bool* busy) const;

 private:
  void RetainFinished(const std::string& id);  // under mu_
  Store* store_;
  AdmissionOptions o_;
  const PathPolicy* files_;
  mutable std::mutex mu_;
  std::deque<std::string> finished_;  // finished jobs in memory, oldest first
  std::map<std::string, JobRecord> jobs_;
  std::deque<std::string> queue_;
  std::string running_, run_id_;
  bool cancel_requested_ = false;
  uint64_t next_order_ = 0;
};

}  // namespace afm::jobs
