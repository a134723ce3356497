// The security policy of an instrument (afm-security-policy/1, docs/services.md "Security") and
// the DDS Security documents made from it (OMG DDS Security 1.1, builtin plugins: PKI-DH
// authentication, Access-Permissions, AES-GCM-GMAC).
//
// A policy names the lab (certificate subjects O=<organization>, C=<country>), how long
// certificates and permissions are valid, and each client identity with its role:
//   {"schema": "afm-security-policy/1", "organization": "Lab", "country": "DE", "days": 365,
//    "identities": {"olga": "operator", "alice": "user", "rita": "reader"}}
// Roles (what a participant of that subject may publish / subscribe on DDS):
//   operator  submit, cancel and read every job; choose the controller; the model doctor
//   user      submit, cancel and read jobs; no controller choice, no doctor
//   reader    job status and lists only: no submit, no cancel, no image data (ImageLine, JobResult)
// The services (afm-plant, afm-controller, afm-scan, afm-tuner) have identities of their own with
// exactly the topics their code uses; an internal topic (plant, controller arm, tuner) is writable
// only by the service that owns it. "admin" (operator) is always issued: `afm up` on the
// instrument host uses it.
#pragma once
#include <string>
#include <vector>

#include "afm/core/json.hpp"
#include "afm/core/status.hpp"

namespace afm::security {

enum class Role { kService, kOperator, kUser, kReader };
const char* ToString(Role r);

struct Identity {
  std::string name;  // [a-z0-9_-]{1,32} (the certificate's CN)
  Role role = Role::kUser;
};

struct Policy {
  std::string organization = "AFM Lab";  // O= of every subject, 1-64 of [A-Za-z0-9 _.-]
  std::string country = "DE";            // C= of every subject, 2 upper-case letters
  int days = 365;                        // validity of certificates and permissions, [1, 3650] days
  std::vector<Identity> identities;      // clients; services and "admin" are added by Parse

  // Parses and checks a policy document; refusals name the field and the allowed values.
  static Result<Policy> Parse(const Json& doc);
  // Every identity to issue: the four services, "admin" (operator) and the policy's clients.
  std::vector<Identity> AllIdentities() const;
  // The subject name of an identity, in the RFC 2253 order that both openssl
  // (`x509 -subject -nameopt RFC2253`) and the permissions document use: "CN=alice,O=Lab,C=DE".
  std::string Subject(const std::string& name) const;
  // The same for `openssl req -subj`: "/C=DE/O=Lab/CN=alice".
  std::string OpensslSubject(const std::string& name) const;
};

// The services of the instrument, each an identity of role kService.
const std::vector<std::string>& ServiceNames();

// What a participant may do on DDS: topic names it may publish and subscribe.
struct Grant {
  std::vector<std::string> publish;
  std::vector<std::string> subscribe;
};
// The grant of an identity (services by name; clients by role).
Grant GrantOf(const Identity& id);

// The DDS partitions an identity's writer (publish) or reader of a topic is in (empty: the default
// partition) - job ownership (docs/services.md "Job ownership"): a client's requests (job submit,
// cancel, query) in "<role>/<name>", its replies (job ack, list, result, image_line) in
// "to/<name>"; afm-scan reads requests in user/*, operator/*, reader/* and writes replies in
// to/*. The permissions grant each identity exactly these, so the partition a request came in
// names its authenticated sender, and a reply in to/<name> reaches only that identity.
std::vector<std::string> PartitionsOf(const Identity& id, const std::string& topic, bool publish);
bool IsRequestTopic(const std::string& topic);
bool IsOwnedReplyTopic(const std::string& topic);

// The governance document: every domain in [0, 232] requires authentication and access control;
// RTPS messages, discovery, liveliness, metadata and data of every topic are encrypted
// (AES-GCM). Unsigned XML: sign it with the permissions CA (S/MIME).
std::string GovernanceXml();
// The permissions document of one identity: its grant on domains [0, 232], valid from not_before
// to not_after ("2026-12-18T00:00:00", UTC), default DENY. Unsigned XML.
std::string PermissionsXml(const Policy& p, const Identity& id, const std::string& not_before, const std::string& not_after);

}  // namespace afm::security
