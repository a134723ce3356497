// Issue 11, "Load", against the real processes (`afm up`: RouDi and the four services, one DDS
// domain per test): several clients submitting at once, a burst past the queue's capacity, and a
// soak of continuous small jobs watching every service's resident memory. The clients are
// afm_load::LoadClient participants (tests/system/load_clients.hpp), each its own DDS participant.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <limits>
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
namespace tr = afm::transport;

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
// tests/soak/soak.sh --minutes N) after the first 20 jobs. Each service's resident memory (VmRSS, the smallest of 20 readings over 2 s) at
// the end is within 5 % or 2 MiB of its value after the first 20 jobs. Prints the figures (and RouDi's, not judged: its shared memory is
// mapped as it is first used).
TEST_F(InstrumentLoad, SoakKeepsEveryServicesMemoryFlat) {
  const char* env = std::getenv("AFM_SOAK_SECONDS");
  const double soak_s = env && *env ? std::atof(env) : 60.0;
  ASSERT_GT(soak_s, 0) << "AFM_SOAK_SECONDS";
  Up();
  auto c = Client("load-soak", true);
  ASSERT_NE(c, nullptr);
  const char* kServices[] = {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"};
  const std::string job = Tiny();
  std::map<std::string, long> base;
  int submitted = 0, failed = 0, slow_status = 0, cli_failed = 0;
  // Each process's smallest VmRSS of 20 readings 100 ms apart while jobs keep running: a job in
  // flight holds its image and PNG rasters for a moment (about 3 MiB in afm-scan), which one
  // reading may or may not catch; memory that stays shows in the smallest too.
  auto sample = [&] {
    std::map<std::string, int> pid;
    for (const char* s : kServices) pid[s] = ServicePid(s);
    const auto st = nlohmann::json::parse(Slurp(dir_ + "/state/instrument.json"));
    pid["iox-roudi"] = st["roudi_pid"].get<int>();
    if (st.value("supervisor_pid", 0) > 0) pid["afm supervise"] = st["supervisor_pid"].get<int>();
    std::map<std::string, long> kib;
    for (int i = 0; i < 20; ++i) {
      for (const auto& [name, p] : pid) {
        const long k = afm_load::RssKiB(p);
        kib[name] = i == 0 ? k : std::min(kib[name], k);
      }
      c->Poll(std::chrono::milliseconds(100));
      while (submitted < static_cast<int>(c->results().size()) + 3) c->Submit("soak-" + std::to_string(submitted++), job);
    }
    return kib;
  };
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

// Hostile values in every field of every command a client can send (issue 11: "any field a
// client sends may be absurd, and the answer is a clear refusal, never a crash"): JobSubmit,
// JobCancel, JobQuery (afm-scan), PlantRun, PlantCancel (afm-plant), ControllerArm,
// ControllerSelect (afm-controller), TuneRequest (afm-tuner) and Heartbeat (everyone reads it),
// each string field in turn empty, 1 MiB long, not UTF-8, a `..` path, with a NUL, as JSON nested
// 5000 deep, as an overflowing number and as control characters; enums out of their range; the
// arm's sample period NaN, infinite, negative, zero and huge. Every JobSubmit is answered: refused
// with a reason naming the field (job_id, client_id or job), or accepted when the value is a valid
// job id sent with a good job. Afterwards no service has restarted, the queue is empty, and a good
// job runs to its end.
// Bytes outside printable ASCII as \xNN (a reason quoting a hostile value, printed).
static std::string Printable(const std::string& s) {
  std::string o;
  for (unsigned char c : s) {
    char b[8];
    std::snprintf(b, sizeof(b), c >= 0x20 && c < 0x7f ? "%c" : "\\x%02x", c);
    o += b;
  }
  return o;
}

TEST_F(InstrumentLoad, HostileValuesInEveryFieldOfEveryCommandCrashNothing) {
  Up();
  const char* kServices[] = {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"};
  std::map<std::string, int> pid;
  for (const char* s : kServices) pid[s] = ServicePid(s);
  auto cfg = tr::DdsConfig::FromEnv();
  ASSERT_TRUE(cfg.ok()) << cfg.message();
  auto node = tr::DdsNode::Create(*cfg, "hostile");
  ASSERT_TRUE(node.ok()) << node.message();
  tr::DdsNode& n = **node;
  auto submit = n.MakeWriter(tr::topics::kJobSubmit);
  auto cancel = n.MakeWriter(tr::topics::kJobCancel);
  auto query = n.MakeWriter(tr::topics::kJobQuery);
  auto run = n.MakeWriter(tr::topics::kPlantRun);
  auto pcancel = n.MakeWriter(tr::topics::kPlantCancel);
  auto arm = n.MakeWriter(tr::topics::kControllerArm);
  auto select = n.MakeWriter(tr::topics::kControllerSelect);
  auto tune = n.MakeWriter(tr::topics::kTuneRequest);
  auto beat = n.MakeWriter(tr::topics::kHeartbeat);
  ASSERT_TRUE(submit.ok() && cancel.ok() && query.ok() && run.ok() && pcancel.ok() && arm.ok() && select.ok() && tune.ok() && beat.ok());
  auto acks = n.MakeReader(tr::topics::kJobAck);  // the answers to the hostile submissions
  ASSERT_TRUE(acks.ok()) << acks.message();
  bool matched = false;
  for (const double t0 = Now(); !matched && Now() - t0 < 30; std::this_thread::sleep_for(std::chrono::milliseconds(20)))
    matched = submit->matched() > 0 && cancel->matched() > 0 && query->matched() > 0 && run->matched() > 0 && pcancel->matched() > 0 &&
              arm->matched() > 0 && select->matched() > 0 && tune->matched() > 0 && beat->matched() > 0;
  ASSERT_TRUE(matched) << "the services' readers were not matched";
  const std::vector<std::string> hostile = {"",
                                            std::string(1 << 20, 'x'),
                                            "\xff\xfe\xc3\x28 not UTF-8",
                                            "../../../../etc/passwd",
                                            std::string("a\0b", 3),
                                            std::string(5000, '[') + std::string(5000, ']'),
                                            "1e999999",
                                            "\n\r\t\x01\x1b[2J"};
  const std::string good_job = Tiny();
  int sent = 0;
  auto pace = [&] {  // keep the histories whole: the test is about values, not load
    ++sent;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  };
  for (size_t i = 0; i < hostile.size(); ++i) {
    const std::string& v = hostile[i];
    const std::string id = "hostile-" + std::to_string(i);
    {  // JobSubmit: the id with a good document (the id alone must refuse it), the rest with "{}"
      auto m = tr::NewMessage<msg::JobSubmit>(n);
      m.job_id(v), m.client_id(id), m.job_json(good_job);
      ASSERT_TRUE(submit->Write(m));
      pace();
      m.job_id(id), m.client_id(v), m.job_json("{}");
      ASSERT_TRUE(submit->Write(m));
      pace();
      m.client_id(id), m.job_json(v);
      ASSERT_TRUE(submit->Write(m));
      pace();
      m.instrument(v), m.job_json(good_job);  // another instrument's: ignored
      ASSERT_TRUE(submit->Write(m));
      pace();
    }
    {
      auto m = tr::NewMessage<msg::JobCancel>(n);
      m.job_id(v), m.client_id(id);
      ASSERT_TRUE(cancel->Write(m));
      pace();
      m.job_id(id), m.client_id(v);
      ASSERT_TRUE(cancel->Write(m));
      pace();
    }
    {
      auto m = tr::NewMessage<msg::JobQuery>(n);
      m.request_id(v), m.job_id(id), m.what(msg::QUERY_STATUS);
      ASSERT_TRUE(query->Write(m));
      pace();
      m.request_id(id), m.job_id(v), m.what(msg::QUERY_RESULT);
      ASSERT_TRUE(query->Write(m));
      pace();
    }
    {
      auto m = tr::NewMessage<msg::PlantRun>(n);
      m.job_id(v), m.kind(msg::PLANT_RUN_JOB), m.job_json("{}"), m.mode(msg::RUN_CLOCK_DEFAULT);
      ASSERT_TRUE(run->Write(m));
      pace();
      m.job_id(id), m.job_json(v), m.kind(msg::PLANT_RUN_EXPERIMENT);
      ASSERT_TRUE(run->Write(m));
      pace();
      auto c = tr::NewMessage<msg::PlantCancel>(n);
      c.job_id(v);
      ASSERT_TRUE(pcancel->Write(c));
      pace();
    }
    {
      auto m = tr::NewMessage<msg::ControllerArm>(n);
      m.run_id(v), m.spec_json("{\"name\": \"i\"}"), m.sample_period_s(1.0 / 60000);
      ASSERT_TRUE(arm->Write(m));
      pace();
      m.run_id(id), m.spec_json(v);
      ASSERT_TRUE(arm->Write(m));
      pace();
      auto s = tr::NewMessage<msg::ControllerSelect>(n);
      s.request_id(v), s.spec_json("{\"name\": \"i\"}");
      ASSERT_TRUE(select->Write(s));
      pace();
      s.request_id(id), s.spec_json(v);
      ASSERT_TRUE(select->Write(s));
      pace();
    }
    {
      auto m = tr::NewMessage<msg::TuneRequest>(n);
      m.request_id(v), m.kind(msg::TUNE_DOCTOR), m.request_json("{}");
      ASSERT_TRUE(tune->Write(m));
      pace();
      m.request_id(id), m.kind(msg::TUNE_FRF), m.request_json(v);
      ASSERT_TRUE(tune->Write(m));
      pace();
    }
    {  // a heartbeat of a service that is not one of ours, with absurd fields
      auto m = tr::NewMessage<msg::Heartbeat>(n);
      m.service(v), m.detail(v), m.pid(-1), m.uptime_s(-1e300), m.progress(~0ull);
      ASSERT_TRUE(beat->Write(m));
      pace();
    }
  }
  for (const uint32_t e : {3u, 200u, 0xFFFFFFFFu}) {  // enums out of range
    auto q = tr::NewMessage<msg::JobQuery>(n);
    q.request_id("hostile-enum"), q.what(static_cast<msg::JobQueryWhat>(e));
    ASSERT_TRUE(query->Write(q));
    pace();
    auto r = tr::NewMessage<msg::PlantRun>(n);
    r.job_id("hostile-enum"), r.kind(static_cast<msg::PlantRunKind>(e)), r.mode(static_cast<msg::RunClock>(e)), r.job_json(good_job);
    ASSERT_TRUE(run->Write(r));
    pace();
    auto t = tr::NewMessage<msg::TuneRequest>(n);
    t.request_id("hostile-enum"), t.kind(static_cast<msg::TuneKind>(e)), t.request_json("{}");
    ASSERT_TRUE(tune->Write(t));
    pace();
  }
  for (const int32_t line : {-1, 1 << 30, std::numeric_limits<int32_t>::min()}) {  // a raster start outside the job's lines
    auto r = tr::NewMessage<msg::PlantRun>(n);
    r.job_id("hostile-line"), r.kind(msg::PLANT_RUN_JOB), r.mode(msg::RUN_CLOCK_DEFAULT), r.job_json(good_job), r.start_line(line);
    ASSERT_TRUE(run->Write(r));
    pace();
  }
  for (const double T : {std::nan(""), std::numeric_limits<double>::infinity(), -1.0, 0.0, 1e300}) {  // the arm's sample period
    auto m = tr::NewMessage<msg::ControllerArm>(n);
    m.run_id("hostile-period"), m.spec_json("{\"name\": \"i\"}"), m.sample_period_s(T);
    ASSERT_TRUE(arm->Write(m));
    pace();
  }
  // A good job with hostile PNG figure options (issue 15: options.image_png travels to afm-scan):
  // each is refused naming job.options.image_png.
  const std::vector<nlohmann::json> png = {{{"min_long_side_px", 1e9}},
                                           {{"min_long_side_px", -5}},
                                           {{"min_long_side_px", 2049}},
                                           {{"colormap", ""}},
                                           {{"colormap", std::string(1 << 16, 'v')}},
                                           {{"unknown", 1}},
                                           nlohmann::json::array(),
                                           "huge"};
  for (size_t k = 0; k < png.size(); ++k) {
    auto doc = nlohmann::json::parse(good_job);
    doc["options"]["image_png"] = png[k];
    auto m = tr::NewMessage<msg::JobSubmit>(n);
    m.job_id("hostile-png-" + std::to_string(k)), m.client_id("hostile-png"), m.job_json(doc.dump());
    ASSERT_TRUE(submit->Write(m));
    pace();
  }
  std::printf("[hostile] %d messages sent\n", sent);
  std::this_thread::sleep_for(std::chrono::seconds(3));
  // Every JobSubmit of this instrument was answered, refused, with a reason that names the field
  // (the one of another instrument was not answered).
  std::map<std::pair<std::string, std::string>, msg::JobAck> answers;
  for (msg::JobAck a; acks->Take(&a);) answers[{a.job_id(), a.client_id()}] = a;
  for (size_t i = 0; i < hostile.size(); ++i) {
    const std::string v = hostile[i].c_str();  // a DDS string ends at its first NUL
    const std::string id = "hostile-" + std::to_string(i);
    const struct {
      std::string job_id, client_id;
      std::vector<std::string> names;  // the reason names one of these
      bool accepted;                   // a valid job id with the good job ("a\0b" is "a" on the wire, "1e999999")
    } cases[] = {{v, id, {"job_id"}, afm::jobs::IsSafeJobId(v)}, {id, v, {"client_id", "job.schema"}, false}, {id, id, {"job"}, false}};
    for (const auto& c : cases) {
      const auto it = answers.find({c.job_id, c.client_id});
      ASSERT_NE(it, answers.end()) << "no JobAck for hostile value " << i;
      EXPECT_EQ(it->second.accepted(), c.accepted) << "hostile value " << i << ": " << it->second.reason();
      if (c.accepted) continue;
      const std::string& why = it->second.reason();
      bool named = false;
      for (const auto& f : c.names) named = named || Has(why, f.c_str());
      EXPECT_TRUE(named) << "hostile value " << i << ": the refusal \"" << why.substr(0, 200) << "\" names none of the fields";
      std::printf("[hostile] value %zu as %s: %s\n", i, c.names[0].c_str(), Printable(why.substr(0, 110)).c_str());
    }
  }
  for (size_t k = 0; k < png.size(); ++k) {
    const auto it = answers.find({"hostile-png-" + std::to_string(k), "hostile-png"});
    ASSERT_NE(it, answers.end()) << "no JobAck for image_png value " << png[k].dump().substr(0, 80);
    EXPECT_FALSE(it->second.accepted()) << png[k].dump().substr(0, 80);
    EXPECT_TRUE(Has(it->second.reason(), "job.options.image_png")) << png[k].dump().substr(0, 80) << ": " << it->second.reason();
    std::printf("[hostile] image_png %s: %s\n", png[k].dump().substr(0, 40).c_str(), Printable(it->second.reason().substr(0, 110)).c_str());
  }
  for (const char* s : kServices) {
    EXPECT_EQ(ServicePid(s), pid[s]) << s << " was restarted";
    EXPECT_EQ(kill(pid[s], 0), 0) << s << " is gone";
    EXPECT_TRUE(Has(SupervisionLine(s), "restarts 0")) << SupervisionLine(s);
  }
  EXPECT_TRUE(fs::is_empty(dir_ + "/data/queue")) << "a hostile submission was accepted";
  auto c = Client("after-hostile", true);
  ASSERT_NE(c, nullptr);
  ASSERT_TRUE(c->Submit("after-hostile", good_job));
  for (const double t0 = Now(); c->results().empty() && Now() - t0 < 120;) c->Poll(std::chrono::milliseconds(50));
  ASSERT_EQ(c->results().size(), 1u);
  EXPECT_EQ(c->results()[0].state, msg::JOB_DONE) << c->results()[0].reason;
}
