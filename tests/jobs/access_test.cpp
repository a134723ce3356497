// Job ownership (libs/jobs/access.hpp, issue 12): who may act on a job, what others see of it in
// the list, the per-identity submit rate limit.
#include "afm/jobs/access.hpp"

#include <gtest/gtest.h>

namespace afm::jobs {
namespace {

JobRecord OwnedBy(const std::string& owner) {
  JobRecord e;
  e.id = "j";
  e.client = owner;
  return e;
}

TEST(JobsAccess, TheOwnerAndOperatorsMayActOnAJobOthersMayNot) {
  const JobRecord e = OwnedBy("alice");
  EXPECT_TRUE(MayActOn({"user", "alice"}, e));
  EXPECT_TRUE(MayActOn({"operator", "olga"}, e));
  EXPECT_FALSE(MayActOn({"user", "mallory"}, e));
  EXPECT_FALSE(MayActOn({"reader", "rita"}, e));
  EXPECT_FALSE(MayActOn({"reader", "alice-x"}, e));
  EXPECT_TRUE(MayActOn({}, e)) << "a plain instrument: anonymous requesters may do everything";
}

TEST(JobsAccess, OthersJobsAreListedWithoutTheirData) {
  const Json list = Json::parse(R"([{"job_id": "a", "state": "done", "client_id": "alice", "out_dir": "/d/a", "reason": "r"},
                                    {"job_id": "m", "state": "queued", "client_id": "mallory", "out_dir": "", "reason": ""}])");
  const Json by_mallory = ListFor({"user", "mallory"}, list);
  ASSERT_EQ(by_mallory.size(), 2u);
  EXPECT_EQ(by_mallory[0], Json::parse(R"({"job_id": "a", "state": "done", "client_id": "alice"})"));
  EXPECT_EQ(by_mallory[1], list[1]);
  EXPECT_EQ(ListFor({"operator", "olga"}, list), list);
  EXPECT_EQ(ListFor({}, list), list);
  EXPECT_FALSE(ListFor({"reader", "rita"}, list)[0].contains("out_dir"));
}

TEST(JobsAccess, SubmitsArePerIdentityRateLimitedInASlidingWindow) {
  SubmitRateLimit r(3, 10.0);
  const Requester alice{"user", "alice"}, bob{"user", "bob"};
  EXPECT_TRUE(r.Admit(alice, 0.0));
  EXPECT_TRUE(r.Admit(alice, 1.0));
  EXPECT_TRUE(r.Admit(alice, 2.0));
  EXPECT_FALSE(r.Admit(alice, 3.0));
  EXPECT_TRUE(r.Admit(bob, 3.0)) << "another identity has its own window";
  EXPECT_TRUE(r.Admit(alice, 10.0)) << "the first submit left the window";
  EXPECT_FALSE(r.Admit(alice, 10.5));
  for (int i = 0; i < 100; ++i) EXPECT_TRUE(r.Admit({}, 11.0)) << "anonymous: not limited here";
  EXPECT_EQ(r.Describe(), "3 submits per 10 s per identity");
}

}  // namespace
}  // namespace afm::jobs
