// When afm-scan runs a job again, and every bound of its waits. A job interrupted by the
// instrument (state.hpp Fault: a service killed or frozen, a lost plan or block) stays accepted
// and runs again from its start (a new plant run) once afm-plant, and afm-controller if it sends
// heartbeats, are back, up to max_attempts attempts; other failures are final.
#pragma once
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
  double plant_silence_s = 30.0;           // no status and no record block: afm-plant silent, (0, 3600] s
  double plant_heartbeat_timeout_s = 6.0;  // no heartbeat of afm-plant during a run: stopped, (0, 600] s
  double block_wait_s = 0.02;              // one wait for a record block, (0, 1] s
  double idle_poll_s = 0.02;               // wait for commands / the next queued job, (0, 1] s
  // False with *error naming the field and its allowed range.
  bool IsValid(std::string* error) const;
};

class RetryPolicy {
 public:
  explicit RetryPolicy(const RetryOptions& o) : o_(o) {}
  const RetryOptions& options() const { return o_; }
  // After attempt `attempt` (1-based) ended with fault f: run it again?
  bool ShouldRetry(int attempt, Fault f) const { return IsInstrumentFault(f) && attempt < o_.max_attempts; }
  // The least wait after attempt `attempt` before the next one, s.
  double BackoffS(int attempt) const { return o_.backoff_first_s * static_cast<double>(1 << (attempt - 1)); }
  // While waiting to retry: true when the next attempt starts now (the back-off is over and the
  // services it needs are up).
  bool ReadyToRetry(int attempt, double waited_s, bool plant_up, bool controller_up) const {
    return plant_up && controller_up && waited_s > BackoffS(attempt);
  }
  // The reasons shown for a job meanwhile and at the end.
  std::string WaitingReason(int attempt, const std::string& fault, bool plant_up, bool controller_up) const;
  std::string ExhaustedReason(int attempt, const std::string& fault) const;
  static std::string CancelledWhileWaitingReason(int attempt, const std::string& fault);

 private:
  RetryOptions o_;
};

}  // namespace afm::jobs
