// The real-time thread's log: contracts in afm/core/rt_log.hpp.
#include "afm/core/rt_log.hpp"

#include <chrono>

namespace afm {

bool RtLog::Log(const char* fmt, ...) noexcept {
  const uint64_t h = head_.load(std::memory_order_relaxed);
  if (h - tail_.load(std::memory_order_acquire) >= kSlots) {
    dropped_.fetch_add(1, std::memory_order_relaxed);
    return false;
  }
  va_list ap;
  va_start(ap, fmt);
  std::vsnprintf(ring_[h % kSlots].text, kLineBytes, fmt, ap);
  va_end(ap);
  head_.store(h + 1, std::memory_order_release);
  return true;
}

size_t RtLog::Drain() {
  size_t n = 0;
  const uint64_t h = head_.load(std::memory_order_acquire);
  for (uint64_t t = tail_.load(std::memory_order_relaxed); t < h; ++t, ++n) {
    std::fprintf(out_, "[%s] %s\n", tag_, ring_[t % kSlots].text);
    tail_.store(t + 1, std::memory_order_release);
  }
  if (const uint64_t d = dropped(); d != reported_dropped_) {
    std::fprintf(out_, "[%s] (%llu log lines of the real-time thread dropped: its log ring was full)\n", tag_,
                 static_cast<unsigned long long>(d - reported_dropped_));
    reported_dropped_ = d;
  }
  if (n > 0) std::fflush(out_);
  return n;
}

void RtLog::Start(int period_ms) {
  if (run_.exchange(true)) return;
  drain_ = std::thread([this, period_ms] {
    while (run_.load()) {
      Drain();
      std::this_thread::sleep_for(std::chrono::milliseconds(period_ms));
    }
  });
}

void RtLog::Stop() {
  if (run_.exchange(false) && drain_.joinable()) drain_.join();
  Drain();
}

}  // namespace afm
