// The instrument's status under load (issue 11, "Load"): a real instrument (`afm up`: RouDi and
// the four services, state and data in a temporary folder, its own DDS domain), five clients
// submitting 40 tiny jobs each (200; each keeps at most 10 of its jobs unfinished, under the
// default queue capacity of 100), and a sixth participant asking for the job list every 50 ms.
//   BM_StatusQueryUnderLoad   JobQuery -> JobList round trip under that load: p50 / p99 / max in
//                             ms; jobs done and lost, jobs/s; afm_status_p50_ms: the wall time of
//                             the command `afm status --json` (process start, DDS discovery, its
//                             1.2 s of heartbeat collection, the query) at the same time
// Needs that no other RouDi runs on the machine (waits 20 s for one to end, skips otherwise).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "../tests/jobs/job_fixtures.hpp"
#include "../tests/system/load_clients.hpp"
#include "afm/transport/shm.hpp"

namespace {

using afm_load::LoadClient;
using afm_load::Now;

const std::string kBin = AFM_BIN_DIR;

// One instrument for the benchmark, brought up and down with the afm command.
struct Instrument {
  std::string dir, error;
  Instrument() {
    for (const double t0 = Now(); afm::transport::RoudiRunning() && Now() - t0 < 20;)
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    if (afm::transport::RoudiRunning()) {
      error = "another RouDi is running on this machine (afm down first)";
      return;
    }
    char tmpl[] = "/tmp/afm-load-bench-XXXXXX";
    dir = mkdtemp(tmpl);
    setenv("AFM_DDS_DOMAIN", std::to_string(200 + (getpid() + 15) % 30).c_str(), 1);
    setenv("AFM_INSTRUMENT", "loadbench", 1);
    setenv("AFM_DDS_INTERFACES", "127.0.0.1", 1);
    setenv("AFM_STATE_DIR", (dir + "/state").c_str(), 1);
    unsetenv("AFM_DDS_PEERS");
    if (std::system((kBin + "/afm up --data " + dir + "/data >" + dir + "/up.log 2>&1").c_str()) != 0)
      error = "afm up failed (" + dir + "/up.log)";
  }
  ~Instrument() {
    if (dir.empty()) return;
    (void)std::system((kBin + "/afm down >/dev/null 2>&1").c_str());
    std::error_code ec;
    if (error.empty()) std::filesystem::remove_all(dir, ec);
  }
};

void BM_StatusQueryUnderLoad(benchmark::State& s) {
  Instrument in;
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  constexpr int kClients = 5, kPerClient = 40, kWindow = 10;
  std::vector<std::unique_ptr<LoadClient>> clients;
  std::string why;
  for (int i = 0; i < kClients; ++i) {
    clients.push_back(LoadClient::Connect("bench-c" + std::to_string(i), true, 20, &why));
    if (!clients.back()) return s.SkipWithError(why.c_str());
  }
  auto status = LoadClient::Connect("bench-status", false, 20, &why);
  if (!status) return s.SkipWithError(why.c_str());
  const std::string job = afm::jobs::test_support::TinyJobDoc().dump();
  std::vector<double> rt, cli;
  int unanswered = 0, done = 0, lost = 0;
  double load_s = 0;
  for (auto _ : s) {
    std::atomic<int> running{kClients};
    std::vector<std::thread> threads;
    const double t0 = Now();
    for (int i = 0; i < kClients; ++i)
      threads.emplace_back([&, i] {
        LoadClient& c = *clients[i];
        int submitted = 0;
        while (Now() - t0 < 900 && static_cast<int>(c.results().size()) < kPerClient) {
          while (submitted < kPerClient && submitted - static_cast<int>(c.results().size()) < kWindow)
            c.Submit("bench-c" + std::to_string(i) + "-" + std::to_string(submitted++), job);
          c.Poll(std::chrono::milliseconds(20));
        }
        --running;
      });
    // `afm status --json` now and then, as a person would run it.
    std::thread cmd([&] {
      while (running.load() > 0) {
        const double c0 = Now();
        const int rc = std::system((kBin + "/afm status --json >/dev/null 2>&1").c_str());
        if (rc == 0) cli.push_back(Now() - c0);
        for (int k = 0; k < 20 && running.load() > 0; ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      }
    });
    while (running.load() > 0) {
      const double q = status->QueryRoundTrip(5);
      if (q < 0)
        ++unanswered;
      else
        rt.push_back(q);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    for (auto& t : threads) t.join();
    cmd.join();
    load_s = Now() - t0;
  }
  for (const auto& c : clients) {
    int ok = 0;
    for (const auto& r : c->results()) ok += r.state == afm::msg::JOB_DONE ? 1 : 0;
    done += ok;
    lost += kPerClient - static_cast<int>(c->results().size());
  }
  s.counters["queries"] = static_cast<double>(rt.size());
  s.counters["unanswered"] = unanswered;
  s.counters["max_ms"] = rt.empty() ? 0 : *std::max_element(rt.begin(), rt.end()) * 1e3;
  s.counters["p50_ms"] = afm_load::Quantile(rt, 0.5) * 1e3;
  s.counters["p99_ms"] = afm_load::Quantile(rt, 0.99) * 1e3;
  s.counters["jobs_done"] = done;
  s.counters["jobs_lost"] = lost;
  s.counters["jobs_per_s"] = done / load_s;
  s.counters["afm_status_runs"] = static_cast<double>(cli.size());
  s.counters["afm_status_p50_ms"] = afm_load::Quantile(cli, 0.5) * 1e3;
}
BENCHMARK(BM_StatusQueryUnderLoad)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
