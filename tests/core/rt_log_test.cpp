// The real-time thread's log (afm/core/rt_log.hpp): every line logged is written out once, in
// order, or counted as dropped and reported; a full ring drops instead of waiting; long lines are
// cut to the slot.
#include "afm/core/rt_log.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace {

std::vector<std::string> Lines(FILE* f) {
  std::fflush(f);
  std::rewind(f);
  std::vector<std::string> v;
  char buf[512];
  while (std::fgets(buf, sizeof buf, f)) v.emplace_back(buf);
  return v;
}

TEST(RtLog, EveryLineOnceInOrderOrCountedAsDropped) {
  FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  const int n = 100000;
  uint64_t accepted = 0;
  {
    afm::RtLog log("rt", f);
    log.Start(1);
    std::thread w([&] {
      for (int i = 0; i < n; ++i) accepted += log.Log("line %d of %s", i, "the loop") ? 1 : 0;
    });
    w.join();
    log.Stop();
    EXPECT_EQ(accepted + log.dropped(), static_cast<uint64_t>(n));
  }
  long last = -1;
  uint64_t lines = 0, dropped_reported = 0;
  for (const auto& l : Lines(f)) {
    int i = -1;
    unsigned long long d = 0;
    if (std::sscanf(l.c_str(), "[rt] line %d of the loop", &i) == 1) {
      EXPECT_GT(i, last) << l;
      last = i, ++lines;
    } else if (std::sscanf(l.c_str(), "[rt] (%llu log lines", &d) == 1) {
      dropped_reported += d;
    } else {
      ADD_FAILURE() << "unexpected line: " << l;
    }
  }
  EXPECT_EQ(lines, accepted);
  EXPECT_EQ(lines + dropped_reported, static_cast<uint64_t>(n));
  std::fclose(f);
}

TEST(RtLog, AFullRingDropsAndSaysSoLongLinesAreCut) {
  FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  afm::RtLog log("rt", f);  // no drain thread: nothing empties the ring
  for (size_t i = 0; i < afm::RtLog::kSlots; ++i) EXPECT_TRUE(log.Log("%zu", i));
  EXPECT_FALSE(log.Log("one too many"));
  EXPECT_FALSE(log.Log("and another"));
  EXPECT_EQ(log.dropped(), 2u);
  EXPECT_EQ(log.Drain(), afm::RtLog::kSlots);
  EXPECT_TRUE(log.Log("%s", std::string(1000, 'x').c_str()));
  log.Drain();
  const auto v = Lines(f);
  ASSERT_EQ(v.size(), afm::RtLog::kSlots + 2);
  EXPECT_EQ(v[afm::RtLog::kSlots], "[rt] (2 log lines of the real-time thread dropped: its log ring was full)\n");
  EXPECT_EQ(v.back(), "[rt] " + std::string(afm::RtLog::kLineBytes - 1, 'x') + "\n");
  std::fclose(f);
}

}  // namespace
