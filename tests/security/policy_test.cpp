// The security policy and its DDS Security documents (libs/security, issue 12): refusals name the
// field; subjects are in RFC 2253 order; each role and service is granted what the contract says,
// and an internal topic is writable only by the service that owns it.
#include "afm/security/policy.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

namespace afm::security {
namespace {

bool Contains(const std::vector<std::string>& v, const std::string& s) { return std::find(v.begin(), v.end(), s) != v.end(); }

Policy Lab() {
  auto p = Policy::Parse(Json::parse(R"({"schema": "afm-security-policy/1", "organization": "Test Lab", "country": "DE", "days": 30,
      "identities": {"olga": "operator", "alice": "user", "rita": "reader"}})"));
  EXPECT_TRUE(p.ok()) << p.message();
  return *p;
}

TEST(SecurityPolicy, ParsesTheLabAndAddsTheServicesAndAdmin) {
  const Policy p = Lab();
  EXPECT_EQ(p.days, 30);
  std::map<std::string, Role> roles;
  for (const auto& id : p.AllIdentities()) roles[id.name] = id.role;
  EXPECT_EQ(roles.size(), 8u);
  EXPECT_EQ(roles["afm-scan"], Role::kService);
  EXPECT_EQ(roles["admin"], Role::kOperator);
  EXPECT_EQ(roles["rita"], Role::kReader);
  EXPECT_EQ(p.Subject("alice"), "CN=alice,O=Test Lab,C=DE");
  EXPECT_EQ(p.OpensslSubject("alice"), "/C=DE/O=Test Lab/CN=alice");
}

TEST(SecurityPolicy, RefusalsNameTheFieldAndTheAllowedValues) {
  const std::vector<std::pair<const char*, const char*>> bad = {
      {R"([])", "policy"},
      {R"({"identities": {}})", "policy.schema"},
      {R"({"schema": "afm-security-policy/1", "days": 0})", "policy.days"},
      {R"({"schema": "afm-security-policy/1", "days": 1e9})", "policy.days"},
      {R"({"schema": "afm-security-policy/1", "days": 2.5})", "policy.days"},
      {R"({"schema": "afm-security-policy/1", "country": "de"})", "policy.country"},
      {R"({"schema": "afm-security-policy/1", "organization": "Lab/CN=admin"})", "policy.organization"},
      {R"({"schema": "afm-security-policy/1", "organization": ""})", "policy.organization"},
      {R"({"schema": "afm-security-policy/1", "identities": {"Alice": "user"}})", "policy.identities.Alice"},
      {R"({"schema": "afm-security-policy/1", "identities": {"a,CN=admin": "user"}})", "policy.identities.a,CN=admin"},
      {R"({"schema": "afm-security-policy/1", "identities": {"afm-scan": "user"}})", "reserved"},
      {R"({"schema": "afm-security-policy/1", "identities": {"admin": "operator"}})", "reserved"},
      {R"({"schema": "afm-security-policy/1", "identities": {"bob": "root"}})", "operator, user or reader"},
      {R"({"schema": "afm-security-policy/1", "identities": ["bob"]})", "policy.identities"},
      {R"({"schema": "afm-security-policy/1", "role": "x"})", "policy.role: unknown field"},
  };
  for (const auto& [doc, field] : bad) {
    auto p = Policy::Parse(Json::parse(doc));
    ASSERT_FALSE(p.ok()) << doc;
    EXPECT_NE(p.message().find(field), std::string::npos) << doc << " -> " << p.message();
  }
}

TEST(SecurityPolicy, InternalTopicsAreWritableOnlyByTheServicesThatOwnThem) {
  const Policy p = Lab();
  std::map<std::string, std::set<std::string>> writers;
  for (const auto& id : p.AllIdentities())
    for (const auto& t : GrantOf(id).publish) writers[t].insert(id.name);
  const std::map<std::string, std::set<std::string>> owners = {
      {"afm/plant/status", {"afm-plant"}},
      {"afm/controller/arm", {"afm-plant"}},
      {"afm/controller/arm_ack", {"afm-controller"}},
      {"afm/controller/select_ack", {"afm-controller"}},
      {"afm/plant/run", {"afm-scan", "afm-tuner"}},
      {"afm/plant/cancel", {"afm-scan", "afm-tuner"}},
      {"afm/tuner/result", {"afm-tuner"}},
      {"afm/heartbeat", {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"}},
      {"afm/job/ack", {"afm-scan"}},
      {"afm/job/status", {"afm-scan"}},
      {"afm/job/image_line", {"afm-scan"}},
      {"afm/job/result", {"afm-scan"}},
      {"afm/job/list", {"afm-scan"}},
  };
  for (const auto& [topic, who] : owners) EXPECT_EQ(writers[topic], who) << topic;
}

TEST(SecurityPolicy, AReaderCannotSubmitCancelOrReadImageData) {
  const Grant r = GrantOf({"rita", Role::kReader});
  for (const char* t : {"afm/job/submit", "afm/job/cancel", "afm/controller/select", "afm/tuner/request"})
    EXPECT_FALSE(Contains(r.publish, t)) << t;
  for (const char* t : {"afm/job/image_line", "afm/job/result", "afm/tuner/result"}) EXPECT_FALSE(Contains(r.subscribe, t)) << t;
  EXPECT_TRUE(Contains(r.subscribe, "afm/job/status"));
  const Grant u = GrantOf({"alice", Role::kUser});
  EXPECT_TRUE(Contains(u.publish, "afm/job/submit"));
  EXPECT_FALSE(Contains(u.publish, "afm/controller/select"));
  EXPECT_FALSE(Contains(u.publish, "afm/tuner/request"));
  const Grant o = GrantOf({"olga", Role::kOperator});
  EXPECT_TRUE(Contains(o.publish, "afm/controller/select"));
  EXPECT_TRUE(Contains(o.publish, "afm/tuner/request"));
}

TEST(SecurityPolicy, DocumentsNameTheSubjectValidityAndDenyByDefault) {
  const Policy p = Lab();
  const std::string x = PermissionsXml(p, {"rita", Role::kReader}, "2026-12-18T00:00:00", "2027-01-17T00:00:00");
  EXPECT_NE(x.find("<subject_name>CN=rita,O=Test Lab,C=DE</subject_name>"), std::string::npos) << x;
  EXPECT_NE(x.find("<not_after>2027-01-17T00:00:00</not_after>"), std::string::npos) << x;
  EXPECT_NE(x.find("<default>DENY</default>"), std::string::npos) << x;
  EXPECT_EQ(x.find("<topic>afm/job/submit</topic>"), std::string::npos) << x;
  const std::string g = GovernanceXml();
  EXPECT_NE(g.find("<allow_unauthenticated_participants>false</allow_unauthenticated_participants>"), std::string::npos);
  EXPECT_NE(g.find("<rtps_protection_kind>ENCRYPT</rtps_protection_kind>"), std::string::npos);
  EXPECT_NE(g.find("<data_protection_kind>ENCRYPT</data_protection_kind>"), std::string::npos);
}

}  // namespace
}  // namespace afm::security
