// The system tests' common ground (tests/system/*_test.cpp): shell commands, files, and the
// fixture that brings an instrument up with `afm up` in its own DDS domain, instrument name, state
// and data folders and takes it down in TearDown, also when the test failed. Only one RouDi can run
// on a machine: ctest runs these tests under one resource lock, and a test refuses to start when
// another RouDi is already running.
#pragma once
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <thread>

namespace afm_system {

namespace fs = std::filesystem;

inline const std::string kBin = AFM_BIN_DIR;
inline const std::string kJobs = std::string(AFM_TEST_DATA_DIR) + "/jobs";

inline bool RoudiRunning() {
  const int fd = socket(AF_UNIX, SOCK_DGRAM, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof(addr.sun_path), "/tmp/roudi");
  const bool ok = connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  close(fd);
  return ok;
}

struct Cmd {
  int rc = -1;
  std::string out;
};

// Runs a shell command (stderr merged), returns its exit code and output.
inline Cmd Sh(const std::string& cmd) {
  Cmd c;
  FILE* p = popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return c;
  std::array<char, 4096> buf;
  size_t n;
  while ((n = fread(buf.data(), 1, buf.size(), p)) > 0) c.out.append(buf.data(), n);
  const int st = pclose(p);
  c.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return c;
}

inline bool Has(const std::string& out, const char* s) { return out.find(s) != std::string::npos; }

inline std::string Slurp(const std::string& p) {
  std::ifstream f(p, std::ios::binary);
  std::ostringstream os;
  os << f.rdbuf();
  return os.str();
}

// Every file of `expected` (not its folders) exists in `actual` with the same bytes.
inline void ExpectSameFiles(const std::string& expected, const std::string& actual, int min_files = 19) {
  int n = 0;
  for (const auto& e : fs::directory_iterator(expected)) {
    if (!e.is_regular_file()) continue;
    const std::string name = e.path().filename().string();
    if (name == "status.json") continue;  // names the job
    ASSERT_TRUE(fs::exists(actual + "/" + name)) << name << " missing in " << actual;
    EXPECT_TRUE(Slurp(e.path().string()) == Slurp(actual + "/" + name)) << name << " differs";
    ++n;
  }
  EXPECT_GE(n, min_files);
}

class Instrument : public ::testing::Test {
 protected:
  void SetUp() override {
    // The RouDi of a test before (tests/system/shm_bounds_test.cpp stops its own once its
    // process has ended) may still be shutting down.
    for (int i = 0; i < 300 && RoudiRunning(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_FALSE(RoudiRunning()) << "a RouDi is already running on this machine (an instrument from `afm up`?); "
                                    "the system tests need their own: stop it with `afm down` first";
    static int counter = 0;
    char tmpl[] = "/tmp/afm-systest-XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    const int domain = 100 + (getpid() + 7 * counter++) % 100;
    setenv("AFM_DDS_DOMAIN", std::to_string(domain).c_str(), 1);
    setenv("AFM_INSTRUMENT", ("sys" + std::to_string(getpid())).c_str(), 1);
    setenv("AFM_STATE_DIR", (dir_ + "/state").c_str(), 1);
    if (!getenv("AFM_KEEP_INTERFACES")) setenv("AFM_DDS_INTERFACES", "127.0.0.1", 1);
    unsetenv("AFM_DDS_PEERS");
  }
  void TearDown() override {
    if (up_) {
      const Cmd d = Sh(kBin + "/afm down");
      if (HasFailure()) {
        std::printf("afm down:\n%s\nservice logs:\n", d.out.c_str());
        for (const char* s : {"supervisor", "roudi", "afm-plant", "afm-controller", "afm-scan", "afm-tuner"})
          std::printf("--- %s\n%s\n", s, Slurp(dir_ + "/state/logs/" + s + ".log").substr(0, 4000).c_str());
      }
    }
    if (HasFailure()) {  // the failures again, after the logs: a report that keeps only the tail shows them
      const auto* r = ::testing::UnitTest::GetInstance()->current_test_info()->result();
      for (int i = 0; i < r->total_part_count(); ++i)
        if (r->GetTestPartResult(i).failed())
          std::printf("failure %d: %s:%d: %s\n", i + 1, r->GetTestPartResult(i).file_name() ? r->GetTestPartResult(i).file_name() : "?",
                      r->GetTestPartResult(i).line_number(), std::string(r->GetTestPartResult(i).message()).substr(0, 600).c_str());
    }
    if (!tmpfs_.empty()) Sh("umount " + tmpfs_);
    std::error_code ec;
    if (!HasFailure() && !getenv("AFM_SYSTEST_KEEP")) fs::remove_all(dir_, ec);  // AFM_SYSTEST_KEEP=1: keep the logs
  }
  // AFM_SYSTEST_RT=SPEC (e.g. fifo=80,cpu=0,mlock): every instrument of the tests with the
  // real-time options on both loops (afm up --rt-plant SPEC --rt-controller SPEC; issue 15: the
  // instrument tests must still pass with them); a test's own --rt-* options win.
  void Up(const std::string& extra = "") {
    std::string rt;
    if (const char* e = getenv("AFM_SYSTEST_RT"); e && *e && extra.find("--rt-") == std::string::npos)
      rt = std::string(" --rt-plant ") + e + " --rt-controller " + e;
    const Cmd c = Sh(kBin + "/afm up --data " + dir_ + "/data " + extra + rt);
    ASSERT_EQ(c.rc, 0) << c.out;
    up_ = true;
  }
  // Waits until attempt `attempt` of job `id` has at least n complete image lines persisted
  // (data/jobs/<id>/lines/attempt-<k>.jsonl, polled every 10 ms: quicker than `afm status`, so a
  // test can act in the middle of a job that a fast machine scans in a few seconds). False after
  // timeout_s.
  bool WaitPersistedLines(const std::string& id, int attempt, int n, double timeout_s) {
    const std::string f = dir_ + "/data/jobs/" + id + "/lines/attempt-" + std::to_string(attempt) + ".jsonl";
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < timeout_s) {
      const std::string rows = Slurp(f);
      if (std::count(rows.begin(), rows.end(), '\n') >= n) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  // The supervisor's line of `afm status` for a service ("afm-plant restarts 1 (last: ...)").
  std::string SupervisionLine(const std::string& svc) {
    std::istringstream in(Sh(kBin + "/afm status").out);
    for (std::string l; std::getline(in, l);)
      if (l.rfind("  " + svc + " ", 0) == 0 && l.find("restarts") != std::string::npos) return l;
    return "(no line for " + svc + ")";
  }
  // The pid of a running service (the supervisor's state file; 0 while it is being restarted).
  int ServicePid(const std::string& s) {
    auto st = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
    const int pid = st["services"][s].get<int>();
    EXPECT_GT(pid, 0) << s;
    return pid > 0 ? pid : -1;  // never kill(0, ...): that is the process group
  }
  // afm sim of job into dir_/sim_out succeeds and writes the files dir_/actual holds, bit for bit.
  void ExpectSimGives(const std::string& job, const std::string& sim_out, const std::string& actual) {
    const Cmd sim = Sh(kBin + "/afm sim --job " + job + " --out " + dir_ + "/" + sim_out);
    ASSERT_EQ(sim.rc, 0) << sim.out;
    ExpectSameFiles(dir_ + "/" + sim_out, dir_ + "/" + actual);
  }
  // The instrument runs job (afm submit --wait as id, result in dir_/out) and gives afm sim's
  // files (afm sim's in dir_/sim_out).
  void ExpectInstrumentGivesSim(const std::string& job, const std::string& id, const std::string& out, const std::string& sim_out) {
    const Cmd s = Sh(kBin + "/afm submit " + job + " --wait --quiet --id " + id + " --out " + dir_ + "/" + out);
    ASSERT_EQ(s.rc, 0) << s.out;
    ExpectSimGives(job, sim_out, out);
  }
  std::string dir_;
  std::string tmpfs_;  // a tmpfs mounted by the test (unmounted in TearDown)
  bool up_ = false;
};

}  // namespace afm_system
