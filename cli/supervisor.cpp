// `afm supervise`: the supervisor that `afm up` leaves running (supervisor.hpp says what it does).
#include "supervisor.hpp"

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>

#include "afm/core/log.hpp"
#include "afm/jobs/restart.hpp"
#include "afm/transport/shm.hpp"
#include "command.hpp"
#include "instrument.hpp"
#include "roudi_lease.hpp"

namespace afm::cli {

std::string RoudiConfig() {
  if (const char* c = std::getenv("AFM_ROUDI_CONFIG"); c && *c) return c;
  namespace fs = std::filesystem;
  for (const fs::path& p :
       {fs::path(ExeDir()) / "../../deploy/roudi.toml", fs::path(ExeDir()) / "../share/afm/roudi.toml", fs::path("deploy/roudi.toml")}) {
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

Result<pid_t> SpawnService(const std::string& s, const Json& st, const std::string& state_dir, bool append_log) {
  std::vector<std::string> args = {ExeDir() + "/" + s};
  const std::string data = st.value("data_dir", std::string("out/instrument"));
  if (s == "afm-plant") args.insert(args.end(), {"--mode", st.value("clock", std::string("lockstep"))});
  if (s != "afm-controller") args.insert(args.end(), {"--data", data});
  if (s != "afm-controller" && st.contains("allow") && st["allow"].is_string())
    args.insert(args.end(), {"--allow", st["allow"].get<std::string>()});
  if (s == "afm-controller" && !st.value("controller", std::string()).empty())
    args.insert(args.end(), {"--controller", st.value("controller", std::string())});
  if (const Json rt = st.value("rt", Json::object());
      rt.is_object() && rt.contains(s) && rt[s].is_string() && rt[s].get<std::string>() != "off")
    args.insert(args.end(), {"--rt", rt[s].get<std::string>()});
  const std::string log = state_dir + "/logs/" + s + ".log";
  if (!append_log) std::remove(log.c_str());
  // `afm up --secure DIR`: each service its own identity (DIR/identities/<service>).
  const std::string secure = st.value("secure", std::string());
  return SpawnDetached(args, log, {{"AFM_DDS_IDENTITY", secure.empty() ? "" : secure + "/identities/" + s}});
}

bool ReadState(const std::string& file, Json* st) {
  auto j = ReadJsonFile(file);
  if (!j.ok() || !j->is_object()) return false;
  *st = std::move(*j);
  return true;
}

Status WriteState(const std::string& file, const Json& st) {
  const std::string tmp = file + ".tmp";
  {
    std::ofstream f(tmp, std::ios::trunc);
    f << st.dump(1) << "\n";
    f.flush();
    if (!f) return Status::Io("cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), file.c_str()) != 0) return Status::Io("cannot rename " + tmp + " to " + file);
  return Status::Ok();
}

std::string DescribeSupervision(const Json& st) {
  char line[512];
  std::string out;
  const int sp = st.value("supervisor_pid", 0);
  std::snprintf(line, sizeof line, "  %-15s pid %d%s, RouDi pid %d, RouDi restarts %d\n", "supervisor", sp,
                ProcessAlive(sp) ? "" : " (not running: nothing restarts dead services; run afm up)", st.value("roudi_pid", 0),
                st.value("roudi_restarts", 0));
  out += line;
  const Json r = st.value("restarts", Json::object());
  for (const char* s : kServices) {
    if (std::string(s) == "afm-controller" && st.value("external_controller", false)) {
      std::snprintf(line, sizeof line, "  %-15s not supervised (afm up --external-controller)\n", s);
      out += line;
      continue;
    }
    const Json e = r.value(s, Json::object());
    const int n = e.value("count", 0);
    if (n == 0) {
      std::snprintf(line, sizeof line, "  %-15s restarts 0\n", s);
    } else {
      const double ago = static_cast<double>(std::time(nullptr)) - e.value("last_exit_unix_s", 0.0);
      std::snprintf(line, sizeof line, "  %-15s restarts %d (last: %s, %.0f s ago%s)\n", s, n,
                    e.value("last_exit", std::string("?")).c_str(), ago, st["services"].value(s, 0) > 0 ? "" : "; waiting to restart");
    }
    out += line;
  }
  return out;
}

namespace {

constexpr const char* kSup = "afm-supervise";  // its log lines

std::atomic<bool> g_stop{false};
void OnStopSignal(int) { g_stop.store(true); }

std::string ExitText(int status) {
  if (WIFEXITED(status)) return "exit code " + std::to_string(WEXITSTATUS(status));
  if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status)) + " (" + strsignal(WTERMSIG(status)) + ")";
  return "ended";
}

// path over max_bytes: path.<keep-1> -> path.<keep>, ..., path -> path.1 (copied), path truncated
// (the service keeps its O_APPEND descriptor and writes on at the start).
void RotateLog(const std::string& path, uint64_t max_bytes, int keep) {
  struct stat sb {};
  if (stat(path.c_str(), &sb) != 0 || static_cast<uint64_t>(sb.st_size) <= max_bytes) return;
  std::error_code ec;
  namespace fs = std::filesystem;
  for (int k = keep - 1; k >= 1; --k) fs::rename(path + "." + std::to_string(k), path + "." + std::to_string(k + 1), ec);
  fs::copy_file(path, path + ".1", fs::copy_options::overwrite_existing, ec);
  if (truncate(path.c_str(), 0) != 0) AFM_LOG(kSup, "cannot truncate %s", path.c_str());
}

class Supervisor {
 public:
  Supervisor(std::string state_dir, jobs::RestartOptions ro, uint64_t log_max_bytes, int log_keep)
      : dir_(std::move(state_dir)), file_(dir_ + "/instrument.json"), ro_(ro), log_max_(log_max_bytes), log_keep_(log_keep) {
    for (auto& p : procs_) p.backoff = jobs::RestartBackoff(ro);
  }

  int Run() {
    if (!ReadState(file_, &st_)) {
      AFM_LOG(kSup, "no readable state file %s", file_.c_str());
      return 1;
    }
    st_["supervisor_pid"] = static_cast<int>(getpid());
    st_["services"] = Json::object();
    st_["restarts"] = Json::object();
    st_["roudi_restarts"] = 0;
    st_["started_unix_s"] = static_cast<double>(std::time(nullptr));
    name_ = st_.value("instrument", std::string("afm"));
    if (auto s = UseRoudi(false); !s.ok()) {
      AFM_LOG(kSup, "%s", s.message().c_str());
      st_["error"] = s.message();
      (void)WriteState(file_, st_);
      return 1;
    }
    skip_[1] = st_.value("external_controller", false);  // another controller answers (afm up --external-controller)
    for (int i = 0; i < 4; ++i)
      if (!skip_[i]) StartService(i, false);
    Save();
    double last_rotate = Now();
    while (!g_stop.load()) {
      const double now = Now();
      int status = 0;
      if (roudi_ > 0 && roudi_child_ && waitpid(roudi_, &status, WNOHANG) == roudi_)
        RecoverRoudi(ExitText(status));
      else if (roudi_ > 0 && !roudi_child_ && !ProcessAlive(roudi_))
        RecoverRoudi("ended (started by another instrument's supervisor)");
      for (int i = 0; i < 4; ++i) {
        Proc& p = procs_[i];
        if (skip_[i]) continue;
        if (p.pid > 0 && waitpid(p.pid, &status, WNOHANG) == p.pid) {
          const double delay = p.backoff.OnExit(p.started_s, now);
          p.restart_at_s = now + delay;
          Json& r = st_["restarts"][kServices[i]];
          r["count"] = p.backoff.restarts();
          r["last_exit"] = ExitText(status);
          r["last_exit_unix_s"] = static_cast<double>(std::time(nullptr));
          r["next_delay_s"] = delay;
          AFM_LOG(kSup, "%s (pid %d) %s after %.1f s; restart %d in %.1f s", kServices[i], p.pid, ExitText(status).c_str(),
                  now - p.started_s, p.backoff.restarts(), delay);
          p.pid = 0;
          Save();
          if (RoudiWedged(status, kServices[i])) {
            // iceoryx gave up registering it: RouDi is alive but answers nobody (it can hang
            // cleaning up after a process killed inside a shared-memory operation). Only a
            // RouDi restart recovers: kill it and restart it with every service.
            AFM_LOG(kSup, "%s could not register with iox-roudi (pid %d): killing RouDi to restart it with every service", kServices[i],
                    roudi_);
            kill(roudi_, SIGKILL);
            int rs = 0;
            if (roudi_child_) waitpid(roudi_, &rs, 0);
            for (int k = 0; k < 100 && ProcessAlive(roudi_); ++k) SleepMs(50);
            RecoverRoudi(roudi_child_ ? ExitText(rs) : "killed");
            break;
          }
        }
        if (p.pid == 0 && roudi_ > 0 && now >= p.restart_at_s) {
          StartService(i, true);
          Save();
        }
      }
      if (now - last_rotate > 5.0) {
        last_rotate = now;
        for (const char* s : kServices) RotateLog(dir_ + "/logs/" + s + ".log", log_max_, log_keep_);
        RotateLog(dir_ + "/logs/roudi.log", log_max_, log_keep_);
        RotateLog(dir_ + "/logs/supervisor.log", log_max_, log_keep_);
      }
      usleep(100 * 1000);  // a signal ends it early
    }
    AFM_LOG(kSup, "stopping the instrument");
    StopServices();
    if (const pid_t r = roudi_; r > 0) {
      const bool last = ReleaseRoudi(
          name_, r, [r] { AFM_LOG(kSup, "iox-roudi (pid %d) %s", r, StopProcess(r, kStopTimeoutS) ? "stopped" : "did not stop"); });
      if (!last) AFM_LOG(kSup, "iox-roudi (pid %d) left running: other instruments use it", r);
    }
    std::remove(file_.c_str());
    AFM_LOG(kSup, "stopped");
    return 0;
  }

 private:
  struct Proc {
    pid_t pid = 0;
    double started_s = 0, restart_at_s = 0;  // Now() clock
    jobs::RestartBackoff backoff;
  };

  // A service aborted because RouDi did not answer its registration (iceoryx's "Timeout
  // registering at RouDi", after 60 s): its log's last 16 KiB say so.
  bool RoudiWedged(int status, const char* svc) const {
    if (!(WIFSIGNALED(status) && WTERMSIG(status) == SIGABRT) || roudi_ <= 0) return false;
    std::ifstream f(dir_ + "/logs/" + svc + ".log", std::ios::binary | std::ios::ate);
    if (!f) return false;
    const std::streamoff size = f.tellg();
    const std::streamoff from = size > 16384 ? size - 16384 : 0;
    f.seekg(from);
    std::string tail(static_cast<size_t>(size - from), '\0');
    f.read(tail.data(), static_cast<std::streamsize>(tail.size()));
    return tail.find("Timeout registering at RouDi") != std::string::npos;
  }

  void Save() {
    for (int i = 0; i < 4; ++i) st_["services"][kServices[i]] = static_cast<int>(procs_[i].pid);
    st_["roudi_pid"] = static_cast<int>(roudi_);
    if (auto s = WriteState(file_, st_); !s.ok()) AFM_LOG(kSup, "%s", s.message().c_str());
  }

  // The machine's RouDi for this instrument (roudi_lease.hpp): the one other instruments run, or
  // a new one (StartRoudi) when none answers.
  Status UseRoudi(bool append_log) {
    auto a = AcquireRoudi(name_, getpid(), [&]() -> Result<pid_t> {
      AFM_RETURN_IF_ERROR(StartRoudi(append_log));
      return roudi_;
    });
    if (!a.ok()) {
      roudi_ = 0;
      return a.status();
    }
    roudi_ = a->pid;
    roudi_child_ = a->started;
    st_["own_roudi"] = a->started;
    if (!a->started) AFM_LOG(kSup, "iox-roudi (pid %d) is shared: started by another instrument's supervisor", roudi_);
    return Status::Ok();
  }

  // RouDi with the project's config; ready when its socket accepts connections (15 s at most).
  Status StartRoudi(bool append_log) {
    const std::string bin = RoudiBinary(), cfg = RoudiConfig(), log = dir_ + "/logs/roudi.log";
    if (bin.empty()) return Status::NotFound("iox-roudi not found (Debian package iceoryx; ./deploy/setup.sh installs it)");
    if (cfg.empty()) return Status::NotFound("deploy/roudi.toml not found (set AFM_ROUDI_CONFIG)");
    if (!append_log) std::remove(log.c_str());
    auto rp = SpawnDetached({bin, "-c", cfg}, log);
    if (!rp.ok()) return rp.status();
    roudi_ = *rp;
    for (const double t0 = Now(); Now() - t0 < 15;) {
      if (transport::RoudiRunning()) {
        AFM_LOG(kSup, "iox-roudi started (pid %d)", roudi_);
        return Status::Ok();
      }
      int status = 0;
      if (waitpid(roudi_, &status, WNOHANG) == roudi_) {
        roudi_ = 0;
        return Status::Unavailable("iox-roudi " + ExitText(status) + "; its log (" + log + "):\n" + TailFile(log, 15));
      }
      SleepMs(20);
    }
    return Status::DeadlineExceeded("iox-roudi did not become ready within 15 s; its log (" + log + "):\n" + TailFile(log, 15));
  }

  void StartService(int i, bool append_log) {
    Proc& p = procs_[i];
    auto pid = SpawnService(kServices[i], st_, dir_, append_log);
    if (!pid.ok()) {
      const double delay = p.backoff.OnExit(Now(), Now());
      p.restart_at_s = Now() + delay;
      AFM_LOG(kSup, "%s cannot start (%s); next try in %.1f s", kServices[i], pid.message().c_str(), delay);
      return;
    }
    p.pid = *pid;
    p.started_s = Now();
    AFM_LOG(kSup, "%s started (pid %d)", kServices[i], p.pid);
  }

  // Tuner, scan, controller, plant: afm-scan ends a running attempt before the plant goes.
  void StopServices() {
    for (int i = 3; i >= 0; --i) {
      if (procs_[i].pid <= 0) continue;
      const bool ok = StopProcess(procs_[i].pid, kStopTimeoutS);
      AFM_LOG(kSup, "%s (pid %d) %s", kServices[i], procs_[i].pid, ok ? "stopped" : "did not stop");
      procs_[i].pid = 0;
    }
  }

  // RouDi exited: the services lose shared memory. Stop them, start RouDi again (until it starts,
  // with the back-off; or attach to the one another instrument's supervisor started first), then
  // every service.
  void RecoverRoudi(const std::string& why) {
    AFM_LOG(kSup, "iox-roudi (pid %d) %s: restarting it and every service", roudi_, why.c_str());
    roudi_ = 0;
    st_["roudi_restarts"] = st_.value("roudi_restarts", 0) + 1;
    StopServices();
    Save();
    jobs::RestartBackoff b(ro_);
    for (double t = Now(); !g_stop.load(); t = Now()) {
      if (auto s = UseRoudi(true); s.ok())
        break;
      else
        AFM_LOG(kSup, "%s", s.message().c_str());
      const double d = b.OnExit(t, Now());
      for (const double t0 = Now(); Now() - t0 < d && !g_stop.load();) SleepMs(50);
    }
    if (g_stop.load()) return;
    const double now = Now();
    for (int i = 0; i < 4; ++i) {
      if (skip_[i]) continue;
      Json& r = st_["restarts"][kServices[i]];
      procs_[i].backoff.OnExit(now, now);
      r["count"] = procs_[i].backoff.restarts();
      r["last_exit"] = "stopped: iox-roudi " + why;
      r["last_exit_unix_s"] = static_cast<double>(std::time(nullptr));
      StartService(i, true);
    }
    Save();
  }

  std::string dir_, file_;
  jobs::RestartOptions ro_;
  uint64_t log_max_;
  int log_keep_;
  Json st_;
  std::string name_;  // the instrument
  pid_t roudi_ = 0;
  bool roudi_child_ = false;  // started by this supervisor (else another instrument's)
  Proc procs_[4];
  bool skip_[4] = {false, false, false, false};  // not started nor restarted
};

int Supervise(const std::vector<std::string>& argv) {
  Args a("supervise", "--state-dir DIR");
  a.opt("state-dir", "", "the instrument's state folder (instrument.json, logs/); written by afm up")
      .opt("initial-backoff-s", "2", "delay before the first restart of a service, s, [0, 60] (2: after RouDi noticed the exit)")
      .opt("max-backoff-s", "30", "the longest delay between restarts, s, [initial, 3600]")
      .opt("stable-after-s", "60", "a run this long resets the back-off, s, [1, 86400]")
      .opt("log-max-bytes", "16777216", "logs larger than this are rotated, bytes, [4096, 1e12]")
      .opt("log-keep", "3", "rotated logs kept per process, [1, 100]")
      .epilog("Started by `afm up` (not meant to be run by hand); stopped by `afm down` (SIGTERM).");
  if (!a.parse(argv)) return a.exit_code();
  if (a.get("state-dir").empty()) {
    std::fprintf(stderr, "afm supervise: --state-dir is required\n");
    return 2;
  }
  jobs::RestartOptions ro;
  double max_bytes = 0, keep = 0;
  for (auto st :
       {a.number_in("initial-backoff-s", 0, 60, false, &ro.initial_backoff_s),
        a.number_in("max-backoff-s", 0, 3600, false, &ro.max_backoff_s), a.number_in("stable-after-s", 1, 86400, false, &ro.stable_after_s),
        a.number_in("log-max-bytes", 4096, 1e12, true, &max_bytes), a.number_in("log-keep", 1, 100, true, &keep)})
    if (!st.ok()) {
      std::fprintf(stderr, "afm supervise: %s\n", st.message().c_str());
      return 2;
    }
  if (std::string why; !ro.IsValid(&why)) {
    std::fprintf(stderr, "afm supervise: %s\n", why.c_str());
    return 2;
  }
  std::signal(SIGTERM, OnStopSignal);
  std::signal(SIGINT, OnStopSignal);
  std::signal(SIGHUP, SIG_IGN);
  std::signal(SIGPIPE, SIG_IGN);
  Supervisor s(a.get("state-dir"), ro, static_cast<uint64_t>(max_bytes), static_cast<int>(keep));
  return s.Run();
}

}  // namespace

}  // namespace afm::cli

AFM_COMMAND("supervise", "the supervisor `afm up` leaves running: restarts dead services with back-off (not for direct use)",
            afm::cli::Supervise);
