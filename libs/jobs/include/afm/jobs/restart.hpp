// When a supervisor restarts a service that exited (`afm supervise`, left running by `afm up`):
// after a back-off that doubles with each exit in a row and is reset by a run that lasted long
// enough. A service that keeps crashing is restarted every max_backoff_s, never given up: the
// instrument runs unattended, and the operator sees the count in `afm status`.
//
//   delay(k) = min(initial_backoff_s 2^(k-1), max_backoff_s), k = exits in a row (k = 1 after a
//   run of at least stable_after_s).
#pragma once
#include <string>

namespace afm::jobs {

struct RestartOptions {
  double initial_backoff_s = 0.5;  // delay before the first restart, s, [0, 60]
  double max_backoff_s = 30.0;     // the longest delay, s, [initial_backoff_s, 3600]
  double stable_after_s = 60.0;    // a run this long resets the back-off, s, [1, 86400]
  // Ok, or false with *why naming the option and its range.
  bool IsValid(std::string* why) const;
};

class RestartBackoff {
 public:
  explicit RestartBackoff(RestartOptions o = {}) : o_(o) {}
  // The service, started at started_s, exited at exited_s (s, one clock): the delay before its
  // restart, s. Counts the restart.
  double OnExit(double started_s, double exited_s);
  int restarts() const { return restarts_; }  // every exit so far
  int in_a_row() const { return in_a_row_; }  // exits since the last stable run

 private:
  RestartOptions o_;
  int restarts_ = 0, in_a_row_ = 0;
};

}  // namespace afm::jobs
