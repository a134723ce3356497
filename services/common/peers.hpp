// What a service knows of its peers: the heartbeats of the other services of its instrument.
#pragma once
#include <string>

#include "afm/jobs/peers.hpp"
#include "service.hpp"

namespace afm::services {

// The other services of this instrument as their heartbeats show them (jobs::PeerWatch: receive
// time and pid of each service's latest heartbeat). Poll() takes what arrived; one thread only.
class PeerHeartbeats {
 public:
  Status Create(transport::DdsNode& n) {
    n_ = &n;
    auto r = n.MakeReader<msg::Heartbeat>(transport::topics::kHeartbeat);
    if (!r.ok()) return r.status();
    reader_ = *r;
    return Status::Ok();
  }
  void Poll() {
    msg::Heartbeat h;
    while (reader_.Take(&h))
      if (transport::ForMe(*n_, h)) peers_.Note(h.service(), h.pid(), NowS(), h.progress());
  }
  // A heartbeat of svc younger than max_age_s (after Poll).
  bool Fresh(const std::string& svc, double max_age_s) const { return peers_.Fresh(svc, NowS(), max_age_s); }
  const jobs::PeerWatch& peers() const { return peers_; }

 private:
  transport::DdsNode* n_ = nullptr;
  transport::Reader<msg::Heartbeat> reader_;
  jobs::PeerWatch peers_;
};

}  // namespace afm::services
