#include "instrument.hpp"

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <deque>
#include <filesystem>
#include <fstream>
#include <thread>

namespace afm::cli {

std::string StateDir(const std::string& instrument) {
  if (const char* s = std::getenv("AFM_STATE_DIR"); s && *s) return s;
  return "/tmp/afm-" + instrument;
}

std::string ExeDir() {
  std::error_code ec;
  auto p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

bool ProcessAlive(pid_t pid) {
  if (pid <= 0) return false;
  // Reap it if it is our child and ended.
  int st = 0;
  if (waitpid(pid, &st, WNOHANG) == pid) return false;
  if (kill(pid, 0) != 0) return false;
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string a, b, state;
  f >> a >> b >> state;
  return state != "Z";
}

Result<pid_t> SpawnDetached(const std::vector<std::string>& argv, const std::string& log,
                            const std::vector<std::pair<std::string, std::string>>& env) {
  if (argv.empty()) return Status::InvalidArgument("spawn: empty command");
  if (access(argv[0].c_str(), X_OK) != 0) return Status::NotFound("spawn: " + argv[0] + " is not an executable");
  const pid_t pid = fork();
  if (pid < 0) return Status::ResourceExhausted("spawn: fork failed");
  if (pid == 0) {
    setsid();
    for (const auto& [k, v] : env) v.empty() ? unsetenv(k.c_str()) : setenv(k.c_str(), v.c_str(), 1);
    const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (fd >= 0) {
      dup2(fd, 1);
      dup2(fd, 2);
      close(fd);
    }
    const int nul = open("/dev/null", O_RDONLY);
    if (nul >= 0) {
      dup2(nul, 0);
      close(nul);
    }
    std::vector<char*> args;
    for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
    args.push_back(nullptr);
    execv(args[0], args.data());
    _exit(127);
  }
  return pid;
}

bool StopProcess(pid_t pid, double timeout_s) {
  if (!ProcessAlive(pid)) return true;
  kill(pid, SIGINT);
  const double t0 = Now();
  while (Now() - t0 < timeout_s) {
    if (!ProcessAlive(pid)) return true;
    SleepMs(20);
  }
  kill(pid, SIGKILL);
  for (int i = 0; i < 100 && ProcessAlive(pid); ++i) SleepMs(10);
  return !ProcessAlive(pid);
}

std::string TailFile(const std::string& path, int lines) {
  std::ifstream f(path);
  std::deque<std::string> q;
  std::string l;
  while (std::getline(f, l)) {
    q.push_back(l);
    if (static_cast<int>(q.size()) > lines) q.pop_front();
  }
  std::string out;
  for (const auto& s : q) out += "    " + s + "\n";
  return out;
}

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }
void SleepMs(int ms) { std::this_thread::sleep_for(std::chrono::milliseconds(ms)); }

Result<Client> Client::Connect(const std::string& role, const std::vector<std::string>& services, double wait_s) {
  auto cfg = transport::DdsConfig::FromEnv();
  if (!cfg.ok()) return cfg.status();
  auto n = transport::DdsNode::Create(*cfg, role);
  if (!n.ok()) return n.status();
  Client c;
  c.node = std::move(*n);
  c.role = role;
  if (!c.node->secure() || services.empty()) return c;
  const double t0 = Now();
  while (Now() - t0 < wait_s) {
    bool all = true;
    for (const auto& s : services) all = all && c.node->PeerReady(s + "@" + c.node->instrument());
    if (all) break;
    auto r = c.Renew(services);
    if (!r.ok()) return r.status();
    SleepMs(20);
  }
  c.waited_s = Now() - t0;
  return c;
}

Result<bool> Client::Renew(const std::vector<std::string>& services, double stuck_s) {
  if (!node->secure()) return false;
  bool stuck = false;
  for (const auto& p : node->StuckHandshakes(stuck_s))
    for (const auto& s : services) stuck = stuck || p == s + "@" + node->instrument();
  if (!stuck) return false;
  const transport::DdsConfig cfg = node->config();
  node.reset();
  auto n = transport::DdsNode::Create(cfg, role);
  if (!n.ok()) return n.status();
  node = std::move(*n);
  if (std::getenv("AFM_DDS_LOG") != nullptr) std::fprintf(stderr, "[%s] a DDS Security handshake stalled: new participant\n", role.c_str());
  return true;
}

Result<std::vector<std::string>> WriteResultFiles(const msg::JobResult& r, const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) return Status::Io("cannot create " + dir + ": " + ec.message());
  std::vector<std::string> out;
  for (const auto& f : r.files()) {
    const std::string& name = f.name();
    if (name.empty() || name.find('/') != std::string::npos || name[0] == '.')
      return Status::InvalidArgument("result file name '" + name + "' refused");
    const std::string p = dir + "/" + name;
    std::ofstream o(p, std::ios::binary);
    o.write(reinterpret_cast<const char*>(f.data().data()), static_cast<std::streamsize>(f.data().size()));
    if (!o) return Status::Io("cannot write " + p);
    out.push_back(p);
  }
  return out;
}

}  // namespace afm::cli
