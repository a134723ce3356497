// The machine's one RouDi, shared by every instrument this user runs on it (issue 15: several
// instruments on one machine; iceoryx allows one RouDi per machine, and each instrument's
// shared-memory services already carry its name). The first instrument's supervisor starts
// RouDi; the next ones attach to it; the last one to stop stops it. A RouDi that dies is started
// again by whichever supervisor notices first, the others attach to the new one.
//
// Record: $AFM_ROUDI_RECORD, else /tmp/afm-roudi.json (beside RouDi's own /tmp/roudi socket),
// schema afm-roudi/1 {"pid": RouDi's pid, "generation": how many RouDis the record has seen,
// "users": {"<instrument>": <its supervisor's pid>, ...}}; every change under an exclusive flock
// of <record>.lock. A record not owned by this user, or writable by group or others, vouches for
// nothing (its pids are never signalled): a RouDi it names counts as another's.
#pragma once
#include <sys/types.h>

#include <functional>
#include <string>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::cli {

std::string RoudiRecordPath();

struct RoudiAttach {
  pid_t pid = 0;         // the RouDi the instrument uses
  bool started = false;  // by this call (start() ran)
  int generation = 0;
};

// Under the lock: users whose supervisor is gone are dropped; when the record's RouDi is alive
// and answers on its socket, `instrument` (supervisor pid `supervisor`) is added to its users;
// otherwise, with no RouDi answering, start() starts one (and returns its pid once ready) and
// the record names it with this instrument its only user. FailedPrecondition when a RouDi the
// record does not name answers (started by hand or by another user: the instrument cannot know
// its pools nor its owner).
Result<RoudiAttach> AcquireRoudi(const std::string& instrument, pid_t supervisor, const std::function<Result<pid_t>()>& start);

// Under the lock: `instrument` leaves the users (and dead ones are dropped). When no user is left
// (or the record does not name `roudi`: only this instrument knew it), stop() stops it, still
// under the lock (no other instrument attaches to a RouDi about to go), the record is removed,
// and the answer is true; false: RouDi stays for the others.
bool ReleaseRoudi(const std::string& instrument, pid_t roudi, const std::function<void()>& stop);

// The record as it is (empty object when none or untrusted), for `afm up` / `afm status`.
Json ReadRoudiRecord();

// True when a RouDi answers and the (trusted) record names it alive: an instrument may attach.
bool RoudiIsShared();

}  // namespace afm::cli
