// The services of the instrument as their heartbeats show them: the latest heartbeat of each
// (receive time on the caller's clock, s, the sender's pid and its progress). Pure bookkeeping;
// the service feeds it the Heartbeat messages it takes.
#pragma once
#include <map>
#include <optional>
#include <string>

namespace afm::jobs {

class PeerWatch {
 public:
  struct Seen {
    double t_s = 0;  // receive time of the latest heartbeat
    long pid = 0;
    uint64_t progress = 0;  // Heartbeat.progress (afm-plant: samples of its current run)
  };
  void Note(const std::string& service, long pid, double now_s, uint64_t progress = 0) { seen_[service] = Seen{now_s, pid, progress}; }
  bool Known(const std::string& service) const { return seen_.count(service) > 0; }
  std::optional<Seen> Last(const std::string& service) const {
    auto it = seen_.find(service);
    if (it == seen_.end()) return std::nullopt;
    return it->second;
  }
  // A heartbeat younger than max_age_s.
  bool Fresh(const std::string& service, double now_s, double max_age_s) const {
    auto it = seen_.find(service);
    return it != seen_.end() && now_s - it->second.t_s < max_age_s;
  }

 private:
  std::map<std::string, Seen> seen_;
};

}  // namespace afm::jobs
