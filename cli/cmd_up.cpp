// `afm up` / `afm down`: start and stop the networked instrument on this machine: RouDi with the
// project's config (deploy/roudi.toml), then afm-plant, afm-controller, afm-scan, afm-tuner;
// `up` waits until each service's heartbeat arrives over DDS. The same environment
// (AFM_INSTRUMENT, AFM_DDS_DOMAIN, AFM_DDS_INTERFACES, AFM_DDS_PEERS) reaches every process.
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <set>

#include "afm/transport/shm.hpp"
#include "command.hpp"
#include "instrument.hpp"

namespace {

using afm::Json;
const char* kServices[] = {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"};

std::string RoudiConfig() {
  if (const char* c = std::getenv("AFM_ROUDI_CONFIG"); c && *c) return c;
  namespace fs = std::filesystem;
  for (const fs::path& p : {fs::path(afm::cli::ExeDir()) / "../../deploy/roudi.toml",
                            fs::path(afm::cli::ExeDir()) / "../share/afm/roudi.toml", fs::path("deploy/roudi.toml")}) {
    std::error_code ec;
    if (fs::exists(p, ec)) return fs::weakly_canonical(p, ec).string();
  }
  return "";
}

std::string RoudiBinary() {
  for (const char* p : {"/usr/bin/iox-roudi", "/usr/local/bin/iox-roudi"})
    if (access(p, X_OK) == 0) return p;
  return "";
}

// The state file of a running instrument, if any of its processes is alive.
bool LoadRunning(const std::string& file, Json* st) {
  std::ifstream f(file);
  if (!f) return false;
  try {
    *st = Json::parse(f);
  } catch (...) {
    return false;
  }
  try {
    bool alive = afm::cli::ProcessAlive(st->value("roudi_pid", 0));
    const Json svcs = st->value("services", Json::object());
    for (auto& [k, v] : svcs.items()) alive = alive || (v.is_number_integer() && afm::cli::ProcessAlive(v.get<int>()));
    return alive;
  } catch (...) {
    return false;  // unreadable: treated as not running
  }
}

void StopAll(const Json& st, bool quiet) {
  for (int i = 3; i >= 0; --i) {
    const int pid = st.value("services", Json::object()).value(kServices[i], 0);
    if (pid <= 0) continue;
    const bool ok = afm::cli::StopProcess(pid, 10.0);
    if (!quiet) std::printf("  %-15s pid %d %s\n", kServices[i], pid, ok ? "stopped" : "did not stop");
  }
  const int rp = st.value("roudi_pid", 0);
  if (rp > 0 && st.value("own_roudi", true)) {
    const bool ok = afm::cli::StopProcess(rp, 10.0);
    if (!quiet) std::printf("  %-15s pid %d %s\n", "iox-roudi", rp, ok ? "stopped" : "did not stop");
  }
  // Fast DDS shared-memory leftovers (the instrument uses UDP, but a crashed tool may not have).
  if (access("/usr/bin/fastdds", X_OK) == 0) (void)std::system("/usr/bin/fastdds shm clean >/dev/null 2>&1");
}

// Starts one service with the instrument's settings (st: data_dir, clock, controller).
afm::Result<pid_t> SpawnService(const std::string& s, const Json& st, const std::string& state_dir, bool append_log) {
  std::vector<std::string> args = {afm::cli::ExeDir() + "/" + s};
  const std::string data = st.value("data_dir", std::string("out/instrument"));
  if (s == "afm-plant") args.insert(args.end(), {"--mode", st.value("clock", std::string("lockstep"))});
  if (s != "afm-controller") args.insert(args.end(), {"--data", data});
  if (s != "afm-controller" && st.contains("allow") && st["allow"].is_string())
    args.insert(args.end(), {"--allow", st["allow"].get<std::string>()});
  if (s == "afm-controller" && !st.value("controller", std::string()).empty())
    args.insert(args.end(), {"--controller", st.value("controller", std::string())});
  const std::string log = state_dir + "/logs/" + s + ".log";
  if (!append_log) std::remove(log.c_str());
  return afm::cli::SpawnDetached(args, log);
}

// Waits for a heartbeat of each of `services`; false (with a message) when one exits or time runs out.
bool WaitHealthy(const std::vector<std::string>& services, const Json& st, const std::string& state_dir, double timeout) {
  auto client = afm::cli::Client::Connect("afm-up");
  if (!client.ok()) {
    std::cerr << "afm up: " << client.message() << "\n";
    return false;
  }
  auto hb = client->node->MakeReader<afm::msg::Heartbeat>(afm::transport::topics::kHeartbeat);
  if (!hb.ok()) {
    std::cerr << "afm up: " << hb.message() << "\n";
    return false;
  }
  std::set<std::string> healthy;
  afm::msg::Heartbeat h;
  const double t0 = afm::cli::Now();
  // A restarted service's old heartbeat (transient local) does not count: match the pid.
  while (healthy.size() < services.size() && afm::cli::Now() - t0 < timeout) {
    hb->Wait(std::chrono::milliseconds(100));
    while (hb->Take(&h))
      if (afm::transport::ForMe(*client->node, h) && st["services"].value(h.service(), 0) == h.pid()) healthy.insert(h.service());
    for (const auto& s : services)
      if (!healthy.count(s) && !afm::cli::ProcessAlive(st["services"][s].get<int>())) {
        std::cerr << "afm up: " << s << " exited; its log:\n" << afm::cli::TailFile(state_dir + "/logs/" + s + ".log", 15);
        return false;
      }
  }
  if (healthy.size() < services.size()) {
    std::cerr << "afm up: no heartbeat within " << timeout << " s from:";
    for (const auto& s : services)
      if (!healthy.count(s)) std::cerr << " " << s;
    std::cerr << " (logs in " << state_dir << "/logs)\n";
    return false;
  }
  return true;
}

int Up(const std::vector<std::string>& argv) {
  afm::cli::Args a("up", "[--data DIR] [--allow DIRS] [--clock lockstep|realtime] [--controller SPEC_JSON]");
  a.opt("data", "out/instrument", "results root: DIR/jobs/<job_id>/ (afm-scan's data directory)")
      .opt("allow", "", "folders (colon-separated) whose files jobs may name, beside --data (default: the profiles folder)")
      .opt("clock", "lockstep", "afm-plant's sample clock: lockstep (deterministic) | realtime (paced)")
      .opt("controller", "", "afm-controller's controller for runs that name none (registry spec JSON)")
      .opt("timeout", "30", "seconds to wait for every service's heartbeat, [1, 600]");
  if (!a.parse(argv)) return a.exit_code();
  double timeout = 30;
  if (!a.number_ok("timeout", timeout, 1, 600)) return 2;
  if (a.get("clock") != "lockstep" && a.get("clock") != "realtime") {
    std::cerr << "afm up: --clock '" << a.get("clock") << "' (allowed: lockstep, realtime)\n";
    return 2;
  }
  auto cfg = afm::transport::DdsConfig::FromEnv();
  if (!cfg.ok()) {
    std::cerr << "afm up: " << cfg.message() << "\n";
    return 2;
  }
  const std::string state_dir = afm::cli::StateDir(cfg->instrument);
  const std::string state_file = state_dir + "/instrument.json";
  Json st;
  if (LoadRunning(state_file, &st)) {
    std::vector<std::string> dead;
    for (const char* s : kServices)
      if (!afm::cli::ProcessAlive(st["services"].value(s, 0))) dead.push_back(s);
    if (dead.empty() && afm::cli::ProcessAlive(st.value("roudi_pid", 0))) {
      std::printf("afm up: instrument '%s' is already running (state %s, DDS domain %d, results in %s); nothing done\n",
                  cfg->instrument.c_str(), state_file.c_str(), st.value("domain", 0), st.value("data_dir", std::string("?")).c_str());
      return 0;
    }
    if (afm::cli::ProcessAlive(st.value("roudi_pid", 0))) {
      // RouDi is alive: restart the services that died (e.g. kill -9); afm-scan re-runs the
      // accepted jobs it persisted.
      for (const auto& s : dead) {
        auto p = SpawnService(s, st, state_dir, true);
        if (!p.ok()) {
          std::cerr << "afm up: " << p.message() << "\n";
          return 1;
        }
        st["services"][s] = *p;
      }
      std::ofstream(state_file) << st.dump(1) << "\n";
      if (!WaitHealthy(dead, st, state_dir, timeout)) return 1;
      std::printf("afm up: instrument '%s' was running with %zu dead service(s); restarted:", cfg->instrument.c_str(), dead.size());
      for (const auto& s : dead) std::printf(" %s (pid %d)", s.c_str(), st["services"][s].get<int>());
      std::printf("\n");
      return 0;
    }
    // RouDi died: stop what is left and start afresh (RouDi recovers its stale lock).
    StopAll(st, true);
    std::remove(state_file.c_str());
  }
  if (afm::transport::RoudiRunning()) {
    std::cerr << "afm up: a RouDi that this instrument did not start is running on this machine (only one can run);"
                 " stop it first (or `afm down` the instrument that owns it)\n";
    return 1;
  }
  if (!afm::cli::EnsureDir(state_dir + "/logs") || !afm::cli::EnsureDir(a.get("data"))) return 1;
  std::error_code ec;
  const std::string data = std::filesystem::weakly_canonical(a.get("data"), ec).string();
  const std::string roudi = RoudiBinary(), roudi_cfg = RoudiConfig();
  if (roudi.empty()) {
    std::cerr << "afm up: iox-roudi not found (Debian package iceoryx; ./deploy/setup.sh installs it)\n";
    return 1;
  }
  if (roudi_cfg.empty()) {
    std::cerr << "afm up: deploy/roudi.toml not found (set AFM_ROUDI_CONFIG)\n";
    return 1;
  }
  st = Json{{"instrument", cfg->instrument},     {"domain", cfg->domain_id},   {"data_dir", data}, {"clock", a.get("clock")},
            {"controller", a.get("controller")}, {"services", Json::object()}, {"own_roudi", true}};
  if (a.has("allow")) st["allow"] = a.get("allow");
  // RouDi first; a lock left by a crashed RouDi is recovered by RouDi itself on start.
  const std::string rlog = state_dir + "/logs/roudi.log";
  std::remove(rlog.c_str());
  auto rp = afm::cli::SpawnDetached({roudi, "-c", roudi_cfg}, rlog);
  if (!rp.ok()) {
    std::cerr << "afm up: " << rp.message() << "\n";
    return 1;
  }
  st["roudi_pid"] = *rp;
  bool ready = false;
  // Ready: its socket accepts connections (not its log's wording).
  for (double t0 = afm::cli::Now(); afm::cli::Now() - t0 < 15 && !ready;) {
    ready = afm::transport::RoudiRunning();
    if (!ready && !afm::cli::ProcessAlive(*rp)) break;
    if (!ready) afm::cli::SleepMs(20);
  }
  if (!ready) {
    std::cerr << "afm up: RouDi did not become ready; its log (" << rlog << "):\n" << afm::cli::TailFile(rlog, 15);
    StopAll(st, true);
    return 1;
  }
  for (const char* s : kServices) {
    auto p = SpawnService(s, st, state_dir, false);
    if (!p.ok()) {
      std::cerr << "afm up: " << p.message() << "\n";
      StopAll(st, true);
      return 1;
    }
    st["services"][s] = *p;
  }
  {
    std::ofstream f(state_file);
    f << st.dump(1) << "\n";
  }
  // Healthy = a heartbeat of each service arrived over DDS.
  const double t0 = afm::cli::Now();
  if (!WaitHealthy({kServices[0], kServices[1], kServices[2], kServices[3]}, st, state_dir, timeout)) {
    StopAll(st, true);
    std::remove(state_file.c_str());
    return 1;
  }
  std::printf("afm up: instrument '%s' is up in %.1f s (DDS domain %d, %s clock)\n", cfg->instrument.c_str(), afm::cli::Now() - t0,
              cfg->domain_id, a.get("clock").c_str());
  std::printf("  iox-roudi       pid %d  (config %s)\n", st["roudi_pid"].get<int>(), roudi_cfg.c_str());
  for (const char* s : kServices) std::printf("  %-15s pid %d  healthy\n", s, st["services"][s].get<int>());
  std::printf("  results         %s/jobs/<job_id>/\n  logs            %s/logs/\n", data.c_str(), state_dir.c_str());
  std::printf("  submit a job:   afm submit examples/jobs/calibration-steps.json --wait\n");
  return 0;
}

int Down(const std::vector<std::string>& argv) {
  afm::cli::Args a("down", "");
  if (!a.parse(argv)) return a.exit_code();
  auto cfg = afm::transport::DdsConfig::FromEnv();
  if (!cfg.ok()) {
    std::cerr << "afm down: " << cfg.message() << "\n";
    return 2;
  }
  const std::string state_file = afm::cli::StateDir(cfg->instrument) + "/instrument.json";
  Json st;
  if (!LoadRunning(state_file, &st)) {
    std::remove(state_file.c_str());
    std::printf("afm down: no instrument '%s' is running\n", cfg->instrument.c_str());
    return 0;
  }
  std::printf("afm down: stopping instrument '%s'\n", cfg->instrument.c_str());
  StopAll(st, false);
  std::remove(state_file.c_str());
  return 0;
}

}  // namespace

AFM_COMMAND("up", "start the networked instrument (RouDi + afm-plant, -controller, -scan, -tuner)", Up);
AFM_COMMAND("down", "stop the networked instrument started by `afm up`", Down);
