// What every service main() shares: stop on SIGINT/SIGTERM, its options (afm/core/args.hpp, the
// parser of the `afm` command line), the DDS node and RouDi registration from the environment
// (dds.hpp, shm.hpp), and a once-per-second heartbeat. No math here.
#pragma once
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <filesystem>
#include <sstream>
#include <vector>

#include "afm/core/args.hpp"
#include "afm/core/log.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/transport/dds.hpp"
#include "afm/transport/shm.hpp"

namespace afm::services {

inline std::atomic<bool> g_stop{false};
inline void OnSignal(int) { g_stop.store(true); }
inline void InstallSignals() {
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  std::signal(SIGPIPE, SIG_IGN);
}

inline double NowS() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// What main() returns: 0, or kExitStalledHandshake when the service stopped to be restarted.
inline std::atomic<int> g_exit_code{0};
inline int ExitCode() { return g_exit_code.load(); }

// A DDS Security handshake with a peer service pending this long has stalled for good (Fast DDS
// 2.9.1, transport DdsNode::StuckHandshakes): longer than the DDS lease (10 s), so a peer killed
// in the middle of its handshake is forgotten before. Of the two services, the one earlier in
// kRestartOrder (cheapest to restart: no runs or jobs in flight lost) stops with this exit code
// and the supervisor (`afm up`) starts it again as a new participant.
inline constexpr double kStalledHandshakeS = 12.0;
inline constexpr int kExitStalledHandshake = 75;
inline constexpr const char* kRestartOrder[] = {"afm-controller", "afm-tuner", "afm-plant", "afm-scan"};

// True (once) when `self` should stop for a stalled handshake with a peer service; logs why.
inline bool StopForStalledHandshake(const transport::DdsNode& n, const std::string& self) {
  if (!n.secure() || g_exit_code.load() != 0) return false;
  auto rank = [](const std::string& s) {
    for (int i = 0; i < 4; ++i)
      if (s == kRestartOrder[i]) return i;
    return -1;
  };
  const int me = rank(self);
  if (me < 0) return false;
  for (const auto& p : n.StuckHandshakes(kStalledHandshakeS)) {
    const std::string suffix = "@" + n.instrument();
    if (p.size() <= suffix.size() || p.compare(p.size() - suffix.size(), suffix.size(), suffix) != 0) continue;
    const std::string peer = p.substr(0, p.size() - suffix.size());
    if (rank(peer) > me) {
      AFM_LOG(self.c_str(), "the DDS Security handshake with %s has been pending for %.0f s (stalled): stopping to be restarted (exit %d)",
              peer.c_str(), kStalledHandshakeS, kExitStalledHandshake);
      g_exit_code.store(kExitStalledHandshake);
      g_stop.store(true);
      return true;
    }
  }
  return false;
}

// AFM_LOG(svc, ...): the service log (afm/core/log.hpp).

class Heartbeat {
 public:
  Heartbeat(transport::DdsNode* n, std::string service) : n_(n), service_(std::move(service)), t0_(NowS()) {
    auto w = n->MakeWriter<msg::Heartbeat>(transport::topics::kHeartbeat);
    if (w.ok()) w_ = *w;
  }
  // Publishes when a second passed since the last one, or at once when forced (state change).
  // progress: Heartbeat.progress (afm-plant: samples of its current run).
  void Tick(msg::ServiceState state, const std::string& detail, bool force = false, uint64_t progress = 0) {
    const double t = NowS();
    if (!force && t - last_ < 1.0) return;
    last_ = t;
    StopForStalledHandshake(*n_, service_);
    auto h = transport::NewMessage<msg::Heartbeat>(*n_);
    h.service(service_);
    h.state(state);
    h.detail(detail);
    h.count(count_++);
    h.uptime_s(t - t0_);
    h.pid(static_cast<int32_t>(getpid()));
    h.progress(progress);
    w_.Write(h);
  }

 private:
  transport::DdsNode* n_;
  std::string service_;
  transport::Writer<msg::Heartbeat> w_;
  double t0_, last_ = -1e9;
  uint64_t count_ = 0;
};

// A heartbeat on its own thread (once a second, and at once when the state or detail changes), for
// a service whose loop blocks in long requests (afm-tuner's experiments): its peers and clients see
// it alive, and what it does, throughout (`afm tune` takes a silent tuner for a lost request).
class HeartbeatThread {
 public:
  HeartbeatThread(transport::DdsNode* n, std::string service) : hb_(n, std::move(service)), thread_([this] { Run(); }) {}
  ~HeartbeatThread() {
    stop_.store(true);
    thread_.join();
  }
  void Set(msg::ServiceState state, const std::string& detail) {
    std::lock_guard<std::mutex> l(mu_);
    if (state == state_ && detail == detail_) return;
    state_ = state;
    detail_ = detail;
    changed_ = true;
  }

