// Who may do what with a job (issue 12; docs/services.md "Job ownership"). On a --secure
// instrument every request comes with its authenticated sender (the DDS partition its writer is
// in, which the sender's signed permissions fix: transport::Requester); the job's owner is the
// identity that submitted it (JobRecord.client holds that name, never the client_id the client
// wrote). Without security every requester is anonymous and may do everything (the plain
// instrument of before).
#pragma once
#include <deque>
#include <map>
#include <optional>
#include <string>

#include "afm/core/json.hpp"
#include "afm/jobs/store.hpp"

namespace afm::jobs {

struct Requester {
  std::string role;  // "operator", "user", "reader"; empty: anonymous (plain instrument)
  std::string name;  // the identity (certificate CN)
  bool anonymous() const { return role.empty(); }
  std::string Describe() const { return anonymous() ? std::string("anonymous") : role + "/" + name; }
};

// May `who` cancel job e or read its data (ImageLines, result, files)? Its owner and operators;
// anyone on a plain instrument.
bool MayActOn(const Requester& who, const JobRecord& e);

// The job list as `who` may see it: others' jobs (for a user or a reader) keep only job_id, state
// and client_id (the owner); theirs and, for an operator, every job, in full.
Json ListFor(const Requester& who, const Json& list);

// Submits per identity: at most `max` in any window of `window_s` seconds (a token window).
// Anonymous requesters are not limited here (the plain instrument's queue capacity applies).
class SubmitRateLimit {
 public:
  SubmitRateLimit(int max, double window_s) : max_(max), window_s_(window_s) {}
  // True and counted when `who` may submit at now_s; false (not counted) over the limit.
  bool Admit(const Requester& who, double now_s);
  std::string Describe() const;  // "60 submits per 60 s per identity"

 private:
  int max_;
  double window_s_;
  std::map<std::string, std::deque<double>> times_;
};

// The audit trail of a service: one JSON line per command of an identity, appended to `path`
// (<data>/audit.jsonl for afm-scan): {"t": unix s, "who": "user/alice", "what": "submit", "job_id",
// "decision": "accepted" | "refused: ..."}. Written with O_APPEND; a failed write is reported once.
class AuditLog {
 public:
  explicit AuditLog(std::string path) : path_(std::move(path)) {}
  void Record(const Requester& who, const std::string& what, const std::string& job_id, const std::string& decision);
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  bool warned_ = false;
};

}  // namespace afm::jobs
