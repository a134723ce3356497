// Real-time options of a loop thread (issue 15, "Hard real time where the machine allows it"):
// the SCHED_FIFO class, a CPU of its own, memory locked against page faults. Used by the threads
// that answer samples (afm-controller's loop, afm-plant's run thread, the real-time benchmark);
// configured outside the loop (ros2_control: configure and activate, then a real-time update that
// never throws). What the system refuses (no CAP_SYS_NICE, a CPU outside the process's set, a
// memlock limit) is a warning each, and the loop runs on without it.
//
// Spec (`--rt SPEC`, afm up --rt-plant / --rt-controller): comma-separated
//   fifo=P   SCHED_FIFO priority P in [1, 98] (99 is left to the kernel's own threads)
//   cpu=C    pin the thread to CPU C in [0, CPUs-1]
//   mlock    mlockall(MCL_CURRENT | MCL_FUTURE) for the process
// "" or "off": nothing. Example: "fifo=80,cpu=1,mlock".
//
// On a machine whose every CPU runs such a thread nothing else gets a CPU but the kernel's RT
// throttling share (sched_rt_runtime_us, 5 % by default, during which the loop thread is stopped):
// DDS, heartbeats and recorders then wait. docs/services.md "Real-time options" has the measured
// effect on this 2-core machine.
#pragma once
#include <string>
#include <vector>

#include "afm/core/status.hpp"

namespace afm {

struct RealtimeOptions {
  int fifo_priority = 0;     // SCHED_FIFO priority, [1, 98]; 0: the normal scheduler
  int cpu = -1;              // the CPU of the thread, [0, CPUs-1]; -1: any
  bool lock_memory = false;  // mlockall: no page fault in the loop

  bool enabled() const { return fifo_priority > 0 || cpu >= 0 || lock_memory; }
  // field: what the message names ("--rt").
  Status Validate(const std::string& field) const;
  // A spec as above; InvalidArgument naming the field, the item and the allowed range.
  static Result<RealtimeOptions> Parse(const std::string& spec, const std::string& field);
  std::string ToString() const;  // the spec ("off" when nothing)
};

// Applies o to the calling thread (mlock: to the process). Returns one warning per part the
// system refused (with the reason); empty when all took effect or nothing was asked.
std::vector<std::string> ApplyRealtime(const RealtimeOptions& o);

// The calling thread back to the normal scheduler (priority 0) and every CPU of the process.
void ReleaseRealtime();

// True on a thread whose SCHED_FIFO ApplyRealtime set (until ReleaseRealtime). Its busy-polls
// then yield at every empty poll (sched_yield): a FIFO thread's yield reaches only the FIFO
// threads of its CPU, so two loop threads can share one CPU (the other left to DDS, recorders
// and heartbeats) and each answers as soon as the other waits.
bool InRealtimeThread() noexcept;

}  // namespace afm
