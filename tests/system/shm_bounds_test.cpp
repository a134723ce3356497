// The bounds of afm-plant's shared-memory links (issue 11), on real iceoryx: the test starts its
// own RouDi (deploy/roudi.toml) and plays both ends in one process.
// - Records: RecordBlocks never block the sample loop. A recorder that stops taking them stops
//   the run within kRecordLagSamples + kRecordBlockSamples (5 888) samples of the last sample it
//   took: in real time at once, in lockstep after the record timeout; a recorder that is only slow
//   loses nothing.
// - Controller (real time): silence_samples misses in a row lose it, and so does a controller
//   that answers fewer than 80 % of the samples; one that answers 90 % is kept.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <functional>
#include <string>
#include <thread>

#include "afm/transport/shm.hpp"

namespace {

namespace tr = afm::transport;
namespace fr = afm::frames;

constexpr const char* kInstrument = "shmbounds";

// RouDi for the whole program, and this process's shared-memory runtime. RouDi must outlive
// the runtime (which unregisters at exit, after every TearDown): a reaper process stops it
// (SIGINT) once this process has ended. ctest runs each test in a process of its own, so SetUp
// first waits for the previous test's RouDi to be gone.
class RoudiEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    for (int i = 0; i < 300 && tr::RoudiRunning(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    ASSERT_FALSE(tr::RoudiRunning()) << "a RouDi is already running on this machine; stop it (afm down) first";
    int out[2];
    ASSERT_EQ(pipe(out), 0);
    const pid_t roudi = fork();
    if (roudi == 0) {
      dup2(out[1], 1);
      dup2(out[1], 2);
      close(out[0]);
      execlp("iox-roudi", "iox-roudi", "-c", AFM_SOURCE_DIR "/deploy/roudi.toml", static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out[1]);
    int alive[2];  // the reaper reads EOF when this process ends
    ASSERT_EQ(pipe(alive), 0);
    if (fork() == 0) {
      close(alive[1]);
      char c;
      while (read(alive[0], &c, 1) > 0) {}
      kill(roudi, SIGINT);
      for (int i = 0; i < 200 && kill(roudi, 0) == 0; ++i) usleep(50000);
      if (kill(roudi, 0) == 0) kill(roudi, SIGKILL);
      _exit(0);
    }
    close(alive[0]);  // alive[1] stays open until exit
    std::string seen;
    char buf[512];
    for (ssize_t n; seen.find("RouDi is ready for clients") == std::string::npos && (n = read(out[0], buf, sizeof(buf))) > 0;)
      seen.append(buf, static_cast<size_t>(n));
    ASSERT_NE(seen.find("RouDi is ready for clients"), std::string::npos) << seen;
    std::thread([fd = out[0]] {  // RouDi keeps writing: drain the pipe until it ends
      char b[512];
      while (read(fd, b, sizeof(b)) > 0) {}
      close(fd);
    })
        .detach();
    ASSERT_TRUE(tr::InitShm("shm-bounds-test").ok());
  }
};
::testing::Environment* const g_roudi = ::testing::AddGlobalTestEnvironment(new RoudiEnvironment);

class RecordStall : public ::testing::Test {
 protected:
  void SetUp() override {
    auto p = tr::ShmRecordPublisher::Create(kInstrument);
    ASSERT_TRUE(p.ok()) << p.message();
    pub_ = std::move(*p);
    auto s = tr::ShmRecordSubscriber::Create(kInstrument);
    ASSERT_TRUE(s.ok()) << s.message();
    sub_ = std::move(*s);
    for (int i = 0; i < 400 && !pub_->recorder_present(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE(pub_->recorder_present());
  }
  // One raster sample into the publisher's sink.
  void Sample(afm::loop::SampleSink* sink, uint64_t k) {
    fr::SensorFrame f{};
    f.seq = k;
    fr::ActuatorFrame a{};
    a.seq = k;
    afm::physics::PlantOutput o{};
    sink->OnSample(f, a, o);
  }
  // The recorder takes every block there is now; returns the samples it took.
  uint64_t Drain() {
    uint64_t n = 0;
    while (sub_->Take(&block_, 0)) {
      EXPECT_EQ(block_.block_seq, next_block_) << "a block lost";
      next_block_ = block_.block_seq + 1;
      n += block_.count;
    }
    return n;
  }
  afm::loop::SampleSink* Begin(const std::string& run, tr::ClockMode mode, double timeout_s) {
    pub_->SetRun(run, mode, timeout_s, &stop_);
    afm::loop::RasterStart rs{};
    rs.sample_period_s = 1.0 / 60000.0;
    next_block_ = 0;
    return pub_->BeginRaster(rs);
  }
  static constexpr uint64_t kBound = fr::kRecordLagSamples + fr::kRecordBlockSamples;
  std::unique_ptr<tr::ShmRecordPublisher> pub_;
  std::unique_ptr<tr::ShmRecordSubscriber> sub_;
  std::atomic<bool> stop_{false};
  fr::RecordBlock block_{};
  uint64_t next_block_ = 0;
};

// Real time: the recorder takes 40 000 samples, then nothing; the run is stopped within the bound
// of the last sample it took, not before kRecordLagSamples waited for it.
TEST_F(RecordStall, RealTimeStopsWithinTheBoundOfTheLastSampleTaken) {
  auto* sink = Begin("rt-1", tr::ClockMode::kRealtime, 10.0);
  uint64_t produced = 0, taken = 0;
  for (; produced < 200000 && !stop_.load(); ++produced) {
    Sample(sink, produced);
    if (produced < 40000 && produced % 32 == 0) taken += Drain();
  }
  ASSERT_TRUE(stop_.load()) << "never stopped";
  EXPECT_TRUE(pub_->stalled());
  EXPECT_GE(taken, 39000u);
  EXPECT_GT(produced - taken, fr::kRecordLagSamples);
  EXPECT_LE(produced - taken, kBound);
  EXPECT_LE(pub_->stalled_samples(), kBound);
  EXPECT_NE(pub_->stall_reason().find("record consumer stalled"), std::string::npos) << pub_->stall_reason();
  std::printf("[record] real time: stopped %llu samples after the last one taken (bound %llu): %s\n",
              static_cast<unsigned long long>(produced - taken), static_cast<unsigned long long>(kBound), pub_->stall_reason().c_str());
}

// Lockstep: the same recorder; the publisher waits for credit for the record timeout (0.3 s
// here), then stops within the same bound.
TEST_F(RecordStall, LockstepWaitsForCreditThenStopsWithinTheBound) {
  auto* sink = Begin("ls-1", tr::ClockMode::kLockstep, 0.3);
  uint64_t produced = 0, taken = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (; produced < 200000 && !stop_.load(); ++produced) {
    Sample(sink, produced);
    if (produced < 40000 && produced % 32 == 0) taken += Drain();
  }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_TRUE(stop_.load()) << "never stopped";
  EXPECT_TRUE(pub_->stalled());
  EXPECT_GE(wall, 0.3);
  EXPECT_GT(produced - taken, fr::kRecordLagSamples);
  EXPECT_LE(produced - taken, kBound);
  EXPECT_NE(pub_->stall_reason().find("after waiting 300 ms"), std::string::npos) << pub_->stall_reason();
}

// Lockstep with a recorder that is slow but alive (it pauses 30 ms every 40 blocks, in its own
// thread): the publisher waits for it, nothing is lost, the run is not stopped.
TEST_F(RecordStall, LockstepSlowRecorderLosesNothing) {
  auto* sink = Begin("ls-2", tr::ClockMode::kLockstep, 5.0);
  constexpr uint64_t kSamples = 120000;
  std::atomic<bool> done{false};
  uint64_t taken = 0;
  std::thread recorder([&] {
    int blocks = 0;
    while (!done.load() || taken < kSamples) {
      if (!sub_->Take(&block_, 20)) {
        if (done.load()) break;
        continue;
      }
      EXPECT_EQ(block_.block_seq, next_block_) << "a block lost";
      next_block_ = block_.block_seq + 1;
      taken += block_.count;
      if (++blocks % 40 == 0) std::this_thread::sleep_for(std::chrono::milliseconds(30));
    }
  });
  for (uint64_t k = 0; k < kSamples && !stop_.load(); ++k) Sample(sink, k);
  pub_->EndRaster(true);
  done.store(true);
  recorder.join();
  EXPECT_FALSE(stop_.load()) << pub_->stall_reason();
  EXPECT_FALSE(pub_->stalled());
  EXPECT_EQ(taken, kSamples);
}

// No recorder subscribed: nothing to wait for, nothing bounded.
TEST_F(RecordStall, NoRecorderNothingIsBounded) {
  sub_.reset();
  for (int i = 0; i < 400 && pub_->recorder_present(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ASSERT_FALSE(pub_->recorder_present());
  auto* sink = Begin("none", tr::ClockMode::kRealtime, 10.0);
  for (uint64_t k = 0; k < 50000; ++k) Sample(sink, k);
  EXPECT_FALSE(stop_.load());
  EXPECT_FALSE(pub_->stalled());
}

// ---------------------------------------------------------------------------------------------
class ControllerLink : public ::testing::Test {
 protected:
  void SetUp() override {
    tr::PlantLinkOptions o;
    o.mode = tr::ClockMode::kRealtime;
    o.silence_samples = 600;
    auto l = tr::ShmPlantLink::Create(kInstrument, o);
    ASSERT_TRUE(l.ok()) << l.message();
    link_ = std::move(*l);
    auto p = tr::ShmControllerPort::Create(kInstrument);
    ASSERT_TRUE(p.ok()) << p.message();
    port_ = std::move(*p);
    for (int i = 0; i < 400 && !link_->controller_present(); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE(link_->controller_present());
  }
  // Up to n samples; the controller answers sample k when answers(k) (before the plant looks, so
  // an answer is never late). Returns the samples sent until the link was lost, or n.
  uint64_t Run(uint64_t n, const std::function<bool(uint64_t)>& answers) {
    for (uint64_t k = 0; k < n; ++k) {
      fr::SensorFrame f{};
      f.seq = k;
      link_->Send(f);
      fr::SensorFrame g{};
      while (port_->TakeFrame(&g)) {
        if (!answers(g.seq)) continue;
        fr::ActuatorFrame a{};
        a.seq = g.seq;
        port_->Answer(a);
      }
      fr::ActuatorFrame a{};
      link_->Receive(&a);
      if (link_->lost()) return k + 1;
    }
    return n;
  }
  std::unique_ptr<tr::ShmPlantLink> link_;
  std::unique_ptr<tr::ShmControllerPort> port_;
};

TEST_F(ControllerLink, RealTimeSilenceIsLostAfterSilenceSamplesInARow) {
  EXPECT_EQ(Run(100000, [](uint64_t k) { return k < 5000; }), 5600u);
  EXPECT_EQ(link_->samples_after_last_answer(), 600u);  // 10 ms at 60 kHz; Z retracts at the next sample
  EXPECT_GT(link_->wall_after_last_answer_s(), 0.0);
  EXPECT_LT(link_->wall_after_last_answer_s(), 1.0);
  EXPECT_NE(link_->lost_reason().find("600 consecutive samples without an answer"), std::string::npos) << link_->lost_reason();
}

// Answering one sample in three (p = 1/3): lost within 4 x 600 / (4 - 5/3) = 1 029 samples.
TEST_F(ControllerLink, RealTimeIntermittentControllerIsLost) {
  const uint64_t n = Run(100000, [](uint64_t k) { return k % 3 == 0; });
  EXPECT_LE(n, 1100u);
  EXPECT_GE(n, 900u);
  EXPECT_NE(link_->lost_reason().find("controller intermittent"), std::string::npos) << link_->lost_reason();
  std::printf("[controller] answering 1 in 3: lost after %llu samples: %s\n", static_cast<unsigned long long>(n),
              link_->lost_reason().c_str());
}

// Answering nine samples in ten (misses spread out): kept for 100 000 samples.
TEST_F(ControllerLink, RealTimeControllerMissingOneInTenIsKept) {
  EXPECT_EQ(Run(100000, [](uint64_t k) { return k % 10 != 9; }), 100000u);
  EXPECT_FALSE(link_->lost());
  EXPECT_EQ(link_->overruns(), 10000u);
}

}  // namespace
