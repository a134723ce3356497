// The networked instrument's speed (networked-instrument issue, "Speed"). This program plays
// afm-plant (it owns the plant and the ShmPlantLink) against real processes: iox-roudi (from
// deploy/roudi.toml), afm-controller and afm-scan, started here and stopped at exit.
//   BM_LockstepAcrossProcesses   closed-loop samples/s, thesis-rig + I, frames over shared memory
//                                (this loop on CPU 0, afm-controller on CPU 1: LockstepPlacement)
//   BM_LockstepInProcess         the same loop with the in-process link (the reference)
//   BM_SampleRoundTrip*          one sample's round trip (Send + Receive), p50 / p99 in us
//   BM_RealtimeAcrossProcesses   60 s paced at 60 kHz: achieved rate, overruns (count and % of the
//                                samples), late steps
//   BM_RealtimeAcrossProcessesWithRtOptions  the same with the real-time options (afm/core/
//                                realtime.hpp): afm-controller started again with --rt
//                                fifo=80,cpu=0,mlock, this process's loop thread the same (one CPU
//                                for both loops, the other left to DDS, recorders, heartbeats)
//   BM_JobSubmitToAck            JobSubmit -> JobAck over DDS on loopback, p50 / p99 in ms
//   BM_*Secure                   the same with DDS Security (afm security init; a second
//                                afm-controller and afm-scan of instrument "benchsec", each with
//                                its identity): what authentication, access control and AES-GCM
//                                cost (the sample plane stays plain shared memory)
// Needs that no other RouDi runs on the machine (skips otherwise).
#include <benchmark/benchmark.h>
#include <sched.h>
#include <signal.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "afm/control/registry.hpp"
#include "afm/core/realtime.hpp"
#include "afm/loop/loop.hpp"
#include "afm/physics/profile.hpp"
#include "afm/physics/sample.hpp"
#include "afm/scan/paced_plant.hpp"
#include "afm/scan/trajectory.hpp"
#include "afm/transport/dds.hpp"
#include "afm/transport/shm.hpp"

using namespace afm;

namespace {

const std::string kBin = AFM_BIN_DIR;

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

pid_t Spawn(const std::vector<std::string>& argv, const std::string& log,
            const std::vector<std::pair<std::string, std::string>>& env = {}) {
  const pid_t p = fork();
  if (p == 0) {
    for (const auto& [k, v] : env) setenv(k.c_str(), v.c_str(), 1);
    freopen(log.c_str(), "w", stdout);
    freopen(log.c_str(), "a", stderr);
    std::vector<char*> a;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    execv(a[0], a.data());
    _exit(127);
  }
  return p;
}

// Lockstep placement (the BM_Lockstep*AcrossProcesses rows): this thread on CPU 0 and every
// thread of the controller process on CPU 1 while the benchmark runs, the previous masks back
// afterwards. Left to the scheduler, the two busy loops sometimes share a CPU for a while, and
// the same binary measured 150 k to 530 k samples/s on an idle machine; pinned, the rows measure
// the loop, and the --secure / plain ratio what security costs. No pinning on one CPU.
class LockstepPlacement {
 public:
  explicit LockstepPlacement(pid_t controller) : controller_(controller) {
    if (sched_getaffinity(0, sizeof self_, &self_) != 0 || CPU_COUNT(&self_) < 2 || !CPU_ISSET(0, &self_) || !CPU_ISSET(1, &self_)) return;
    cpu_set_t c0, c1;
    CPU_ZERO(&c0);
    CPU_SET(0, &c0);
    CPU_ZERO(&c1);
    CPU_SET(1, &c1);
    pinned_ = SetProcess(controller_, c1) && sched_setaffinity(0, sizeof c0, &c0) == 0;
  }
  ~LockstepPlacement() {
    if (!pinned_) return;
    sched_setaffinity(0, sizeof self_, &self_);
    SetProcess(controller_, self_);
  }
  bool pinned() const { return pinned_; }

