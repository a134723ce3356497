#include "afm/security/policy.hpp"

#include <algorithm>
#include <sstream>

namespace afm::security {

namespace {

const char* const kPlantRun = "afm/plant/run";
const char* const kPlantCancel = "afm/plant/cancel";
const char* const kPlantStatus = "afm/plant/status";
const char* const kArm = "afm/controller/arm";
const char* const kArmAck = "afm/controller/arm_ack";
const char* const kSelect = "afm/controller/select";
const char* const kSelectAck = "afm/controller/select_ack";
const char* const kTuneRequest = "afm/tuner/request";
const char* const kTuneResult = "afm/tuner/result";
const char* const kHeartbeat = "afm/heartbeat";
const char* const kSubmit = "afm/job/submit";
const char* const kAck = "afm/job/ack";
const char* const kCancel = "afm/job/cancel";
const char* const kStatus = "afm/job/status";
const char* const kImageLine = "afm/job/image_line";
const char* const kResult = "afm/job/result";
const char* const kQuery = "afm/job/query";
const char* const kList = "afm/job/list";

bool ValidName(const std::string& s) {
  if (s.empty() || s.size() > 32) return false;
  return std::all_of(s.begin(), s.end(), [](char c) { return (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '_' || c == '-'; });
}

bool ValidOrganization(const std::string& s) {
  if (s.empty() || s.size() > 64 || s.front() == ' ' || s.back() == ' ') return false;
  return std::all_of(s.begin(), s.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == ' ' || c == '_' || c == '.' || c == '-';
  });
}

std::string TopicsXml(const std::vector<std::string>& topics, const char* indent) {
  std::ostringstream os;
  for (const auto& t : topics) os << indent << "<topic>" << t << "</topic>\n";
  return os.str();
}

}  // namespace

const char* ToString(Role r) {
  switch (r) {
    case Role::kService:
      return "service";
    case Role::kOperator:
      return "operator";
    case Role::kUser:
      return "user";
    case Role::kReader:
      return "reader";
  }
  return "?";
}

const std::vector<std::string>& ServiceNames() {
  static const std::vector<std::string> names = {"afm-plant", "afm-controller", "afm-scan", "afm-tuner"};
  return names;
}

Result<Policy> Policy::Parse(const Json& doc) {
  if (!doc.is_object()) return Status::InvalidArgument("policy: not a JSON object (afm-security-policy/1)");
  for (const auto& [k, v] : doc.items()) {
    (void)v;
    if (k != "schema" && k != "organization" && k != "country" && k != "days" && k != "identities")
      return Status::InvalidArgument("policy." + k + ": unknown field (allowed: schema, organization, country, days, identities)");
  }
  if (!doc.contains("schema") || doc["schema"] != "afm-security-policy/1")
    return Status::InvalidArgument("policy.schema: must be \"afm-security-policy/1\"");
  Policy p;
  if (doc.contains("organization")) {
    if (!doc["organization"].is_string() || !ValidOrganization(doc["organization"].get<std::string>()))
      return Status::InvalidArgument("policy.organization: 1 to 64 of A-Z a-z 0-9 space _ . - (no leading or trailing space)");
    p.organization = doc["organization"].get<std::string>();
  }
  if (doc.contains("country")) {
    const Json& c = doc["country"];
    const std::string s = c.is_string() ? c.get<std::string>() : "";
    if (s.size() != 2 || !std::all_of(s.begin(), s.end(), [](char ch) { return ch >= 'A' && ch <= 'Z'; }))
      return Status::InvalidArgument("policy.country: two upper-case letters (ISO 3166, e.g. \"DE\")");
    p.country = s;
  }
  if (doc.contains("days")) {
    const Json& d = doc["days"];
    if (!d.is_number_integer() || d.get<long long>() < 1 || d.get<long long>() > 3650)
      return Status::InvalidArgument("policy.days: a whole number of days in [1, 3650]");
    p.days = d.get<int>();
  }
  if (doc.contains("identities")) {
    const Json& ids = doc["identities"];
    if (!ids.is_object()) return Status::InvalidArgument("policy.identities: an object {name: role}");
    if (ids.size() > 1000) return Status::InvalidArgument("policy.identities: at most 1000 identities");
    for (const auto& [name, role] : ids.items()) {
      if (!ValidName(name)) return Status::InvalidArgument("policy.identities." + name + ": a name is 1 to 32 of a-z 0-9 _ -");
      if (name == "admin" || std::find(ServiceNames().begin(), ServiceNames().end(), name) != ServiceNames().end())
        return Status::InvalidArgument("policy.identities." + name + ": reserved (the services' and admin's identities are always issued)");
      const std::string r = role.is_string() ? role.get<std::string>() : "";
      Identity id{name, Role::kUser};
      if (r == "operator")
        id.role = Role::kOperator;
      else if (r == "user")
        id.role = Role::kUser;
      else if (r == "reader")
        id.role = Role::kReader;
      else
        return Status::InvalidArgument("policy.identities." + name + ": role must be operator, user or reader");
      p.identities.push_back(id);
    }
  }
  return p;
}

std::vector<Identity> Policy::AllIdentities() const {
  std::vector<Identity> all;
  for (const auto& s : ServiceNames()) all.push_back({s, Role::kService});
  all.push_back({"admin", Role::kOperator});
  all.insert(all.end(), identities.begin(), identities.end());
  return all;
}

std::string Policy::Subject(const std::string& name) const { return "CN=" + name + ",O=" + organization + ",C=" + country; }
std::string Policy::OpensslSubject(const std::string& name) const { return "/C=" + country + "/O=" + organization + "/CN=" + name; }

Grant GrantOf(const Identity& id) {
  Grant g;
  if (id.role == Role::kService) {
    // Exactly the endpoints each service's code makes (services/*/); every service publishes
    // and reads heartbeats.
    g.publish = {kHeartbeat};
    g.subscribe = {kHeartbeat};
    if (id.name == "afm-plant") {
      g.publish.insert(g.publish.end(), {kPlantStatus, kArm});
      g.subscribe.insert(g.subscribe.end(), {kPlantRun, kPlantCancel, kArmAck});
    } else if (id.name == "afm-controller") {
      g.publish.insert(g.publish.end(), {kArmAck, kSelectAck});
      g.subscribe.insert(g.subscribe.end(), {kArm, kSelect, kPlantStatus});
    } else if (id.name == "afm-scan") {
      // TuneRequest / TuneResult: a job's auto_tune asks afm-tuner (services/scan/tuning.hpp).
      g.publish.insert(g.publish.end(), {kAck, kStatus, kImageLine, kResult, kList, kPlantRun, kPlantCancel, kTuneRequest});
      g.subscribe.insert(g.subscribe.end(), {kSubmit, kCancel, kQuery, kPlantStatus, kTuneResult});
    } else if (id.name == "afm-tuner") {
      g.publish.insert(g.publish.end(), {kTuneResult, kPlantRun, kPlantCancel});
      g.subscribe.insert(g.subscribe.end(), {kTuneRequest, kPlantStatus});
    }
    return g;
  }
  switch (id.role) {
    case Role::kOperator:
      g.publish = {kSubmit, kCancel, kQuery, kSelect, kTuneRequest};
      g.subscribe = {kAck, kStatus, kImageLine, kResult, kList, kSelectAck, kTuneResult, kHeartbeat};
      break;
    case Role::kUser:
      g.publish = {kSubmit, kCancel, kQuery};
      g.subscribe = {kAck, kStatus, kImageLine, kResult, kList, kHeartbeat};
      break;
    case Role::kReader:
      g.publish = {kQuery};
      g.subscribe = {kStatus, kList, kHeartbeat};
      break;
    case Role::kService:
      break;
  }
  return g;
}

bool IsRequestTopic(const std::string& t) { return t == kSubmit || t == kCancel || t == kQuery; }
bool IsOwnedReplyTopic(const std::string& t) { return t == kAck || t == kList || t == kResult || t == kImageLine; }

std::vector<std::string> PartitionsOf(const Identity& id, const std::string& topic, bool publish) {
  if (id.role == Role::kService) {
    if (id.name != "afm-scan") return {};
    if (!publish && IsRequestTopic(topic)) return {"user/*", "operator/*", "reader/*"};
    if (publish && IsOwnedReplyTopic(topic)) return {"to/*"};
    return {};
  }
  if (publish && IsRequestTopic(topic)) return {std::string(ToString(id.role)) + "/" + id.name};
  if (!publish && IsOwnedReplyTopic(topic)) return {"to/" + id.name};
  return {};
}

namespace {
// One <publish> or <subscribe> element per partition set of the topics.
std::string CriteriaXml(const Identity& id, const std::vector<std::string>& topics, bool publish) {
  std::vector<std::pair<std::vector<std::string>, std::vector<std::string>>> groups;  // partitions -> topics
  for (const auto& t : topics) {
    const auto parts = PartitionsOf(id, t, publish);
    auto it = std::find_if(groups.begin(), groups.end(), [&](const auto& g) { return g.first == parts; });
    if (it == groups.end()) {
      groups.push_back({parts, {}});
      it = groups.end() - 1;
    }
    it->second.push_back(t);
  }
  const char* tag = publish ? "publish" : "subscribe";
  std::ostringstream os;
  for (const auto& [parts, ts] : groups) {
    os << "        <" << tag << ">\n          <topics>\n" << TopicsXml(ts, "            ") << "          </topics>\n";
    if (!parts.empty()) {
      os << "          <partitions>\n";
      for (const auto& p : parts) os << "            <partition>" << p << "</partition>\n";
      os << "          </partitions>\n";
    }
    os << "        </" << tag << ">\n";
  }
  return os.str();
}
}  // namespace

std::string GovernanceXml() {
  return R"(<?xml version="1.0" encoding="UTF-8"?>
<!-- afm security init: every domain of the instrument requires authenticated, permitted
     participants; everything on the wire is encrypted (AES-GCM). -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains>
        <id_range><min>0</min><max>232</max></id_range>
      </domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
)";
}

std::string PermissionsXml(const Policy& p, const Identity& id, const std::string& not_before, const std::string& not_after) {
  const Grant g = GrantOf(id);
  std::ostringstream os;
  os << R"(<?xml version="1.0" encoding="UTF-8"?>
<!-- afm security init: identity )"
     << id.name << " (" << ToString(id.role) << R"(). -->
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name=")"
     << id.name << R"(">
      <subject_name>)"
     << p.Subject(id.name) << R"(</subject_name>
      <validity>
        <not_before>)"
     << not_before << "</not_before>\n        <not_after>" << not_after << R"(</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id_range><min>0</min><max>232</max></id_range>
        </domains>
)";
  os << CriteriaXml(id, g.publish, true) << CriteriaXml(id, g.subscribe, false);
  os << R"(      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
)";
  return os.str();
}

}  // namespace afm::security
