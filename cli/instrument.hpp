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
  static Result<Client> Connect(const std::string& role);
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
