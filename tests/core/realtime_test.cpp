// The real-time options of a loop thread (afm/core/realtime.hpp): the spec's contract (every
// hostile item refused naming the field, the item and the range) and that what is applied is what
// the thread then has (policy, priority, CPU), or a warning per refused part.
#include "afm/core/realtime.hpp"

#include <gtest/gtest.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>

#include <thread>

namespace {

TEST(RealtimeOptions, SpecsRoundTripAndOffIsNothing) {
  for (const char* spec : {"fifo=80,cpu=0,mlock", "fifo=1", "cpu=0", "mlock"}) {
    auto o = afm::RealtimeOptions::Parse(spec, "--rt");
    ASSERT_TRUE(o.ok()) << spec << ": " << o.message();
    EXPECT_EQ(o->ToString(), spec);
    EXPECT_TRUE(o->enabled());
  }
  for (const char* spec : {"", "off"}) {
    auto o = afm::RealtimeOptions::Parse(spec, "--rt");
    ASSERT_TRUE(o.ok());
    EXPECT_FALSE(o->enabled());
    EXPECT_EQ(o->ToString(), "off");
    EXPECT_TRUE(afm::ApplyRealtime(*o).empty());
  }
}

TEST(RealtimeOptions, HostileSpecsAreRefusedNamingTheItemAndTheRange) {
  const std::string cpus = std::to_string(sysconf(_SC_NPROCESSORS_CONF) - 1);
  const std::pair<std::string, std::string> bad[] = {
      {"fifo=99", "--rt: fifo='99' (allowed a whole number in [1, 98])"},
      {"fifo=0", "fifo='0'"},
      {"fifo=-5", "fifo='-5'"},
      {"fifo=1e3", "fifo='1e3'"},
      {"fifo=", "fifo=''"},
      {"fifo=99999999999999999999", "fifo='99999999999999999999'"},
      {"cpu=4096", "cpu='4096' (allowed a whole number in [0, " + cpus + "])"},
      {"cpu=x", "cpu='x'"},
      {"mlock=1", "'mlock=1' unknown (allowed fifo=P, cpu=C, mlock, or off)"},
      {"nice=-20", "'nice=-20' unknown"},
      {"fifo=80,,cpu=0", "'' unknown"},
      {std::string(300, 'a'), "longer than 200 characters"},
      {std::string("fifo=8\0", 7), "fifo="},
  };
  for (const auto& [spec, want] : bad) {
    auto o = afm::RealtimeOptions::Parse(spec, "--rt");
    ASSERT_FALSE(o.ok()) << spec;
    EXPECT_NE(o.message().find(want), std::string::npos) << spec << ": " << o.message();
  }
  afm::RealtimeOptions o;
  o.fifo_priority = 120;
  EXPECT_FALSE(o.Validate("--rt").ok());
  o.fifo_priority = 0, o.cpu = 100000;
  EXPECT_FALSE(o.Validate("--rt").ok());
}

// On a thread of its own: the options it asked for are the ones it has, or each refusal is
// reported (a process without CAP_SYS_NICE is refused SCHED_FIFO: a warning, not a failure).
TEST(RealtimeOptions, AppliedOptionsAreTheThreadsOrReportedAsRefused) {
  std::thread t([] {
    afm::RealtimeOptions o;
    o.fifo_priority = 10, o.cpu = 0;
    const auto warnings = afm::ApplyRealtime(o);
    int policy = -1;
    sched_param p{};
    pthread_getschedparam(pthread_self(), &policy, &p);
    const bool fifo_refused = !warnings.empty() && warnings.back().find("fifo=10 refused") != std::string::npos;
    if (!fifo_refused) {
      EXPECT_EQ(policy, SCHED_FIFO);
      EXPECT_EQ(p.sched_priority, 10);
    } else {
      EXPECT_EQ(policy, SCHED_OTHER);
    }
    cpu_set_t set;
    CPU_ZERO(&set);
    pthread_getaffinity_np(pthread_self(), sizeof set, &set);
    EXPECT_EQ(CPU_COUNT(&set), 1);
    EXPECT_TRUE(CPU_ISSET(0, &set));
    afm::ReleaseRealtime();
    pthread_getschedparam(pthread_self(), &policy, &p);
    EXPECT_EQ(policy, SCHED_OTHER);
    pthread_getaffinity_np(pthread_self(), sizeof set, &set);
    EXPECT_EQ(CPU_COUNT(&set), static_cast<int>(sysconf(_SC_NPROCESSORS_ONLN)));
  });
  t.join();
}

}  // namespace
