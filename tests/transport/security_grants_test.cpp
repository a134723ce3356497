// The security grants (libs/security) and the topic table (transport/dds.hpp) agree: every topic
// of the contract is published by some identity and subscribed by some identity, and every topic a
// grant names is a topic of the contract.
#include <gtest/gtest.h>

#include <set>

#include "afm/security/policy.hpp"
#include "afm/transport/dds.hpp"

namespace {

TEST(SecurityGrants, EveryTopicOfTheContractIsGrantedAndNoOther) {
  namespace t = afm::transport::topics;
  const std::set<std::string> contract = {
      t::kHeartbeat.name,           t::kJobSubmit.name,      t::kJobAck.name,        t::kJobCancel.name,        t::kJobStatus.name,
      t::kImageLine.name,           t::kJobResult.name,      t::kJobQuery.name,      t::kJobList.name,          t::kPlantRun.name,
      t::kPlantCancel.name,         t::kPlantRunStatus.name, t::kControllerArm.name, t::kControllerArmAck.name, t::kControllerSelect.name,
      t::kControllerSelectAck.name, t::kTuneRequest.name,    t::kTuneResult.name};
  ASSERT_EQ(contract.size(), 18u);
  afm::security::Policy p;
  p.identities = {{"o", afm::security::Role::kOperator}, {"u", afm::security::Role::kUser}, {"r", afm::security::Role::kReader}};
  std::set<std::string> published, subscribed;
  for (const auto& id : p.AllIdentities()) {
    const auto g = afm::security::GrantOf(id);
    published.insert(g.publish.begin(), g.publish.end());
    subscribed.insert(g.subscribe.begin(), g.subscribe.end());
  }
  EXPECT_EQ(published, contract);
  EXPECT_EQ(subscribed, contract);
}

}  // namespace
