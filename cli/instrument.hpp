// Shared by `afm up/down/submit/status/cancel/fetch`: where a running instrument keeps its state,
// starting and stopping processes, and the DDS client endpoints.
//
// State directory: $AFM_STATE_DIR, else /tmp/afm-<instrument>; it holds instrument.json
// (pids, DDS domain, data directory) and logs/<process>.log.
#pragma once
#include <sys/types.h>

#include <map>
#include <memory>
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/transport/dds.hpp"

namespace afm::cli {

std::string StateDir(const std::string& instrument);
std::string ExeDir();  // directory of the running afm executable
bool ProcessAlive(pid_t pid);
// Starts argv[0] (absolute path) detached (own session), stdout+stderr to log; env inherited.
// env: variables set in the child (an empty value unsets the variable).
Result<pid_t> SpawnDetached(const std::vector<std::string>& argv, const std::string& log,
                            const std::vector<std::pair<std::string, std::string>>& env = {});
// SIGINT (then SIGKILL after timeout_s); true when it ended.
bool StopProcess(pid_t pid, double timeout_s);
std::string TailFile(const std::string& path, int lines);

// The DDS side of a client command (one participant per command).
struct Client {
  std::unique_ptr<transport::DdsNode> node;
  std::string role;
  double waited_s = 0;  // spent in Connect waiting for the services
  // A participant named role@instrument. On a secure node, waits up to wait_s until each of
  // `services` (e.g. "afm-scan") is authenticated, renewing the node (Renew) when a handshake
  // stalls; returns at wait_s anyway (the command's own wait then reports what is missing).
  static Result<Client> Connect(const std::string& role, const std::vector<std::string>& services = {}, double wait_s = 0);
  // A new participant (new GUID) when the handshake with one of `services` has been pending for
  // stuck_s (transport DdsNode::StuckHandshakes: Fast DDS 2.9 can lose one for good). True when
  // renewed: the caller's endpoints are gone and must be made again. Plain node: false.
  Result<bool> Renew(const std::vector<std::string>& services, double stuck_s = 3.0);
  // The remaining part of a command's connect timeout after Connect's wait (at least 0.1 s).
  double Remaining(double timeout_s) const { return timeout_s - waited_s > 0.1 ? timeout_s - waited_s : 0.1; }
  // Waits until the writer and readers see afm-scan (matched endpoints), up to timeout_s.
  template <class W, class... R>
  static bool WaitMatched(double timeout_s, const W& w, const R&... r);
};

double Now();
void SleepMs(int ms);

template <class W, class... R>
bool Client::WaitMatched(double timeout_s, const W& w, const R&... r) {
  return transport::WaitMatched(
      timeout_s, 0.01, [] { return false; }, w, r...);
}

// Writes the files of a JobResult into dir; returns the paths written.
Result<std::vector<std::string>> WriteResultFiles(const msg::JobResult& r, const std::string& dir);

}  // namespace afm::cli
