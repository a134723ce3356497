// The wire contract's enums by name, fault classification, loss records and typed topics
// (transport/messages.hpp, dds.hpp, shm.hpp). No process, no DDS participant.
#include <gtest/gtest.h>

#include <string>
#include <type_traits>

#include "afm/transport/dds.hpp"
#include "afm/transport/messages.hpp"
#include "afm/transport/shm.hpp"

namespace afm::transport {
namespace {

// Every enumerator of E (values 0 .. last) has a distinct name that parses back to it.
template <class E>
void RoundTrip(E last) {
  for (unsigned v = 0; v <= static_cast<unsigned>(last); ++v) {
    const E e = static_cast<E>(v);
    const std::string name = ToString(e);
    EXPECT_NE(name, "invalid") << v;
    E back = static_cast<E>(v == 0 ? 1 : 0);  // every enum has at least two enumerators
    ASSERT_TRUE(Parse(name, &back)) << name;
    EXPECT_EQ(back, e) << name;
    for (unsigned w = 0; w < v; ++w) EXPECT_NE(name, ToString(static_cast<E>(w)));
  }
  EXPECT_STREQ(ToString(static_cast<E>(static_cast<unsigned>(last) + 1)), "invalid");
  E untouched = last;
  EXPECT_FALSE(Parse("no such name", &untouched));
  EXPECT_EQ(untouched, last);
}

TEST(WireEnums, EveryEnumeratorHasAStableName) {
  RoundTrip(msg::SERVICE_FAULT);
  RoundTrip(msg::JOB_UNKNOWN);
  RoundTrip(msg::QUERY_RESULT);
  RoundTrip(msg::PLANT_RUN_AIR);
  RoundTrip(msg::RUN_CLOCK_REALTIME);
  RoundTrip(msg::PLANT_FAILED);
  RoundTrip(msg::FAULT_RECORD_STALLED);
  RoundTrip(msg::TUNE_CREEP);
  RoundTrip(msg::REFUSAL_SCHEMA);
}

TEST(WireEnums, NamesAreTheWordsOfSchemaOne) {
  // The CLI prints these and afm-scan's job list and queue files carry them: unchanged from the
  // strings of schema 1.
  EXPECT_STREQ(ToString(msg::JOB_QUEUED), "queued");
  EXPECT_STREQ(ToString(msg::JOB_SCANNING), "scanning");
  EXPECT_STREQ(ToString(msg::JOB_CANCELLED), "cancelled");
  EXPECT_STREQ(ToString(msg::SERVICE_BUSY), "busy");
  EXPECT_STREQ(ToString(msg::PLANT_RUN_EXPERIMENT), "experiment");
  EXPECT_STREQ(ToString(msg::RUN_CLOCK_LOCKSTEP), "lockstep");
  EXPECT_STREQ(ToString(msg::QUERY_RESULT), "result");
  EXPECT_STREQ(ToString(msg::TUNE_DOCTOR), "doctor");
}

TEST(WireEnums, OnlyInstrumentFaultsAreUnavailable) {
  for (msg::Fault f : {msg::FAULT_CONTROLLER_ABSENT, msg::FAULT_CONTROLLER_UNSUBSCRIBED, msg::FAULT_CONTROLLER_SILENT, msg::FAULT_PLAN_LOST,
                       msg::FAULT_INJECTION_LOST, msg::FAULT_PLANT_STOPPING, msg::FAULT_RECORD_STALLED})
    EXPECT_EQ(CodeOf(f), StatusCode::kUnavailable) << ToString(f);
  EXPECT_EQ(CodeOf(msg::FAULT_NONE), StatusCode::kOk);
  EXPECT_EQ(CodeOf(msg::FAULT_INVALID_REQUEST), StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeOf(msg::FAULT_CONTROLLER_REFUSED), StatusCode::kInvalidArgument);
  EXPECT_EQ(CodeOf(msg::FAULT_CANCELLED), StatusCode::kCancelled);
  EXPECT_EQ(CodeOf(msg::FAULT_INTERNAL), StatusCode::kInternal);
  EXPECT_EQ(CodeOf(msg::FAULT_QUEUE_FULL), StatusCode::kResourceExhausted);
}

TEST(Header, NewMessageFillsSchemaAndInstrument) {
  const auto m = NewMessage<msg::PlantRunStatus>("lab-2");
  EXPECT_EQ(m.schema(), kSchemaVersion);
  EXPECT_EQ(m.instrument(), "lab-2");
  EXPECT_TRUE(SchemaOk(m));
  EXPECT_EQ(kSchemaVersion, 4);
  msg::JobSubmit old;
  old.schema(1);
  EXPECT_FALSE(SchemaOk(old));
}

TEST(Loss, IsRecordedWithoutTextAndDescribedOnRequest) {
  static_assert(std::is_trivially_copyable_v<LossInfo>, "LossInfo is a plain record (real-time path)");
  LossInfo l;
  EXPECT_FALSE(l.lost());
  EXPECT_EQ(DescribePlanLoss(l), "");
  l.kind = LossKind::kGap;
  l.expected = 3;
  l.got = 5;
  EXPECT_TRUE(l.lost());
  EXPECT_EQ(DescribePlanLoss(l), "line plan 3 lost (got 5); Z retracted");
  EXPECT_EQ(DescribeInjectionLoss(l), "injection block 3 lost (got 5)");
  l = LossInfo{};
  l.kind = LossKind::kSilence;
  l.samples = 60000;
  EXPECT_EQ(DescribePlanLoss(l), "no line plan from afm-scan for 60000 samples; Z retracted");
  EXPECT_EQ(DescribeInjectionLoss(l), "no injection block from afm-tuner for 60000 samples");
  l = LossInfo{};
  l.kind = LossKind::kTimeout;
  l.timeout_ms = 2000;
  EXPECT_EQ(DescribePlanLoss(l), "no line plan from afm-scan within 2000 ms; Z retracted");
  EXPECT_EQ(DescribeInjectionLoss(l), "no injection block from afm-tuner within 2000 ms");
}

// A reader or writer of message type M can be made on topic t only when t carries M.
template <class M, class T>
concept ReadableAs = requires(DdsNode& n, const T& t) {
  n.MakeReader<M>(t);
};
template <class M, class T>
concept WritableAs = requires(DdsNode& n, const T& t) {
  n.MakeWriter<M>(t);
};
using SubmitTopic = std::remove_cv_t<decltype(topics::kJobSubmit)>;
using StatusTopic = std::remove_cv_t<decltype(topics::kPlantRunStatus)>;
static_assert(std::is_same_v<SubmitTopic::Message, msg::JobSubmit>);
static_assert(ReadableAs<msg::JobSubmit, SubmitTopic>);
static_assert(!ReadableAs<msg::JobAck, SubmitTopic>);
static_assert(WritableAs<msg::PlantRunStatus, StatusTopic>);
static_assert(!WritableAs<msg::PlantRun, StatusTopic>);

TEST(Topics, NamesAreUnchanged) {
  EXPECT_STREQ(topics::kJobSubmit.name, "afm/job/submit");
  EXPECT_STREQ(topics::kPlantRunStatus.name, "afm/plant/status");
  EXPECT_STREQ(topics::kHeartbeat.name, "afm/heartbeat");
  EXPECT_EQ(topics::kHeartbeat.qos, Qos::kState);
}

}  // namespace
}  // namespace afm::transport
