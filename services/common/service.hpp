// What every service main() shares: stop on SIGINT/SIGTERM, the DDS node and RouDi registration
// from the environment (dds.hpp, shm.hpp), and a once-per-second heartbeat. No math here.
#pragma once
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include "afm/transport/dds.hpp"

namespace afm::services {

inline std::atomic<bool> g_stop{false};
inline void OnSignal(int) { g_stop.store(true); }
inline void InstallSignals() {
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGPIPE, SIG_IGN);
}

inline double NowS() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

// Prints a line to stdout (the service log) with the service name; flushed at once.
#define AFM_LOG(svc, ...)                 \
  do {                                    \
    std::printf("[%s] ", svc);            \
    std::printf(__VA_ARGS__);             \
    std::printf("\n");                    \
    std::fflush(stdout);                  \
  } while (0)

class Heartbeat {
 public:
  Heartbeat(transport::DdsNode* n, std::string service) : n_(n), service_(std::move(service)), t0_(NowS()) {
    auto w = n->MakeWriter<msg::Heartbeat>(transport::topics::kHeartbeat);
    if (w.ok()) w_ = *w;
  }
  // Publishes when a second passed since the last one, or at once when forced (state change).
  void Tick(msg::ServiceState state, const std::string& detail, bool force = false) {
    const double t = NowS();
    if (!force && t - last_ < 1.0) return;
    last_ = t;
    auto h = transport::NewMessage<msg::Heartbeat>(*n_);
    h.service(service_);
    h.state(state);
    h.detail(detail);
    h.count(count_++);
    h.uptime_s(t - t0_);
    h.pid(static_cast<int32_t>(getpid()));
    w_.Write(h);
  }

 private:
  transport::DdsNode* n_;
  std::string service_;
  transport::Writer<msg::Heartbeat> w_;
  double t0_, last_ = -1e9;
  uint64_t count_ = 0;
};

}  // namespace afm::services
