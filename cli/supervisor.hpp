// The processes of the instrument on this machine and the supervisor that keeps them running.
//
// `afm up` writes the instrument's settings into <state>/instrument.json and starts `afm supervise`
// (detached, log <state>/logs/supervisor.log). The supervisor starts RouDi (or uses the one
// another instrument of this machine started: roudi_lease.hpp) and the four services as its
// children and keeps the state file current (written to a temporary name and renamed):
//   {"instrument", "domain", "data_dir", "clock", "controller", "allow"?, "own_roudi",
//    "supervisor_pid", "roudi_pid", "services": {"afm-plant": pid, ...},
//    "restarts": {"afm-plant": {"count", "last_exit", "last_exit_unix_s", "next_delay_s"}, ...},
//    "roudi_restarts", "started_unix_s"}
// A service that exits is started again after its back-off (jobs::RestartBackoff); when RouDi
// exits, the services are stopped, RouDi is started again (it recovers its stale lock and
// segments) and every service with it. SIGTERM or SIGINT (`afm down`): the services are stopped
// in the order tuner, scan, controller, plant (afm-scan first ends a running attempt: the plant
// retracts Z and the attempt is recorded as interrupted), then RouDi unless another instrument
// still uses it; the state file is removed.
// Logs over --log-max-bytes are rotated (copied to .1 ... .<keep>, then truncated).
#pragma once
#include <sys/types.h>

#include <string>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::cli {

inline constexpr const char* kServices[] = {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"};
inline constexpr double kStopTimeoutS = 15.0;  // SIGINT to SIGKILL, per process (afm-scan waits up to 10 s for the retract)

std::string RoudiConfig();  // deploy/roudi.toml beside the binaries ($AFM_ROUDI_CONFIG); "" if none
std::string RoudiBinary();  // /usr/bin/iox-roudi; "" if none

// Starts one service with the instrument's settings (st: data_dir, clock, controller, allow),
// stdout and stderr appended to <state_dir>/logs/<s>.log (truncated first unless append_log).
Result<pid_t> SpawnService(const std::string& s, const Json& st, const std::string& state_dir, bool append_log);

// The state file, read (false: absent or unreadable) and written atomically.
bool ReadState(const std::string& file, Json* st);
Status WriteState(const std::string& file, const Json& st);

// One line per process for `afm status`: supervisor, RouDi, and each service's restarts.
std::string DescribeSupervision(const Json& st);

}  // namespace afm::cli