 private:
  // Every thread of pid (its /proc/<pid>/task entries).
  static bool SetProcess(pid_t pid, const cpu_set_t& mask) {
    std::error_code ec;
    bool any = false;
    for (const auto& t : std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
      const pid_t tid = static_cast<pid_t>(std::atol(t.path().filename().c_str()));
      if (tid > 0 && sched_setaffinity(tid, sizeof mask, &mask) == 0) any = true;
    }
    return any;
  }
  pid_t controller_;
  cpu_set_t self_{};
  bool pinned_ = false;
};

// RouDi + afm-controller + afm-scan for the whole program; this process registers as "afm-bench".
struct Instrument {
  std::vector<pid_t> pids;
  std::string dir, error;
  std::unique_ptr<transport::DdsNode> node;
  transport::Writer<msg::ControllerArm> arm_w;
  transport::Reader<msg::ControllerArmAck> ack_r;
  Instrument() {
    if (transport::RoudiRunning()) {
      error = "another RouDi is running on this machine (afm down first)";
      return;
    }
    char tmpl[] = "/tmp/afm-bench-XXXXXX";
    dir = mkdtemp(tmpl);
    setenv("AFM_DDS_DOMAIN", std::to_string(200 + getpid() % 30).c_str(), 1);
    setenv("AFM_INSTRUMENT", "bench", 1);
    setenv("AFM_DDS_INTERFACES", "127.0.0.1", 1);
    pids.push_back(Spawn({"/usr/bin/iox-roudi", "-c", std::string(AFM_SOURCE_DIR) + "/deploy/roudi.toml"}, dir + "/roudi.log"));
    for (int i = 0; i < 500 && !transport::RoudiRunning(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    pids.push_back(Spawn({kBin + "/afm-controller"}, dir + "/controller.log"));
    pids.push_back(Spawn({kBin + "/afm-scan", "--data", dir + "/data"}, dir + "/scan.log"));
    if (auto st = transport::InitShm("afm-bench"); !st.ok()) {
      error = st.message();
      return;
    }
    auto cfg = transport::DdsConfig::FromEnv();
    auto n = transport::DdsNode::Create(*cfg, "afm-bench");
    if (!n.ok()) {
      error = n.message();
      return;
    }
    node = std::move(*n);
    arm_w = *node->MakeWriter<msg::ControllerArm>(transport::topics::kControllerArm);
    ack_r = *node->MakeReader<msg::ControllerArmAck>(transport::topics::kControllerArmAck);
    for (double t0 = Now(); Now() - t0 < 20 && (arm_w.matched() == 0 || ack_r.matched() == 0);)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (arm_w.matched() == 0) error = "afm-controller not found on DDS";
  }
  ~Instrument() {
    node.reset();
    for (size_t i = pids.size(); i-- > 1;) {  // the services, then RouDi
      kill(pids[i], SIGINT);
      int st;
      waitpid(pids[i], &st, 0);
    }
    if (pids.empty()) return;
    // RouDi sends SIGTERM to every process still registered when it stops, this one included:
    // stop it from a detached reaper once this process has exited.
    const pid_t roudi = pids[0], self = getpid();
    const std::string d = dir;
    if (fork() == 0) {
      setsid();
      while (kill(self, 0) == 0) usleep(10000);
      kill(roudi, SIGINT);
      for (int i = 0; i < 1000 && kill(roudi, 0) == 0; ++i) usleep(10000);
      std::error_code ec;
      std::filesystem::remove_all(d, ec);
      _exit(0);
    }
  }
  // afm-controller started again with these extra arguments (e.g. {"--rt", "fifo=80,cpu=1"});
  // true once it answers an arm.
  bool RestartController(const std::vector<std::string>& extra) {
    kill(pids[1], SIGINT);
    int st;
    waitpid(pids[1], &st, 0);
    std::vector<std::string> argv = {kBin + "/afm-controller"};
    argv.insert(argv.end(), extra.begin(), extra.end());
    pids[1] = Spawn(argv, dir + "/controller.log");
    for (double t0 = Now(); Now() - t0 < 20;)
      if (Arm(Json{{"name", "i"}, {"params", {{"ki", 700}}}}, 1.0 / 60000, "bench-restart-" + std::to_string(Now()))) return true;
    return false;
  }
  // Arms afm-controller with spec for period T; true on its ok.
  bool Arm(const Json& spec, double T, const std::string& run) {
    auto a = transport::NewMessage<msg::ControllerArm>(*node);
    a.run_id(run);
    a.spec_json(spec.dump());
    a.sample_period_s(T);
    a.max_samples_per_pass(1 << 20);
    arm_w.Write(a);
    msg::ControllerArmAck ack;
    for (double t0 = Now(); Now() - t0 < 5;) {
      ack_r.Wait(std::chrono::milliseconds(50));
      while (ack_r.Take(&ack))
        if (ack.run_id() == run) return ack.ok();
    }
    return false;
  }
};

Instrument& Inst() {
  static Instrument i;
  return i;
}

// The secure twin (after Inst(): its RouDi): a lab PKI, afm-controller and afm-scan of instrument
// "benchsec" on the next domain, each with its identity; this process arms as afm-plant and
// submits as admin.
struct SecureInstrument {
  std::vector<pid_t> pids;
  std::string pki, error;
  std::unique_ptr<transport::DdsNode> plant, admin;
  transport::Writer<msg::ControllerArm> arm_w;
  transport::Reader<msg::ControllerArmAck> ack_r;
  SecureInstrument() {
    Instrument& base = Inst();
    if (!base.error.empty()) {
      error = base.error;
      return;
    }
    pki = base.dir + "/pki";
    if (std::system((kBin + "/afm security init " + pki + " >/dev/null").c_str()) != 0) {
      error = "afm security init failed";
      return;
    }
    const std::string domain = std::to_string(std::atoi(std::getenv("AFM_DDS_DOMAIN")) + 1);
    auto env = [&](const std::string& id) {
      return std::vector<std::pair<std::string, std::string>>{
          {"AFM_DDS_DOMAIN", domain}, {"AFM_INSTRUMENT", "benchsec"}, {"AFM_DDS_IDENTITY", pki + "/identities/" + id}};
    };
    pids.push_back(Spawn({kBin + "/afm-controller"}, base.dir + "/controller-secure.log", env("afm-controller")));
    pids.push_back(Spawn({kBin + "/afm-scan", "--data", base.dir + "/data-secure"}, base.dir + "/scan-secure.log", env("afm-scan")));
    plant = Node(env("afm-plant"), "afm-bench-plant");
    admin = Node(env("admin"), "afm-bench-admin");
    if (!plant || !admin) return;
    arm_w = *plant->MakeWriter<msg::ControllerArm>(transport::topics::kControllerArm);
    ack_r = *plant->MakeReader<msg::ControllerArmAck>(transport::topics::kControllerArmAck);
    for (double t0 = Now(); Now() - t0 < 30 && (arm_w.matched() == 0 || ack_r.matched() == 0);)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (arm_w.matched() == 0) error = "secure afm-controller not found on DDS";
  }
  std::unique_ptr<transport::DdsNode> Node(const std::vector<std::pair<std::string, std::string>>& env, const std::string& name) {
    std::vector<std::pair<std::string, std::string>> saved;
    for (const auto& [k, v] : env) {
      const char* o = std::getenv(k.c_str());
      saved.emplace_back(k, o ? o : "");
      setenv(k.c_str(), v.c_str(), 1);
    }
    auto cfg = transport::DdsConfig::FromEnv();
    for (const auto& [k, v] : saved) v.empty() ? unsetenv(k.c_str()) : setenv(k.c_str(), v.c_str(), 1);
    if (!cfg.ok()) return error = cfg.message(), nullptr;
    auto n = transport::DdsNode::Create(*cfg, name);
    if (!n.ok()) return error = n.message(), nullptr;
    return std::move(*n);
  }
  ~SecureInstrument() {
    plant.reset();
    admin.reset();
    for (size_t i = pids.size(); i-- > 0;) {
      kill(pids[i], SIGINT);
      int st;
      waitpid(pids[i], &st, 0);
    }
  }
  bool Arm(const Json& spec, double T, const std::string& run) {
    auto a = transport::NewMessage<msg::ControllerArm>(*plant);
    a.run_id(run);
    a.spec_json(spec.dump());
    a.sample_period_s(T);
    a.max_samples_per_pass(1 << 20);
    arm_w.Write(a);
    msg::ControllerArmAck ack;
    for (double t0 = Now(); Now() - t0 < 5;) {
      ack_r.Wait(std::chrono::milliseconds(50));
      while (ack_r.Take(&ack))
        if (ack.run_id() == run) return ack.ok();
    }
    return false;
  }
};

SecureInstrument& SecureInst() {
  static SecureInstrument i;
  return i;
}

// thesis-rig imaging the 530 nm steps at 30 um/s with I (as bench/loop_bench.cpp).
struct Loop {
  std::unique_ptr<physics::Sample> sample;
  std::unique_ptr<physics::Plant> plant;
  std::unique_ptr<control::Controller> c;
  std::unique_ptr<scan::RasterTrajectory> traj;
  std::string error;
  Loop() {
    auto prof = physics::LoadProfile("thesis-rig");
    auto sp = physics::BuiltInSample("si_steps_530");
    sample = std::make_unique<physics::Sample>(*physics::Sample::Create(*sp));
    prof->modal.gap0_m = -50e-9;
    auto p = physics::CreatePlant(*prof, sample.get());
    if (!p.ok()) {
      error = p.message();
      return;
    }
    plant = std::move(*p);
    control::ControllerContext ctx;
    ctx.sample_period_s = plant->sample_period_s();
    ctx.max_samples_per_pass = 1 << 20;
    c = std::move(*control::ControllerRegistry::CreateFromSpec(Spec(), ctx));
    scan::RasterParams rp;
    rp.lines = 8192;
    rp.speed_m_s = 30e-6;
    scan::RasterCalibration cal;
    cal.setpoint_V = 0.1;
    traj = std::make_unique<scan::RasterTrajectory>(*scan::RasterTrajectory::Create(rp, cal));
    plant->Reset(1);
  }
  static Json Spec() { return Json{{"name", "i"}, {"params", {{"ki", 700}}}}; }
};

void BM_LockstepAcrossProcesses(benchmark::State& s) {
  Instrument& in = Inst();
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  Loop l;
  if (!in.Arm(Loop::Spec(), l.plant->sample_period_s(), "bench-lockstep")) return s.SkipWithError("arm failed");
  transport::PlantLinkOptions o;
  auto link = transport::ShmPlantLink::Create("bench", o);
  if (!link.ok()) return s.SkipWithError(link.message().c_str());
  const LockstepPlacement placement(in.pids[1]);
  loop::LoopState st;
  uint64_t total = 0, no_answer = 0;
  for (auto _ : s) {
    no_answer += loop::RunLoop(*l.plant, **link, *l.traj, &st, nullptr, 60000).no_answer;
    total += 60000;
  }
  s.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(total), benchmark::Counter::kIsRate);
  s.counters["no_answer"] = static_cast<double>(no_answer);
  s.counters["pinned"] = placement.pinned() ? 1 : 0;
}
BENCHMARK(BM_LockstepAcrossProcesses)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LockstepAcrossProcessesSecure(benchmark::State& s) {
  SecureInstrument& in = SecureInst();
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  Loop l;
  if (!in.Arm(Loop::Spec(), l.plant->sample_period_s(), "bench-lockstep-secure")) return s.SkipWithError("arm failed");
  auto link = transport::ShmPlantLink::Create("benchsec", transport::PlantLinkOptions{});
  if (!link.ok()) return s.SkipWithError(link.message().c_str());
  const LockstepPlacement placement(in.pids[0]);  // the secure afm-controller
  loop::LoopState st;
  uint64_t total = 0, no_answer = 0;
  for (auto _ : s) {
    no_answer += loop::RunLoop(*l.plant, **link, *l.traj, &st, nullptr, 60000).no_answer;
    total += 60000;
  }
  s.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(total), benchmark::Counter::kIsRate);
  s.counters["no_answer"] = static_cast<double>(no_answer);
  s.counters["pinned"] = placement.pinned() ? 1 : 0;
}
BENCHMARK(BM_LockstepAcrossProcessesSecure)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LockstepInProcess(benchmark::State& s) {
  Loop l;
  loop::InProcessLink link(l.c.get());
  loop::LoopState st;
  uint64_t total = 0;
  for (auto _ : s) {
    loop::RunLoop(*l.plant, link, *l.traj, &st, nullptr, 60000);
    total += 60000;
  }
  s.counters["samples_per_s"] = benchmark::Counter(static_cast<double>(total), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_LockstepInProcess)->Unit(benchmark::kMillisecond)->UseRealTime();

void Percentiles(benchmark::State& s, std::vector<double>& v, double scale, const char* unit) {
  if (v.empty()) return;
  std::sort(v.begin(), v.end());
  s.counters[std::string("p50_") + unit] = v[v.size() / 2] * scale;
  s.counters[std::string("p99_") + unit] = v[std::min(v.size() - 1, v.size() * 99 / 100)] * scale;
  s.counters[std::string("max_") + unit] = v.back() * scale;
}

template <class Link>
void RoundTrip(benchmark::State& s, Link& link) {
  frames::SensorFrame f{};
  frames::ActuatorFrame a{};
  f.setpoint_V = 0.1;
  f.psd_V = 0.1;
  std::vector<double> rt;
  rt.reserve(1 << 22);
  uint64_t seq = 0;
  for (auto _ : s) {
    f.seq = seq++;
    const double t0 = Now();
    link.Send(f);
    const bool ok = link.Receive(&a);
    if (rt.size() < rt.capacity()) rt.push_back(Now() - t0);
    if (!ok) return s.SkipWithError("no answer");
  }
  Percentiles(s, rt, 1e6, "us");
}

void BM_SampleRoundTripAcrossProcesses(benchmark::State& s) {
  Instrument& in = Inst();
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  if (!in.Arm(Loop::Spec(), 1.0 / 60000, "bench-rt")) return s.SkipWithError("arm failed");
  auto link = transport::ShmPlantLink::Create("bench", transport::PlantLinkOptions{});
  if (!link.ok()) return s.SkipWithError(link.message().c_str());
  RoundTrip(s, **link);
}
BENCHMARK(BM_SampleRoundTripAcrossProcesses)->UseRealTime();

void BM_SampleRoundTripInProcess(benchmark::State& s) {
  Loop l;
  loop::InProcessLink link(l.c.get());
  RoundTrip(s, link);
}
BENCHMARK(BM_SampleRoundTripInProcess)->UseRealTime();

// Durations in 0.25 us bins up to 100 us (the last bin: longer), for percentiles and the
// histogram of docs/services.md "Real-time options".
struct Histogram {
  std::vector<uint64_t> bins = std::vector<uint64_t>(401, 0);
  uint64_t n = 0;
  double max_us = 0;
  void Add(double us) {
    bins[std::min<size_t>(400, static_cast<size_t>(std::max(0.0, us) * 4))]++;
    ++n;
    max_us = std::max(max_us, us);
  }
  double Percentile(double q) const {
    uint64_t want = static_cast<uint64_t>(q * static_cast<double>(n)), acc = 0;
    for (size_t i = 0; i < bins.size(); ++i)
      if ((acc += bins[i]) > want) return (static_cast<double>(i) + 1) * 0.25;
    return max_us;
  }
  uint64_t Above(double us) const {
    uint64_t c = 0;
    for (size_t i = static_cast<size_t>(us * 4); i < bins.size(); ++i) c += bins[i];
    return c;
  }
};

// The wrapped plant's physics step, timed (the plant's share of a sample period).
class TimedPlant final : public physics::Plant {
 public:
  explicit TimedPlant(physics::Plant* p) : p_(p) {}
  double sample_period_s() const override { return p_->sample_period_s(); }
  void Reset(uint64_t seed) override { p_->Reset(seed); }
  void Step(const physics::PlantInput& in, physics::PlantOutput* out) noexcept override {
    const double t0 = Now();
    p_->Step(in, out);
    step.Add((Now() - t0) * 1e6);
  }
  double k_zp_m_per_V() const override { return p_->k_zp_m_per_V(); }
  double psd_V_per_m() const override { return p_->psd_V_per_m(); }
  physics::PlantCalibration calibration() const override { return p_->calibration(); }
  Status Preset(double vz0_V, bool in_contact) override { return p_->Preset(vz0_V, in_contact); }
  Histogram step;

 private:
  physics::Plant* p_;
};

// The link, timed: Send to Receive's return for each answered sample (the controller's process,
// its wake-up and the shared-memory hops); unanswered ones are the overruns.
class TimedLink final : public loop::SampleLink {
 public:
  explicit TimedLink(loop::SampleLink* l) : l_(l) {}
  bool Send(const frames::SensorFrame& f) noexcept override {
    t0_ = Now();
    return l_->Send(f);
  }
  bool Receive(frames::ActuatorFrame* a) noexcept override {
    const bool ok = l_->Receive(a);
    if (ok) round_trip.Add((Now() - t0_) * 1e6);
    return ok;
  }
  Histogram round_trip;

 private:
  loop::SampleLink* l_;
  double t0_ = 0;
};

// Involuntary context switches of thread tid of process pid (preemptions), from /proc.
uint64_t Preemptions(pid_t pid, pid_t tid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/task/" + std::to_string(tid) + "/status");
  for (std::string line; std::getline(f, line);)
    if (line.rfind("nonvoluntary_ctxt_switches:", 0) == 0) return std::stoull(line.substr(27));
  return 0;
}

// 60 s paced at 60 kHz against afm-controller; rt: with the real-time options on both sides.
// Besides the overruns: where the time goes - the plant's step, the round trip of an answered
// sample, steps that ended late (the pacing thread woke or ran late), and the preemptions of
// this loop thread and of afm-controller's (its main thread runs the loop).
void RealtimeRun(benchmark::State& s, bool rt) {
  Instrument& in = Inst();
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  std::vector<std::string> warnings;
  if (rt) {
    if (!in.RestartController({"--rt", "fifo=80,cpu=0,mlock"})) return s.SkipWithError("afm-controller --rt did not come back");
    RealtimeOptions mine;
    mine.fifo_priority = 80, mine.cpu = 0, mine.lock_memory = true;
    warnings = ApplyRealtime(mine);
  }
  Loop l;
  if (!in.Arm(Loop::Spec(), l.plant->sample_period_s(), "bench-realtime")) return s.SkipWithError("arm failed");
  transport::PlantLinkOptions o;
  o.mode = transport::ClockMode::kRealtime;
  o.silence_samples = 1u << 30;  // measure, do not give up
  auto link = transport::ShmPlantLink::Create("bench", o);
  if (!link.ok()) return s.SkipWithError(link.message().c_str());
  TimedPlant timed(l.plant.get());
  scan::PacedPlant paced(&timed);
  TimedLink tlink(link->get());
  loop::LoopState st;
  const uint64_t n = 3600000;  // 60 s at 60 kHz
  double wall = 0;
  const pid_t self = getpid(), me = static_cast<pid_t>(syscall(SYS_gettid)), ctl = in.pids[1];
  uint64_t pre_me = 0, pre_ctl = 0;
  for (auto _ : s) {
    paced.Reset(1);
    (*link)->Rearm(o);
    pre_me = Preemptions(self, me), pre_ctl = Preemptions(ctl, ctl);
    const double t0 = Now();
    loop::RunLoop(paced, tlink, *l.traj, &st, nullptr, n);
    wall = Now() - t0;
    pre_me = Preemptions(self, me) - pre_me, pre_ctl = Preemptions(ctl, ctl) - pre_ctl;
  }
  const Histogram& rtt = tlink.round_trip;
  s.counters["round_trip_p50_us"] = rtt.Percentile(0.5);
  s.counters["round_trip_p99_us"] = rtt.Percentile(0.99);
  s.counters["round_trip_p9999_us"] = rtt.Percentile(0.9999);
  s.counters["round_trip_max_us"] = rtt.max_us;
  s.counters["step_p50_us"] = timed.step.Percentile(0.5);
  s.counters["step_p9999_us"] = timed.step.Percentile(0.9999);
  s.counters["step_over_4us"] = static_cast<double>(timed.step.Above(4));
  s.counters["preempted_loop"] = static_cast<double>(pre_me);
  s.counters["preempted_controller"] = static_cast<double>(pre_ctl);
  std::fprintf(stderr, "%s: round trip of answered samples (us): ", rt ? "with real-time options" : "without");
  for (double edge : {2.0, 4.0, 8.0, 13.0}) std::fprintf(stderr, "> %g: %llu  ", edge, static_cast<unsigned long long>(rtt.Above(edge)));
  std::fprintf(stderr, "(of %llu); plant step > 4 us: %llu, > 8 us: %llu\n", static_cast<unsigned long long>(rtt.n),
               static_cast<unsigned long long>(timed.step.Above(4)), static_cast<unsigned long long>(timed.step.Above(8)));
  s.counters["achieved_hz"] = n / wall;
  s.counters["overruns"] = static_cast<double>((*link)->overruns());
  s.counters["overruns_pct"] = 100.0 * static_cast<double>((*link)->overruns()) / static_cast<double>(n);
  s.counters["late_steps"] = static_cast<double>(paced.late_samples());
  s.counters["samples"] = static_cast<double>(n);
  if (rt) {
    ReleaseRealtime();
    s.counters["refused_options"] = static_cast<double>(warnings.size());
    for (const auto& w : warnings) std::fprintf(stderr, "BM_RealtimeAcrossProcessesWithRtOptions: %s\n", w.c_str());
    in.RestartController({});
  }
}
void BM_RealtimeAcrossProcesses(benchmark::State& s) { RealtimeRun(s, false); }
void BM_RealtimeAcrossProcessesWithRtOptions(benchmark::State& s) { RealtimeRun(s, true); }
BENCHMARK(BM_RealtimeAcrossProcesses)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();
BENCHMARK(BM_RealtimeAcrossProcessesWithRtOptions)->Unit(benchmark::kSecond)->Iterations(1)->UseRealTime();

// p50 / p99 of JobSubmit -> JobAck through node n (afm-scan of its instrument); one unmeasured
// submit first (on a secure instrument it makes afm-scan's reply writers to this identity).
void SubmitToAck(benchmark::State& s, transport::DdsNode& n) {
  auto w = n.MakeWriter<msg::JobSubmit>(transport::topics::kJobSubmit);
  auto r = n.MakeReader<msg::JobAck>(transport::topics::kJobAck);
  if (!w.ok() || !r.ok()) return s.SkipWithError("no endpoints");
  for (double t0 = Now(); Now() - t0 < 30 && w->matched() == 0;) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  if (w->matched() == 0) return s.SkipWithError("afm-scan not found");
  std::ifstream jf(std::string(AFM_SOURCE_DIR) + "/examples/jobs/calibration-steps.json");
  const std::string job((std::istreambuf_iterator<char>(jf)), std::istreambuf_iterator<char>());
  static uint64_t k = 0;
  msg::JobAck ack;
  auto submit = [&]() {
    auto m = transport::NewMessage<msg::JobSubmit>(n);
    m.job_id("bench-" + std::to_string(getpid()) + "-" + std::to_string(k++));
    m.client_id("bench");
    m.job_json(job);
    const double t0 = Now();
    w->Write(m);
    while (Now() - t0 < 10) {
      r->Wait(std::chrono::milliseconds(5));
      while (r->Take(&ack))
        if (ack.job_id() == m.job_id()) return Now() - t0;
    }
    return -1.0;
  };
  if (submit() < 0) return s.SkipWithError("no ack within 10 s");
  std::vector<double> lat;
  for (auto _ : s) {
    const double dt = submit();
    if (dt < 0) return s.SkipWithError("no ack within 10 s");
    lat.push_back(dt);
  }
  Percentiles(s, lat, 1e3, "ms");
}

void BM_JobSubmitToAck(benchmark::State& s) {
  Instrument& in = Inst();
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  SubmitToAck(s, *in.node);
}
BENCHMARK(BM_JobSubmitToAck)->Iterations(200)->UseRealTime();

void BM_JobSubmitToAckSecure(benchmark::State& s) {
  SecureInstrument& in = SecureInst();
  if (!in.error.empty()) return s.SkipWithError(in.error.c_str());
  SubmitToAck(s, *in.admin);
}
BENCHMARK(BM_JobSubmitToAckSecure)->Iterations(200)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
