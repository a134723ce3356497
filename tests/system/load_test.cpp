// Issue 11, "Load", against the real processes (`afm up`: RouDi and the four services, one DDS
// domain per test): several clients submitting at once, a burst past the queue's capacity, and a
// soak of continuous small jobs watching every service's resident memory. The clients are
// afm_load::LoadClient participants (tests/system/load_clients.hpp), each its own DDS participant.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <map>
#include <mutex>
#include <thread>

#include "../jobs/job_fixtures.hpp"
#include "load_clients.hpp"
#include "system_fixture.hpp"

namespace {

using namespace afm_system;
using afm_load::LoadClient;
using afm_load::Now;
namespace msg = afm::msg;

// The tiny job of the job library's tests (2 lines of 16 pixels on thesis-rig).
std::string Tiny() { return afm::jobs::test_support::TinyJobDoc().dump(); }

class InstrumentLoad : public Instrument {
 protected:
  std::unique_ptr<LoadClient> Client(const std::string& name, bool with_results) {
    std::string why;
    auto c = LoadClient::Connect(name, with_results, 20, &why);
    EXPECT_NE(c, nullptr) << why;
    return c;
  }
};

// Asks for the job list every 100 ms on its own participant while the load runs and keeps every
// round trip (JobQuery -> its JobList, s; a query unanswered within 5 s counts as 5 s).
class StatusPoller {
 public:
  explicit StatusPoller(LoadClient* c) : c_(c), t_([this] { Run(); }) {}
  ~StatusPoller() { Stop(); }
  void Stop() {
    stop_ = true;
    if (t_.joinable()) t_.join();
  }
  std::vector<double> times() {
    std::lock_guard<std::mutex> l(mu_);
    return times_;
  }

