// A log for a real-time thread (issue 15, "a real-time safe logger"): Log() formats the line
// into a slot of a fixed ring - no allocation, no lock, no system call, never blocks - and a
// drain thread of the normal scheduler writes the lines out as AFM_LOG does ("[<tag>] text" on
// stdout, flushed). One writer thread per RtLog (the loop's); a full ring drops the line and
// counts it, and the next line written out says how many were dropped. Lines longer than
// kLineBytes - 1 are cut. Formats: integers, strings and characters (glibc's vsnprintf does not
// allocate for them; floating-point conversions may, and are not for the loop).
#pragma once
#include <atomic>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <thread>

namespace afm {

class RtLog {
 public:
  static constexpr size_t kSlots = 256;
  static constexpr size_t kLineBytes = 240;

  explicit RtLog(const char* tag, FILE* out = stdout) : tag_(tag), out_(out) {}
  ~RtLog() { Stop(); }
  RtLog(const RtLog&) = delete;
  RtLog& operator=(const RtLog&) = delete;

  // From the one writer thread. False: the ring was full, the line dropped (counted).
  bool Log(const char* fmt, ...) noexcept __attribute__((format(printf, 2, 3)));
  // Writes out every line logged so far; returns how many. From one thread at a time (the
  // drain thread, or the owner after Stop).
  size_t Drain();
  // A drain thread, every period_ms, until Stop (which drains what is left).
  void Start(int period_ms = 20);
  void Stop();
  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  struct Slot {
    char text[kLineBytes];
  };
  const char* tag_;
  FILE* out_;
  Slot ring_[kSlots];
  std::atomic<uint64_t> head_{0}, tail_{0};  // written (writer), taken (drain)
  std::atomic<uint64_t> dropped_{0};
  uint64_t reported_dropped_ = 0;  // drain side
  std::atomic<bool> run_{false};
  std::thread drain_;
};

}  // namespace afm
