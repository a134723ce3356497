// The job topics' QoS (transport/dds.hpp, Qos::kRequest and Qos::kReply) in one process, two
// participants on loopback, no RouDi: a burst of requests to a reader that takes them slowly
// arrives whole and in order (never overwritten in a writer's or reader's history); a burst of
// 1000 replies is kept whole for a reader that takes none until the end; a job list or a job
// document over 64 KiB gets through (asynchronous publishing fragments it); a request and a reply
// written before their readers exist arrive (transient local: robust to discovery timing).
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <thread>
#include <vector>

#include "afm/transport/dds.hpp"

namespace afm::transport {
namespace {

double Now() { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); }

// Writes count messages of T with job_id "0" .. "count - 1" (fill sets the rest); returns how
// many the writer took.
template <class T, class F>
int WriteBurst(const Writer<T>& w, const DdsNode& n, int count, F fill) {
  int ok = 0;
  for (int k = 0; k < count; ++k) {
    auto m = NewMessage<T>(n);
    m.job_id(std::to_string(k));
    fill(m);
    ok += w.Write(m) ? 1 : 0;
  }
  return ok;
}

class DdsHistory : public ::testing::Test {
 protected:
  void SetUp() override {
    // Domains 1 .. 99: apart from the system tests' (100 .. 199) and the benchmark's (200 ..).
    setenv("AFM_DDS_DOMAIN", std::to_string(1 + getpid() % 99).c_str(), 1);
    setenv("AFM_INSTRUMENT", ("hist" + std::to_string(getpid())).c_str(), 1);
    setenv("AFM_DDS_INTERFACES", "127.0.0.1", 1);
    unsetenv("AFM_DDS_PEERS");
    auto cfg = DdsConfig::FromEnv();
    ASSERT_TRUE(cfg.ok()) << cfg.message();
    auto a = DdsNode::Create(*cfg, "hist-a");
    auto b = DdsNode::Create(*cfg, "hist-b");
    ASSERT_TRUE(a.ok() && b.ok());
    a_ = std::move(*a);
    b_ = std::move(*b);
  }
  template <class W, class R>
  static bool Matched(const W& w, const R& r) {
    for (const double t0 = Now(); Now() - t0 < 10;) {
      if (w.matched() > 0 && r.matched() > 0) {
        std::this_thread::sleep_for(std::chrono::milliseconds(300));
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  }
  std::unique_ptr<DdsNode> a_, b_;
};

TEST_F(DdsHistory, ABurstOfRequestsToASlowReaderArrivesWholeAndInOrder) {
  auto w = *a_->MakeWriter(topics::kJobSubmit);
  auto r = *b_->MakeReader(topics::kJobSubmit);
  ASSERT_TRUE(Matched(w, r));
  constexpr int kBurst = 1000;
  static_assert(kBurst <= kRequestDepth);
  std::vector<int> got;
  std::thread reader([&] {
    // Slower than the writer (as afm-scan journalling each accepted job): the backlog passes the
    // depths of the command QoS (64 in the writer, 256 in the reader), never kRequestDepth.
    msg::JobSubmit s;
    for (const double t0 = Now(); static_cast<int>(got.size()) < kBurst && Now() - t0 < 30;) {
      r.Wait(std::chrono::milliseconds(20));
      for (int k = 0; k < 20 && r.Take(&s); ++k) got.push_back(std::stoi(s.job_id()));
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  });
  const int ok = WriteBurst(w, *a_, kBurst, [](msg::JobSubmit& m) { m.job_json(std::string(200, 'x')); });
  reader.join();
  EXPECT_EQ(ok, kBurst);
  ASSERT_EQ(got.size(), static_cast<size_t>(kBurst));
  for (int k = 0; k < kBurst; ++k) ASSERT_EQ(got[k], k);
}

TEST_F(DdsHistory, ABurstOf1000RepliesIsKeptForAReaderThatTakesNoneUntilTheEnd) {
  auto w = *a_->MakeWriter(topics::kJobAck);
  auto r = *b_->MakeReader(topics::kJobAck);
  ASSERT_TRUE(Matched(w, r));
  constexpr int kBurst = 1000;
  static_assert(kBurst <= kReplyDepth);
  const int ok = WriteBurst(w, *a_, kBurst, [](msg::JobAck& m) {
    m.reason("queue_full: 100 unfinished jobs, the limit 100 (queue_capacity); submit again later");
  });
  EXPECT_EQ(ok, kBurst);
  std::vector<int> got;
  msg::JobAck a;
  for (const double t0 = Now(); static_cast<int>(got.size()) < kBurst && Now() - t0 < 20;) {
    if (Now() - t0 < 1.0) {  // all written; nothing taken for a second
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      continue;
    }
    r.Wait(std::chrono::milliseconds(20));
    while (r.Take(&a)) got.push_back(std::stoi(a.job_id()));
  }
  ASSERT_EQ(got.size(), static_cast<size_t>(kBurst));
  for (int k = 0; k < kBurst; ++k) ASSERT_EQ(got[k], k);
}

TEST_F(DdsHistory, AJobListAndAJobDocumentOver64KiBGetThrough) {
  auto lw = *a_->MakeWriter(topics::kJobList);
  auto lr = *b_->MakeReader(topics::kJobList);
  auto sw = *a_->MakeWriter(topics::kJobSubmit);
  auto sr = *b_->MakeReader(topics::kJobSubmit);
  ASSERT_TRUE(Matched(lw, lr) && Matched(sw, sr));
  auto l = NewMessage<msg::JobList>(*a_);
  l.request_id("big");
  l.jobs_json(std::string(300 * 1024, 'j'));  // about 1 300 jobs listed
  EXPECT_TRUE(lw.Write(l));
  auto s = NewMessage<msg::JobSubmit>(*a_);
  s.job_id("big");
  s.job_json(std::string(900 * 1024, 'd'));  // under the 1 MiB the intake allows
  EXPECT_TRUE(sw.Write(s));
  msg::JobList gl;
  msg::JobSubmit gs;
  bool list = false, sub = false;
  for (const double t0 = Now(); !(list && sub) && Now() - t0 < 10;) {
    lr.Wait(std::chrono::milliseconds(20));
    list = list || (lr.Take(&gl) && gl.jobs_json().size() == 300 * 1024);
    sub = sub || (sr.Take(&gs) && gs.job_json().size() == 900 * 1024);
  }
  EXPECT_TRUE(list);
  EXPECT_TRUE(sub);
}

}  // namespace
}  // namespace afm::transport

namespace afm::transport {
namespace {

// Request and reply are robust to discovery timing (issue 12): a request written before the
// server's reader exists, and a reply written before the requester's reader exists, both arrive
// once the endpoints match (transient local kRequest and kReply) - the worst case of a client that
// submits at once after start while discovery is still going on.
TEST_F(DdsHistory, ARequestWrittenBeforeItsReaderExistsAndAReplyWrittenBeforeItsReaderExistsArrive) {
  auto sub_w = b_->MakeWriter(topics::kJobSubmit);
  ASSERT_TRUE(sub_w.ok());
  auto s = NewMessage<msg::JobSubmit>(*b_);
  s.job_id("early");
  ASSERT_TRUE(sub_w->Write(s));
  auto sub_r = a_->MakeReader(topics::kJobSubmit);  // created after the write
  auto ack_w = a_->MakeWriter(topics::kJobAck);
  ASSERT_TRUE(sub_r.ok() && ack_w.ok());
  bool got_request = false;
  for (const double t0 = Now(); Now() - t0 < 10 && !got_request;) {
    msg::JobSubmit in;
    while (sub_r->Take(&in)) got_request = got_request || in.job_id() == "early";
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_TRUE(got_request);
  auto a = NewMessage<msg::JobAck>(*a_);
  a.job_id("early");
  a.accepted(true);
  ASSERT_TRUE(ack_w->Write(a));
  auto ack_r = b_->MakeReader(topics::kJobAck);  // created after the reply was written
  ASSERT_TRUE(ack_r.ok());
  bool got_reply = false;
  for (const double t0 = Now(); Now() - t0 < 10 && !got_reply;) {
    msg::JobAck ack;
    while (ack_r->Take(&ack)) got_reply = got_reply || (ack.job_id() == "early" && ack.accepted());
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  EXPECT_TRUE(got_reply);
}

}  // namespace
}  // namespace afm::transport
