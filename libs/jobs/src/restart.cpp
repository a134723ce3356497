#include "afm/jobs/restart.hpp"

#include <algorithm>
#include <cmath>

#include "afm/core/validate.hpp"

namespace afm::jobs {

bool RestartOptions::IsValid(std::string* why) const {
  auto bad = [&](const char* f, double v, double lo, double hi) {
    *why = std::string("restart.") + f + ": value " + FormatNumber(v) + " out of range " + FormatRange(lo, hi);
    return false;
  };
  if (!(initial_backoff_s >= 0 && initial_backoff_s <= 60)) return bad("initial_backoff_s", initial_backoff_s, 0, 60);
  if (!(max_backoff_s >= initial_backoff_s && max_backoff_s <= 3600)) return bad("max_backoff_s", max_backoff_s, initial_backoff_s, 3600);
  if (!(stable_after_s >= 1 && stable_after_s <= 86400)) return bad("stable_after_s", stable_after_s, 1, 86400);
  return true;
}

double RestartBackoff::OnExit(double started_s, double exited_s) {
  ++restarts_;
  in_a_row_ = (exited_s - started_s >= o_.stable_after_s) ? 1 : in_a_row_ + 1;
  const double d = o_.initial_backoff_s * std::ldexp(1.0, std::min(in_a_row_ - 1, 30));
  return std::min(d, o_.max_backoff_s);
}

}  // namespace afm::jobs
