// The jobs of one instrument: accepted jobs in acceptance order, the one running, and the
// finished ones of this session, each with its state. Submissions and cancellations are decisions
// on the queue's state (no messages here: a service turns the answers into its replies). Every
// accepted job is in the Store's journal before Submit returns its acceptance. Bounded: at most
// AdmissionOptions::queue_capacity unfinished jobs (past it: Refusal::kQueueFull), and the last
// retained_finished finished jobs in memory (older ones are found through the store's tombstone,
// Store::FindRetired). Thread-safe (the command thread and the worker of a service share it).
//
// Submission is idempotent. A job id names one document for the life of the data folder (the
// journal and the store's tombstones keep its DocumentHash across restarts):
//  - a new id: journalled, then accepted at the end of the queue;
//  - a known id (queued, running, finished in this session or retired in an earlier one) with the
//    same document: accepted again with duplicate = true and nothing journalled; record is the
//    job's current record and position its current place (jobs before it, the running one
//    included; 0 while it runs or once it is final). The service answers it as the first time and
//    sends the current status (and the result of a final job), so a repeated `afm submit --wait`
//    waits for, or gets, the same job;
//  - a known id with another document: refused, the reason names job_id and says the document
//    differs (with both hashes). A retired job's results are never overwritten.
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

// A job's record as its attempt moves it (pure; a service applies them with Queue::Update and
// publishes the record after each).
void MarkEngaging(JobRecord& j);       // an attempt starts: kEngaging, progress 0
void MarkRasterStarted(JobRecord& j);  // kScanning, line 0
void MarkRetracting(JobRecord& j);     // kRetracting
// The job's auto_tune runs (before its plant run; kEngaging): reason says so ("auto_tune: ..."),
// and is cleared by MarkTuned when the tuned job starts.
void MarkTuning(JobRecord& j);
void MarkTuned(JobRecord& j);
// Line `line` of `lines` finished: kScanning, line + 1 lines done, eta_s to the end of the raster.
void MarkLineFinished(JobRecord& j, int line, int lines, double eta_s);
// Waiting to run again (RetryWait::reason): kQueued.
void MarkWaiting(JobRecord& j, const std::string& reason);

class Queue {
 public:
  // files: the names a job may use (null: any path); o: the ceilings (valid, IsValid).
  explicit Queue(Store* store, AdmissionOptions o = {}, const PathPolicy* files = nullptr) : store_(store), o_(o), files_(files) {}
  const AdmissionOptions& admission() const { return o_; }
  // The journal's jobs, queued again in their order; returns what was recovered and skipped.
  Store::Recovered Recover();

  struct SubmitAnswer {
    bool accepted = false;
    Refusal refusal = Refusal::kNone;
    bool duplicate = false;  // accepted before (same id, same document): nothing new journalled
    std::string reason;      // why refused (names the field, the limit and the value); a duplicate: that it was accepted before
    uint32_t position = 0;   // jobs before it (the running one included)
    JobRecord record;        // the accepted job (a duplicate: its current record)
    // The service's log line: "accepted|again|refused <id> from <client> (position N | refusal) reason"
    // (id and client cut to 63 characters, the reason to 300).
    std::string Describe(const std::string& id, const std::string& client) const;
    // A duplicate of a finished job: the client is answered its result again, as the first time.
    bool ResendsResult() const { return accepted && duplicate && IsFinal(record.state); }
  };
  // Refuses an unsafe id, an id used with another document (also one retired in an earlier session),
  // a full queue, a document over the JSON limits or not an afm-job/1 job, names outside the allowed
  // folders, a job over the ceilings or with an unknown controller (CheckAdmission), or a job the
  // store cannot persist; the reason names the field.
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
  // An attempt of the job starts: its attempt count goes up by one and is journalled (Store::Accept)
  // before the attempt runs. *attempt: the attempt's number (1-based, counted across restarts).
  Status BeginAttempt(const std::string& id, int* attempt);
  void EndRunning();
  void SetRunId(const std::string& run_id);
  bool cancel_requested() const;
  // cancel_requested(), cleared.
  bool TakeCancel();

  // Applies f to the job's record; returns the record after it.
  template <class F>
  JobRecord Update(const std::string& id, F f) {
    std::lock_guard<std::mutex> l(mu_);
    JobRecord& e = jobs_[id];
    f(e);
    return e;
  }
  // The job ends in a final state (it leaves the journal, Store::Retire); returns its record.
  // The oldest finished jobs beyond retained_finished leave the memory.
  // incomplete_attempt > 0: it ends without its result after that (interrupted) attempt: the lines
  // that attempt persisted are marked incomplete in its folder (Store::MarkIncomplete), which
  // becomes its out_dir (a JobResult carries incomplete.json and partial_lines.jsonl).
  JobRecord Finish(const std::string& id, JobState state, const std::string& reason, int incomplete_attempt = 0);
  // This session's job, or a retired one of an earlier session (the store's), or nullopt.
  std::optional<JobRecord> Find(const std::string& id) const;
  // The answer to a query for the job's result: a final job's record; a job not final yet with its
  // current state (queued ... retracting), out_dir empty and reason "not finished: <state>..."; an
  // unknown id as kUnknown, reason "no such job on this instrument". A client waiting for the job
  // ends only on a final state (cli/cmd_submit.cpp).
  JobRecord ResultAnswer(const std::string& id) const;
  // The jobs (all, or the one named) in acceptance order as a JSON array of
  // {"job_id", "state", "line", "lines", "progress", "eta_s", "reason", "out_dir", "client_id", "attempts"}.
  Json List(const std::string& only_id) const;
  // "running <id>, queued <n>" or "idle, queued <n>"; busy: a job runs.
  std::string Describe(bool* busy) const;

 private:
  void RetainFinished(const std::string& id);  // under mu_
  // True when id is known (this session's or a retired job): *a is the answer (a duplicate, or
  // refused for another document).
  bool Known(const std::string& id, const std::string& hash, SubmitAnswer* a) const;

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
