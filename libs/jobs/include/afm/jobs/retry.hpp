// When afm-scan runs a job again, and every bound of its waits. A job interrupted by the
// instrument (state.hpp Fault: a service killed or frozen, a lost plan or block, a refused write
// of the data folder, afm-scan itself restarted) stays accepted and runs again from its start (a
// new plant run) once afm-plant, and afm-controller if it sends heartbeats, are back, up to
// max_attempts attempts (counted across restarts of afm-scan: a job that stops afm-scan every
// time ends failed); a job with "interruption": "fail" ends failed at its first interruption;
// other failures are final.
#pragma once
#include <optional>
#include <string>

#include "afm/jobs/state.hpp"

namespace afm::jobs {

struct RetryOptions {
  int max_attempts = 4;                    // attempts of one job, [1, 100]
  double backoff_first_s = 2.0;            // wait before attempt 2, doubled for each further
                                           // attempt (2, 4, 8 s), (0, 600] s
  double peer_fresh_s = 2.5;               // a service is up when its last heartbeat is younger, (0, 60] s
  double retry_poll_s = 0.2;               // status refresh while waiting to retry, (0, 10] s
  double plant_match_timeout_s = 10.0;     // wait for afm-plant's PlantRun reader, (0, 600] s
  double plant_silence_s = 30.0;           // no status, no record block and no progress in afm-plant's
                                           // heartbeat (samples of the run): silent, (0, 3600] s
  double plant_heartbeat_timeout_s = 6.0;  // no heartbeat of afm-plant during a run: stopped, (0, 600] s
  double block_wait_s = 0.02;              // one wait for a record block, (0, 1] s
  double idle_poll_s = 0.02;               // wait for commands / the next queued job, (0, 1] s
  double stop_retract_wait_s = 10.0;       // afm-scan stopping: wait for the end of the cancelled plant run (Z retracted), (0, 120] s
  // False with *error naming the field and its allowed range.
  bool IsValid(std::string* error) const;
};

// One step of a job waiting to run again.
struct RetryWait {
  enum Step { kWait, kRun, kCancelled } step = kWait;
  std::string reason;  // kWait: what it waits for; kCancelled: the job's final reason
};

class RetryPolicy {
 public:
  explicit RetryPolicy(const RetryOptions& o) : o_(o) {}
  const RetryOptions& options() const { return o_; }
  // After attempt `attempt` (1-based) ended with fault f: run it again?
  bool ShouldRetry(int attempt, Fault f) const { return IsInstrumentFault(f) && attempt < o_.max_attempts; }
  // After attempt `attempt` was interrupted (fault f, described by `fault`): nullopt to run it
  // again (ShouldRetry), else the reason the job fails with.
  std::optional<std::string> FailureAfter(int attempt, Fault f, const std::string& fault, bool fail_on_interruption) const;
  // The least wait after attempt `attempt` before the next one, s.
  double BackoffS(int attempt) const { return o_.backoff_first_s * static_cast<double>(1 << (attempt - 1)); }
  // While waiting to retry: true when the next attempt starts now (the back-off is over and the
  // services it needs are up).
  bool ReadyToRetry(int attempt, double waited_s, bool plant_up, bool controller_up) const {
    return plant_up && controller_up && waited_s > BackoffS(attempt);
  }
  // While waiting after attempt `attempt` (interrupted by `fault`) for waited_s: cancelled (a
  // cancel was requested), run (ReadyToRetry) or wait (WaitingReason).
  RetryWait WaitStep(int attempt, const std::string& fault, double waited_s, bool cancel_requested, bool plant_up,
                     bool controller_up) const;
  // The reasons shown for a job meanwhile and at the end.
  std::string WaitingReason(int attempt, const std::string& fault, bool plant_up, bool controller_up) const;
  std::string ExhaustedReason(int attempt, const std::string& fault) const;
  static std::string CancelledWhileWaitingReason(int attempt, const std::string& fault);

 private:
  RetryOptions o_;
};

}  // namespace afm::jobs
