// `afm up` / `afm down`: start and stop the networked instrument on this machine. `up` writes the
// settings into the state file and starts the supervisor (`afm supervise`, supervisor.hpp), which
// starts RouDi with the project's config (deploy/roudi.toml), then afm-plant, afm-controller,
// afm-scan, afm-tuner, and restarts any that exits; `up` waits until each service's heartbeat
// arrives over DDS. The same environment (AFM_INSTRUMENT, AFM_DDS_DOMAIN, AFM_DDS_INTERFACES,
// AFM_DDS_PEERS) reaches every process. `down` stops the supervisor, which stops the rest.
#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>

#include "afm/core/realtime.hpp"
#include "afm/transport/shm.hpp"
#include "command.hpp"
#include "instrument.hpp"
#include "roudi_lease.hpp"
#include "supervisor.hpp"

namespace {

using afm::Json;
using afm::cli::kServices;
// The state file of a running instrument, if its supervisor or any of its processes is alive.
bool LoadRunning(const std::string& file, Json* st) {
  if (!afm::cli::ReadState(file, st)) return false;
  bool alive = afm::cli::ProcessAlive(st->value("supervisor_pid", 0)) || afm::cli::ProcessAlive(st->value("roudi_pid", 0));
  const Json svcs = st->value("services", Json::object());
  for (auto& [k, v] : svcs.items()) alive = alive || (v.is_number_integer() && afm::cli::ProcessAlive(v.get<int>()));
  return alive;
}

// The state folder is trusted only when this user owns it and its state file and neither is
// writable by group or others: otherwise a pid found there may have been planted, and `afm down`
// (or a restarting `afm up`) must not signal it. *why: the refusal.
bool StateTrusted(const std::string& state_dir, std::string* why) {
  for (const std::string& p : {state_dir, state_dir + "/instrument.json"}) {
    struct stat st {};
    if (lstat(p.c_str(), &st) != 0) continue;  // no state file: nothing will be signalled
    if (st.st_uid != geteuid()) {
      *why = p + " is owned by uid " + std::to_string(st.st_uid) + ", not by this user (" + std::to_string(geteuid()) + ")";
      return false;
    }
    if ((st.st_mode & (S_IWGRP | S_IWOTH)) != 0 || S_ISLNK(st.st_mode)) {
      *why = p + " is writable by group or others (or a symbolic link)";
      return false;
    }
  }
  return true;
}

// Without a supervisor (it was killed, or it did not stop in time): every process of the state file.
void StopAll(const Json& st, bool quiet) {
  if (const int sp = st.value("supervisor_pid", 0); sp > 0 && afm::cli::ProcessAlive(sp)) kill(sp, SIGKILL);
  for (int i = 3; i >= 0; --i) {
    const int pid = st.value("services", Json::object()).value(kServices[i], 0);
    if (pid <= 0) continue;
    const bool ok = afm::cli::StopProcess(pid, afm::cli::kStopTimeoutS);
    if (!quiet) std::printf("  %-15s pid %d %s\n", kServices[i], pid, ok ? "stopped" : "did not stop");
  }
  const int rp = st.value("roudi_pid", 0);
  if (rp > 0 && !afm::cli::ReleaseRoudi(st.value("instrument", std::string()), rp, [&] {
        const bool ok = afm::cli::StopProcess(rp, afm::cli::kStopTimeoutS);
        if (!quiet) std::printf("  %-15s pid %d %s\n", "iox-roudi", rp, ok ? "stopped" : "did not stop");
      }))
    if (!quiet) std::printf("  %-15s pid %d left running: other instruments use it\n", "iox-roudi", rp);
}

// Stops the instrument through its supervisor (SIGTERM; it stops the services, then RouDi), or
// each process itself when there is none or it does not end in time.
void Stop(const std::string& state_file, const Json& st, bool quiet) {
  const int sp = st.value("supervisor_pid", 0);
  bool stopped = false;
  if (sp > 0 && afm::cli::ProcessAlive(sp)) {
    kill(sp, SIGTERM);
    const double limit = 5 * afm::cli::kStopTimeoutS + 5;  // four services and RouDi, each within kStopTimeoutS
    for (const double t0 = afm::cli::Now(); afm::cli::Now() - t0 < limit && afm::cli::ProcessAlive(sp);) afm::cli::SleepMs(50);
    stopped = !afm::cli::ProcessAlive(sp);
    if (!quiet) std::printf("  %-15s pid %d %s\n", "supervisor", sp, stopped ? "stopped the instrument" : "did not stop in time");
  }
  if (!stopped) StopAll(st, quiet);
  std::remove(state_file.c_str());
  // Fast DDS shared-memory leftovers (the instrument uses UDP, but a crashed tool may not have).
  if (access("/usr/bin/fastdds", X_OK) == 0) (void)std::system("/usr/bin/fastdds shm clean >/dev/null 2>&1");
}

// Waits for a heartbeat of every service from the pid the supervisor started (the state file is
// read again while waiting: a service may be restarted meanwhile); false (with a message) when
// the supervisor exits or time runs out.
bool WaitHealthy(const std::string& state_file, const std::string& state_dir, double timeout, Json* st) {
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
  std::map<std::string, int> seen;  // service -> pid of its latest heartbeat
  afm::msg::Heartbeat h;
  const bool external = st->value("external_controller", false);
  auto healthy = [&] {
    for (const char* s : kServices) {
      if (external && std::string(s) == "afm-controller") continue;  // another controller answers
      const int pid = st->value("services", Json::object()).value(s, 0);
      if (pid <= 0 || seen[s] != pid) return false;
    }
    return true;
  };
  const std::vector<std::string> services(std::begin(kServices), std::end(kServices));
  for (const double t0 = afm::cli::Now(); afm::cli::Now() - t0 < timeout;) {
    auto renewed = client->Renew(services);  // a stalled DDS Security handshake: a new participant
    if (renewed.ok() && *renewed) hb = client->node->MakeReader<afm::msg::Heartbeat>(afm::transport::topics::kHeartbeat);
    if (!renewed.ok() || !hb.ok()) {
      std::cerr << "afm up: " << (renewed.ok() ? hb.message() : renewed.message()) << "\n";
      return false;
    }
    hb->Wait(std::chrono::milliseconds(100));
    while (hb->Take(&h))
      if (afm::transport::ForMe(*client->node, h)) seen[h.service()] = h.pid();
    Json now;  // the supervisor's, once it wrote one
    if (afm::cli::ReadState(state_file, &now) && now.contains("supervisor_pid")) *st = now;
    if (healthy()) return true;
    if (!afm::cli::ProcessAlive(st->value("supervisor_pid", 0))) {
      std::cerr << "afm up: the supervisor exited; its log:\n" << afm::cli::TailFile(state_dir + "/logs/supervisor.log", 20);
      return false;
    }
  }
  std::cerr << "afm up: no heartbeat within " << timeout << " s from:";
  for (const char* s : kServices)
    if (!(external && std::string(s) == "afm-controller") && (seen[s] == 0 || seen[s] != st->value("services", Json::object()).value(s, 0)))
      std::cerr << " " << s;
  std::cerr << " (logs in " << state_dir << "/logs)\n";
  return false;
}

void PrintUp(const Json& st, const std::string& state_dir) {
  std::printf("  supervisor      pid %d  (log %s/logs/supervisor.log)\n", st.value("supervisor_pid", 0), state_dir.c_str());
  std::printf("  iox-roudi       pid %d  (config %s)\n", st.value("roudi_pid", 0), afm::cli::RoudiConfig().c_str());
  for (const char* s : kServices)
    if (st["services"].value(s, 0) > 0)
      std::printf("  %-15s pid %d  healthy\n", s, st["services"].value(s, 0));
    else
      std::printf("  %-15s not started (--external-controller: your controller answers)\n", s);
}

int Up(const std::vector<std::string>& argv) {
  afm::cli::Args a(
      "up", "[--data DIR] [--allow DIRS] [--clock lockstep|realtime] [--controller SPEC_JSON | --external-controller] [--secure DIR]");
  a.opt("data", "out/instrument", "results root: DIR/jobs/<job_id>/ (afm-scan's data directory)")
      .opt("allow", "", "folders (colon-separated) whose files jobs may name, beside --data (default: the profiles folder)")
      .opt("clock", "lockstep", "afm-plant's sample clock: lockstep (deterministic) | realtime (paced)")
      .opt("controller", "", "afm-controller's controller for runs that name none (registry spec JSON)")
      .flag("external-controller", "do not start afm-controller: another controller (e.g. examples/external-controller) answers")
      .opt("timeout", "30", "seconds to wait for every service's heartbeat, [1, 600]")
      .opt("secure", "", "DDS Security with the identities of DIR (`afm security init DIR`): each service its own")
      .opt("rt-plant", "off", "afm-plant's real-time options (its run thread): fifo=P ([1, 98]), cpu=C, mlock, comma-separated; or off")
      .opt("rt-controller", "off", "afm-controller's real-time options (its loop thread), as --rt-plant")
      .epilog(
          "--secure DIR: every service authenticates with DIR/identities/<service>, is held to its signed\n"
          "permissions and encrypts; clients need an identity of the same CA (--identity DIR/identities/NAME).\n"
          "afm up itself uses DIR/identities/admin.");
  if (!a.parse(argv)) return a.exit_code();
  std::string secure;
  if (a.has("secure")) {
    std::error_code sec_ec;
    secure = std::filesystem::absolute(a.get("secure"), sec_ec).lexically_normal().string();
    for (const char* id : {"afm-plant", "afm-controller", "afm-scan", "afm-tuner", "admin"})
      if (!std::filesystem::is_regular_file(secure + "/identities/" + id + "/cert.pem", sec_ec)) {
        std::cerr << "afm up: --secure " << a.get("secure") << ": no identity " << id
                  << " (a folder made by `afm security init DIR`; allowed: such a DIR)\n";
        return 2;
      }
    setenv("AFM_DDS_IDENTITY", (secure + "/identities/admin").c_str(), 1);  // this process: WaitHealthy
  }
  double timeout = 30;
  if (!a.number_ok("timeout", timeout, 1, 600)) return 2;
  for (const char* o : {"rt-plant", "rt-controller"})
    if (auto rt = afm::RealtimeOptions::Parse(a.get(o), std::string("--") + o); !rt.ok()) {
      std::cerr << "afm up: " << rt.message() << "\n";
      return 2;
    }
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
  if (std::string why; !StateTrusted(state_dir, &why)) {
    std::cerr << "afm up: refusing the state folder: " << why << " (AFM_STATE_DIR; remove it or choose another)\n";
    return 1;
  }
  Json st;
  if (LoadRunning(state_file, &st)) {
    if (afm::cli::ProcessAlive(st.value("supervisor_pid", 0))) {
      // Supervised: a dead service is being restarted; wait until every one is healthy.
      if (!WaitHealthy(state_file, state_dir, timeout, &st)) return 1;
      std::printf("afm up: instrument '%s' is already running (state %s, DDS domain %d, results in %s); nothing done\n",
                  cfg->instrument.c_str(), state_file.c_str(), st.value("domain", 0), st.value("data_dir", std::string("?")).c_str());
      std::printf("%s", afm::cli::DescribeSupervision(st).c_str());
      return 0;
    }
    // Its supervisor died: stop what is left and start afresh (accepted jobs are in afm-scan's
    // journal; RouDi recovers its stale lock).
    std::printf("afm up: instrument '%s' has no supervisor; restarting it\n", cfg->instrument.c_str());
    Stop(state_file, st, true);
  }
  // Another instrument's RouDi is shared (roudi_lease.hpp); one no instrument of this user
  // started is not.
  if (afm::transport::RoudiRunning() && !afm::cli::RoudiIsShared()) {
    std::cerr << "afm up: a RouDi that no instrument of this user started is running on this machine (only one can run);"
                 " stop it first\n";
    return 1;
  }
  if (!afm::cli::EnsureDir(state_dir + "/logs") || !afm::cli::EnsureDir(a.get("data"))) return 1;
  chmod(state_dir.c_str(), 0700);  // private: pids, logs and the state of this user's instrument
  if (afm::cli::RoudiBinary().empty()) {
    std::cerr << "afm up: iox-roudi not found (Debian package iceoryx; ./deploy/setup.sh installs it)\n";
    return 1;
  }
  if (afm::cli::RoudiConfig().empty()) {
    std::cerr << "afm up: deploy/roudi.toml not found (set AFM_ROUDI_CONFIG)\n";
    return 1;
  }
  std::error_code ec;
  const std::string data = std::filesystem::weakly_canonical(a.get("data"), ec).string();
  st = Json{{"instrument", cfg->instrument},     {"domain", cfg->domain_id},   {"data_dir", data}, {"clock", a.get("clock")},
            {"controller", a.get("controller")}, {"services", Json::object()}, {"own_roudi", true}};
  if (a.has("allow")) st["allow"] = a.get("allow");
  if (a.has("external-controller")) st["external_controller"] = true;
  if (!secure.empty()) st["secure"] = secure;
  st["rt"] = {{"afm-plant", a.get("rt-plant")}, {"afm-controller", a.get("rt-controller")}};
  if (auto w = afm::cli::WriteState(state_file, st); !w.ok()) {
    std::cerr << "afm up: " << w.message() << "\n";
    return 1;
  }
  const std::string slog = state_dir + "/logs/supervisor.log";
  std::remove(slog.c_str());
  auto sp = afm::cli::SpawnDetached({afm::cli::ExeDir() + "/afm", "supervise", "--state-dir", state_dir}, slog, {{"AFM_DDS_IDENTITY", ""}});
  if (!sp.ok()) {
    std::cerr << "afm up: " << sp.message() << "\n";
    return 1;
  }
  st["supervisor_pid"] = *sp;  // until the supervisor writes the state file itself
  const double t0 = afm::cli::Now();
  if (!WaitHealthy(state_file, state_dir, timeout, &st)) {
    Stop(state_file, st, true);
    return 1;
  }
  std::printf("afm up: instrument '%s' is up in %.1f s (DDS domain %d, %s clock%s)\n", cfg->instrument.c_str(), afm::cli::Now() - t0,
              cfg->domain_id, a.get("clock").c_str(), secure.empty() ? "" : ", DDS Security");
  PrintUp(st, state_dir);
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
  if (std::string why; !StateTrusted(afm::cli::StateDir(cfg->instrument), &why)) {
    std::cerr << "afm down: not signalling any pid of the state folder: " << why << "\n";
    return 1;
  }
  Json st;
  if (!LoadRunning(state_file, &st)) {
    std::remove(state_file.c_str());
    std::printf("afm down: no instrument '%s' is running\n", cfg->instrument.c_str());
    return 0;
  }
  std::printf("afm down: stopping instrument '%s'\n", cfg->instrument.c_str());
  Stop(state_file, st, false);
  return 0;
}

}  // namespace

AFM_COMMAND("up", "start the networked instrument (a supervisor, RouDi, afm-plant, -controller, -scan, -tuner)", Up);
AFM_COMMAND("down", "stop the networked instrument started by `afm up`", Down);