 private:
  void Run() {
    while (!stop_) {
      const double rt = c_->QueryRoundTrip(5);
      {
        std::lock_guard<std::mutex> l(mu_);
        times_.push_back(rt < 0 ? 5.0 : rt);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
  }
  LoadClient* c_;
  std::atomic<bool> stop_{false};
  std::mutex mu_;
  std::vector<double> times_;
  std::thread t_;
};

// Five clients submit 10 tiny jobs each at the same moment (each client's 10 back to back, not
// waiting for the acks): every submission is acknowledged exactly once and accepted, every job
// runs and its result reaches its client exactly once, each client's jobs run in the order it
// submitted them, the instrument's job list holds each of the 50 once, done after one attempt;
// and every status query during the load is answered within 2 s.
TEST_F(InstrumentLoad, FiveClientsAtOnceAllAcknowledgedNoneLostOrDuplicatedEachInOrder) {
  Up();
  constexpr int kClients = 5, kPerClient = 10;
  std::vector<std::unique_ptr<LoadClient>> clients;
  for (int i = 0; i < kClients; ++i) {
    clients.push_back(Client("load-c" + std::to_string(i), true));
    ASSERT_NE(clients.back(), nullptr);
  }
  auto status = Client("load-status", false);
  ASSERT_NE(status, nullptr);
  const std::string job = Tiny();
  const double t0 = Now();
  StatusPoller poller(status.get());
  std::vector<std::thread> threads;
  std::vector<int> written(kClients, 0);
  for (int i = 0; i < kClients; ++i)
    threads.emplace_back([&, i] {
      LoadClient& c = *clients[i];
      for (int k = 0; k < kPerClient; ++k) written[i] += c.Submit("c" + std::to_string(i) + "-" + std::to_string(k), job) ? 1 : 0;
      while (Now() - t0 < 200 && (c.acks().size() < kPerClient || c.results().size() < kPerClient)) c.Poll(std::chrono::milliseconds(20));
      c.Poll(std::chrono::milliseconds(200));  // anything late (a duplicate) would show here
    });
  for (auto& t : threads) t.join();
  const double load_s = Now() - t0;
  poller.Stop();
  for (int i = 0; i < kClients; ++i) {
    const LoadClient& c = *clients[i];
    EXPECT_EQ(written[i], kPerClient) << "client " << i;
    std::map<std::string, int> acked;
    for (const auto& a : c.acks()) {
      ++acked[a.job_id()];
      EXPECT_TRUE(a.accepted()) << a.job_id() << ": " << a.reason();
      EXPECT_EQ(a.refusal(), msg::REFUSAL_NONE) << a.job_id();
    }
    std::vector<std::string> ran;
    std::map<std::string, int> got;
    for (const auto& r : c.results()) {
      ran.push_back(r.job_id);
      ++got[r.job_id];
      EXPECT_EQ(r.state, msg::JOB_DONE) << r.job_id << ": " << r.reason;
    }
    std::vector<std::string> order;
    for (int k = 0; k < kPerClient; ++k) {
      const std::string id = "c" + std::to_string(i) + "-" + std::to_string(k);
      order.push_back(id);
      EXPECT_EQ(acked[id], 1) << id << " acknowledged " << acked[id] << " times";
      EXPECT_EQ(got[id], 1) << id << ": result received " << got[id] << " times";
    }
    EXPECT_EQ(c.acks().size(), static_cast<size_t>(kPerClient)) << "client " << i;
    EXPECT_EQ(ran, order) << "client " << i << " jobs did not run in submission order";
  }
  // The instrument's own list (acceptance order): the 50 jobs, each once, done after one
  // attempt, each client's in its submission order.
  std::string list;
  ASSERT_GE(status->QueryRoundTrip(5, &list), 0);
  const auto jobs = nlohmann::json::parse(list);
  std::map<std::string, int> next;  // client prefix -> the next k expected
  int listed = 0;
  for (const auto& j : jobs) {
    const std::string id = j["job_id"].get<std::string>();
    const std::string client = id.substr(0, id.find('-'));
    EXPECT_EQ(id, client + "-" + std::to_string(next[client]++)) << "acceptance order";
    EXPECT_EQ(j["state"], "done") << id;
    EXPECT_EQ(j["attempts"].get<int>(), 1) << id;
    ++listed;
  }
  EXPECT_EQ(listed, kClients * kPerClient);
  auto rt = poller.times();
  ASSERT_GE(rt.size(), 10u) << "too few status queries during the load";
  const double max_s = *std::max_element(rt.begin(), rt.end());
  const double p50 = afm_load::Quantile(rt, 0.5), p99 = afm_load::Quantile(rt, 0.99);
  std::printf("[load] %d jobs from %d clients in %.1f s; %zu status queries: p50 %.1f ms, p99 %.1f ms, max %.1f ms\n",
              kClients * kPerClient, kClients, load_s, rt.size(), p50 * 1e3, p99 * 1e3, max_s * 1e3);
  EXPECT_LT(max_s, 2.0) << "a status reply took longer than 2 s under load";
}

// 1000 submissions in one burst against the default capacity of 100 unfinished jobs, while the
// first one runs (a 160-line job, longer than the burst): every one of the 1000 is acknowledged
// exactly once, none dropped by a reader's or writer's history; the first 100 (in submission
// order) are accepted, the other 900 refused with queue_full naming the limit.
TEST_F(InstrumentLoad, ABurstOf1000SubmitsFillsTheDefaultCapacityAndRefusesTheRestAsQueueFull) {
  Up();
  auto c = Client("load-burst", false);
  ASSERT_NE(c, nullptr);
  const std::string first = Slurp(kJobs + "/long-steps.json"), job = Tiny();
  constexpr int kBurst = 1000, kCapacity = 100;
  int written = 0;
  const double t0 = Now();
  for (int k = 0; k < kBurst; ++k) written += c->Submit("b-" + std::to_string(k), k == 0 ? first : job) ? 1 : 0;
  const double write_s = Now() - t0;
  while (Now() - t0 < 60 && c->acks().size() < static_cast<size_t>(kBurst)) c->Poll(std::chrono::milliseconds(20));
  const double ack_s = Now() - t0;
  c->Poll(std::chrono::milliseconds(300));
  EXPECT_EQ(written, kBurst);
  std::map<std::string, int> count;
  int accepted = 0, full = 0;
  for (const auto& a : c->acks()) {
    const int k = std::stoi(a.job_id().substr(2));
    ++count[a.job_id()];
    if (a.accepted()) {
      ++accepted;
      EXPECT_LT(k, kCapacity) << a.job_id() << " accepted past the capacity";
    } else {
      EXPECT_GE(k, kCapacity) << a.job_id() << " refused: " << a.reason();
      EXPECT_EQ(a.refusal(), msg::REFUSAL_QUEUE_FULL) << a.job_id() << ": " << a.reason();
      EXPECT_NE(a.reason().find("the limit 100 (queue_capacity)"), std::string::npos) << a.reason();
      full += a.refusal() == msg::REFUSAL_QUEUE_FULL ? 1 : 0;
    }
  }
  EXPECT_EQ(c->acks().size(), static_cast<size_t>(kBurst)) << "acks lost or duplicated";
  EXPECT_EQ(count.size(), static_cast<size_t>(kBurst)) << "submissions without an ack";
  EXPECT_EQ(accepted, kCapacity);
  EXPECT_EQ(full, kBurst - kCapacity);
  // The queue holds exactly the capacity: the first job still runs, 99 wait.
  std::string list;
  ASSERT_GE(c->QueryRoundTrip(5, &list), 0);
  const auto jobs = nlohmann::json::parse(list);
  EXPECT_EQ(jobs.size(), static_cast<size_t>(kCapacity));
  ASSERT_FALSE(jobs.empty());
  EXPECT_NE(jobs[0]["state"], "done") << "the first job ended during the burst: the count above is not the capacity's";
  std::printf("[load] burst of %d submits written in %.2f s, all acknowledged after %.2f s: %d accepted, %d queue_full\n", kBurst, write_s,
              ack_s, accepted, full);
}

// The soak: continuous tiny jobs (three in flight, so the queue never runs dry), a status query
// every second and an `afm status` command (a participant coming and going) every 10 s, for AFM_SOAK_SECONDS (default 60;
// tests/soak/soak.sh --minutes N) after the first 20 jobs. Each service's resident memory (VmRSS) at the end is within 5 % or 2 MiB of its
// value after the first 20 jobs. Prints the figures (and RouDi's, not judged: its shared memory
// is mapped as it is first used).
TEST_F(InstrumentLoad, SoakKeepsEveryServicesMemoryFlat) {
  const char* env = std::getenv("AFM_SOAK_SECONDS");
  const double soak_s = env && *env ? std::atof(env) : 60.0;
  ASSERT_GT(soak_s, 0) << "AFM_SOAK_SECONDS";
  Up();
  auto c = Client("load-soak", true);
  ASSERT_NE(c, nullptr);
  const char* kServices[] = {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"};
  auto sample = [&] {
    std::map<std::string, long> kib;
    for (const char* s : kServices) kib[s] = afm_load::RssKiB(ServicePid(s));
    const auto st = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
    kib["iox-roudi"] = afm_load::RssKiB(st["roudi_pid"].get<int>());
    if (st.value("supervisor_pid", 0) > 0) kib["afm supervise"] = afm_load::RssKiB(st["supervisor_pid"].get<int>());
    return kib;
  };
  const std::string job = Tiny();
  std::map<std::string, long> base;
  int submitted = 0, failed = 0, slow_status = 0, cli_failed = 0;
  double t_base = 0, next_status = Now(), next_cli = Now(), max_status = 0;
  size_t seen = 0;
  for (const double t0 = Now();;) {
    const int done = static_cast<int>(c->results().size());
    if (done >= 20 && base.empty()) {
      base = sample();
      t_base = Now();
    }
    if (!base.empty() && Now() - t_base >= soak_s) break;
    ASSERT_LT(Now() - t0, soak_s + 600) << "the soak stalled after " << done << " jobs";
    while (submitted < done + 3) ASSERT_TRUE(c->Submit("soak-" + std::to_string(submitted++), job));
    c->Poll(std::chrono::milliseconds(50));
    for (; seen < c->results().size(); ++seen) failed += c->results()[seen].state == msg::JOB_DONE ? 0 : 1;
    if (Now() >= next_status) {
      const double rt = c->QueryRoundTrip(5);
      max_status = std::max(max_status, rt < 0 ? 5.0 : rt);
      slow_status += (rt < 0 || rt >= 2) ? 1 : 0;
      next_status = Now() + 1;
    }
    if (Now() >= next_cli) {  // a client process coming and going (its own participant), as people use it
      const Cmd st = Sh(kBin + "/afm status --json");
      cli_failed += st.rc == 0 ? 0 : 1;
      next_cli = Now() + 10;
    }
  }
  const auto end = sample();
  const int jobs_after = static_cast<int>(c->results().size()) - 20;
  std::printf("[soak] %.0f s after the first 20 jobs: %d more jobs, %d not done; status max %.1f ms\n", soak_s, jobs_after, failed,
              max_status * 1e3);
  std::printf("[soak] %-15s %12s %12s %10s\n", "process", "after 20 KiB", "end KiB", "change");
  for (const auto& [name, kib] : end) {
    const long b = base.at(name);
    std::printf("[soak] %-15s %12ld %12ld %+9.2f%%%s\n", name.c_str(), b, kib, b > 0 ? 100.0 * (kib - b) / b : 0.0,
                name == "iox-roudi" ? " (not judged)" : "");
    if (name == "iox-roudi") continue;
    ASSERT_GT(b, 0) << name << " not readable";
    EXPECT_LE(kib, b + std::max(static_cast<long>(0.05 * b), 2048L)) << name << " grew from " << b << " KiB to " << kib << " KiB";
  }
  EXPECT_EQ(failed, 0);
  EXPECT_EQ(cli_failed, 0) << "afm status failed";
  EXPECT_EQ(slow_status, 0) << "status replies of 2 s or more (max " << max_status << " s)";
  EXPECT_GT(jobs_after, 0);
}

}  // namespace
