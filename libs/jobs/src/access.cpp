#include "afm/jobs/access.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>

namespace afm::jobs {

bool MayActOn(const Requester& who, const JobRecord& e) {
  if (who.anonymous() || who.role == "operator") return true;
  return who.name == e.client;
}

Json ListFor(const Requester& who, const Json& list) {
  if (who.anonymous() || who.role == "operator" || !list.is_array()) return list;
  Json out = Json::array();
  for (const auto& j : list) {
    if (j.value("client_id", std::string()) == who.name) {
      out.push_back(j);
      continue;
    }
    out.push_back({{"job_id", j.value("job_id", std::string())},
                   {"state", j.value("state", std::string())},
                   {"client_id", j.value("client_id", std::string())}});
  }
  return out;
}

bool SubmitRateLimit::Admit(const Requester& who, double now_s) {
  if (who.anonymous()) return true;
  auto& q = times_[who.name];
  while (!q.empty() && now_s - q.front() >= window_s_) q.pop_front();
  if (static_cast<int>(q.size()) >= max_) return false;
  q.push_back(now_s);
  return true;
}

std::string SubmitRateLimit::Describe() const {
  char b[96];
  std::snprintf(b, sizeof b, "%d submits per %g s per identity", max_, window_s_);
  return b;
}

void AuditLog::Record(const Requester& who, const std::string& what, const std::string& job_id, const std::string& decision) {
  const double t = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const std::string line =
      nlohmann::ordered_json{{"t", t}, {"who", who.Describe()}, {"what", what}, {"job_id", job_id}, {"decision", decision}}.dump(
          -1, ' ', false, nlohmann::ordered_json::error_handler_t::replace) +
      "\n";
  const int fd = open(path_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0600);
  const bool ok = fd >= 0 && write(fd, line.data(), line.size()) == static_cast<ssize_t>(line.size());
  if (fd >= 0) close(fd);
  if (!ok && !warned_) {
    std::fprintf(stderr, "[audit] cannot append to %s (audit lines are lost until it is writable)\n", path_.c_str());
    warned_ = true;
  }
}

}  // namespace afm::jobs
