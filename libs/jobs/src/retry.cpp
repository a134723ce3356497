#include "afm/jobs/retry.hpp"

namespace afm::jobs {
namespace {

bool InRange(double v, double lo, double hi, bool lo_open, const char* name, const char* range, std::string* error) {
  if ((lo_open ? v > lo : v >= lo) && v <= hi) return true;
  if (error) *error = std::string("retry.") + name + ": " + std::to_string(v) + " (allowed " + range + ")";
  return false;
}

}  // namespace

bool RetryOptions::IsValid(std::string* error) const {
  return InRange(max_attempts, 1, 100, false, "max_attempts", "[1, 100]", error) &&
         InRange(backoff_first_s, 0, 600, true, "backoff_first_s", "(0, 600] s", error) &&
         InRange(peer_fresh_s, 0, 60, true, "peer_fresh_s", "(0, 60] s", error) &&
         InRange(retry_poll_s, 0, 10, true, "retry_poll_s", "(0, 10] s", error) &&
         InRange(plant_match_timeout_s, 0, 600, true, "plant_match_timeout_s", "(0, 600] s", error) &&
         InRange(plant_silence_s, 0, 3600, true, "plant_silence_s", "(0, 3600] s", error) &&
         InRange(plant_heartbeat_timeout_s, 0, 600, true, "plant_heartbeat_timeout_s", "(0, 600] s", error) &&
         InRange(block_wait_s, 0, 1, true, "block_wait_s", "(0, 1] s", error) &&
         InRange(idle_poll_s, 0, 1, true, "idle_poll_s", "(0, 1] s", error) &&
         InRange(stop_retract_wait_s, 0, 120, true, "stop_retract_wait_s", "(0, 120] s", error);
}

std::string RetryPolicy::WaitingReason(int attempt, const std::string& fault, bool plant_up, bool controller_up) const {
  const std::string waiting = !plant_up ? "afm-plant" : !controller_up ? "afm-controller" : "";
  return "attempt " + std::to_string(attempt) + " of " + std::to_string(o_.max_attempts) + " interrupted: " + fault +
         (waiting.empty() ? "; retrying" : "; waiting for " + waiting);
}

std::optional<std::string> RetryPolicy::FailureAfter(int attempt, Fault f, const std::string& fault, bool fail_on_interruption) const {
  if (fail_on_interruption && IsInstrumentFault(f))
    return "interrupted (interruption: fail), attempt " + std::to_string(attempt) + ": " + fault;
  if (ShouldRetry(attempt, f)) return std::nullopt;
  return ExhaustedReason(attempt, fault);
}

RetryWait RetryPolicy::WaitStep(int attempt, const std::string& fault, double waited_s, bool cancel_requested, bool plant_up,
                                bool controller_up) const {
  if (cancel_requested) return {RetryWait::kCancelled, CancelledWhileWaitingReason(attempt, fault)};
  if (ReadyToRetry(attempt, waited_s, plant_up, controller_up)) return {RetryWait::kRun, ""};
  return {RetryWait::kWait, WaitingReason(attempt, fault, plant_up, controller_up)};
}

std::string RetryPolicy::ExhaustedReason(int attempt, const std::string& fault) const {
  return "interrupted " + std::to_string(attempt) + " times; last: " + fault;
}

std::string RetryPolicy::CancelledWhileWaitingReason(int attempt, const std::string& fault) {
  return "cancelled while waiting to retry (attempt " + std::to_string(attempt) + ": " + fault + ")";
}

}  // namespace afm::jobs