 private:
  void Run() {
    while (!stop_.load()) {
      {
        std::lock_guard<std::mutex> l(mu_);
        hb_.Tick(state_, detail_, changed_);
        changed_ = false;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  Heartbeat hb_;
  std::mutex mu_;
  msg::ServiceState state_ = msg::SERVICE_IDLE;
  std::string detail_;
  bool changed_ = true;
  std::atomic<bool> stop_{false};
  std::thread thread_;  // last: starts once the members above exist
};

// The instrument's folders, the same in every service that touches files (afm-plant, afm-scan,
// afm-tuner): --data DIR ($AFM_DATA_DIR, default out/instrument): every file a request makes the
// service write is inside it; --allow DIRS (colon-separated, $AFM_ALLOW_DIRS, default the project's
// profiles folder beside the binaries: <exe>/../../profiles of a build tree, <exe>/../share/afm/
// profiles of an install): with the data folder, the folders whose files a request may name
// (profiles, height maps, recordings to replay or diagnose). PathPolicy (afm/core/path_policy.hpp).
inline std::string DefaultAllowDirs() {
  if (const char* e = std::getenv("AFM_ALLOW_DIRS"); e && *e) return e;
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "";
  for (const auto& p : {exe.parent_path() / "../../profiles", exe.parent_path() / "../share/afm/profiles"})
    if (std::filesystem::is_directory(p, ec)) return std::filesystem::weakly_canonical(p, ec).string();
  return "";
}
inline void DeclareDataOptions(ArgParser* a, const char* data_help) {
  const char* env = std::getenv("AFM_DATA_DIR");
  a->opt("data", env ? env : "out/instrument", data_help)
      .opt("allow", DefaultAllowDirs(), "folders (colon-separated) whose files requests may name, beside --data ($AFM_ALLOW_DIRS)");
}
inline PathPolicy DataPolicyOf(const ArgParser& a) {
  std::vector<std::string> roots = {a.get("data")};
  std::stringstream ss(a.get("allow"));
  for (std::string d; std::getline(ss, d, ':');)
    if (!d.empty()) roots.push_back(d);
  return PathPolicy::Make(roots, a.get("data"));
}

// The environment variables every service reads (dds.hpp), for --help.
inline constexpr const char* kServiceEnvironment = "Environment: AFM_INSTRUMENT, AFM_DDS_DOMAIN, AFM_DDS_INTERFACES, AFM_DDS_PEERS.";
inline constexpr const char* kDataEnvironment = " AFM_DATA_DIR, AFM_ALLOW_DIRS.";

// The started service: its DDS node (instrument name and domain in cfg).
struct Service {
  transport::DdsConfig cfg;
  std::unique_ptr<transport::DdsNode> node;
};

// The prologue of every service main(): signals, options (args declared by the caller), the DDS
// configuration from the environment, the RouDi registration (shm: the service uses shared
// memory) and the DDS node. Returns -1 when the service runs (out filled), else the exit code
// (0 after --help, 2 for bad options or environment, 1 when the transport cannot start).
// check_options (optional): the service's own checks of its parsed options, before any transport
// starts; an error is printed and exits with 2.
inline int Start(const char* svc, int argc, char** argv, ArgParser* args, bool shm, Service* out,
                 const std::function<Status()>& check_options = {}) {
  InstallSignals();
  if (!args->parse(argc, argv)) return args->exit_code();
  if (!args->positional().empty()) {
    std::fprintf(stderr, "%s: unexpected argument '%s' (see --help)\n", svc, args->positional()[0].c_str());
    return 2;
  }
  if (check_options) {
    if (const Status st = check_options(); !st.ok()) {
      std::fprintf(stderr, "%s: %s\n", svc, st.message().c_str());
      return 2;
    }
  }
  auto cfg = transport::DdsConfig::FromEnv();
  if (!cfg.ok()) {
    std::fprintf(stderr, "%s: %s\n", svc, cfg.message().c_str());
    return 2;
  }
  out->cfg = *cfg;
  if (shm) {
    if (auto st = transport::InitShm(std::string(svc) + "-" + cfg->instrument); !st.ok()) {
      std::fprintf(stderr, "%s: %s\n", svc, st.message().c_str());
      return 1;
    }
  }
  auto node = transport::DdsNode::Create(*cfg, svc);
  if (!node.ok()) {
    std::fprintf(stderr, "%s: %s\n", svc, node.message().c_str());
    return 1;
  }
  out->node = std::move(*node);
  return -1;
}

// Prints "<svc>: <message>" to stderr and returns code (for the set-up failures of a main()).
inline int Refuse(const char* svc, const std::string& message, int code = 1) {
  std::fprintf(stderr, "%s: %s\n", svc, message.c_str());
  return code;
}

}  // namespace afm::services
