// What both stores write (store.hpp): ids, the document hash and the texts of the journal entry,
// the tombstone, the final status, a persisted line and incomplete.json.
#include <cstdio>

#include "afm/core/json_limits.hpp"
#include "afm/core/path_policy.hpp"
#include "afm/jobs/store.hpp"
#include "afm/jobs/wire.hpp"

namespace afm::jobs {

namespace {
// Every text a store keeps is JSON that encodes: a byte sequence that is not UTF-8 (a reason or a
// client id from the network, a message cut in the middle of a character) becomes U+FFFD instead
// of an exception (nlohmann's type_error 316) in the middle of a journal write. Valid text is
// written exactly as dump(indent) writes it.
std::string Text(const Json& j, int indent) { return j.dump(indent, ' ', false, Json::error_handler_t::replace); }
}  // namespace

bool IsSafeJobId(const std::string& id) { return IsSafeId(id); }

bool IsValidClientId(const std::string& client) {
  if (client.empty() || client.size() > kMaxClientIdLength) return false;
  for (unsigned char c : client)
    if (c < 0x21 || c > 0x7e) return false;
  return true;
}

// FNV-1a, 64 bit: offset basis 14695981039346656037, prime 1099511628211 (Fowler, Noll, Vo).
std::string DocumentHash(const std::string& compact_json) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : compact_json) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char b[32];
  std::snprintf(b, sizeof(b), "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return b;
}

Result<std::string> EncodeJournalEntry(const JobRecord& r) {
  auto doc = ParseJsonText(r.document, kJobJsonCeiling, "job");  // accepted within the configured limits, at most the ceiling
  if (!doc.ok()) return doc.status();
  const Json q = {{"job_id", r.id},
                  {"client_id", r.client},
                  {"order", r.order},
                  {"attempts", r.attempts},
                  {"lines", r.lines},
                  {"interruption", r.fail_on_interruption ? "fail" : (r.resume_on_interruption ? "resume" : "restart")},
                  {"document_hash", r.document_hash.empty() ? DocumentHash(r.document) : r.document_hash},
                  {"job", std::move(*doc)}};
  return Text(q, 1);
}

JobRecord DecodeJournalEntry(const Json& q) {
  JobRecord e;
  e.id = q.at("job_id").get<std::string>();
  e.client = q.value("client_id", std::string());
  e.document = q.at("job").dump();
  e.order = q.value("order", uint64_t{0});
  e.attempts = q.value("attempts", 0);
  e.lines = q.value("lines", 0);
  const std::string interruption = q.value("interruption", std::string("restart"));
  e.fail_on_interruption = interruption == "fail";
  e.resume_on_interruption = interruption == "resume";
  e.document_hash = q.value("document_hash", DocumentHash(e.document));
  return e;
}

std::string EncodeTombstone(const JobRecord& r) {
  const Json tomb = {{"job_id", r.id},       {"state", ToWire(r.state)}, {"reason", r.reason},
                     {"out_dir", r.out_dir}, {"attempts", r.attempts},   {"document_hash", r.document_hash}};
  return Text(tomb, 1);
}

void DecodeTombstone(const Json& t, JobRecord* e) {
  FromWire(t.value("state", std::string("failed")), &e->state);
  e->reason = t.value("reason", std::string());
  e->out_dir = t.value("out_dir", std::string());
  e->attempts = t.value("attempts", 0);
  e->document_hash = t.value("document_hash", std::string());
}

std::string EncodeFinalStatus(const JobRecord& r) {
  return Text(Json{{"job_id", r.id}, {"state", ToWire(r.state)}, {"reason", r.reason}}, 1);
}

std::string EncodeInterruption(int attempt, const std::string& why, const std::string& result_json) {
  Json j = {{"attempt", attempt}, {"reason", why}};
  if (!result_json.empty()) {
    if (auto seq = ParseJsonText(result_json, kSequenceResultJsonLimits, "sequence"); seq.ok()) j["sequence"] = std::move(*seq);
  }
  return Text(j, 1);
}

std::string EncodeLine(int line, const std::vector<double>& trace_m, const std::vector<double>& retrace_m, const Json* resume) {
  Json row = {{"line", line}, {"trace_m", trace_m}, {"retrace_m", retrace_m}};
  if (resume != nullptr) row["resume"] = *resume;
  return Text(row, -1) + "\n";
}

std::string EncodeIncomplete(const JobRecord& r, int attempt, long lines_done) {
  const Json inc = {{"job_id", r.id},
                    {"complete", false},
                    {"attempt", attempt},
                    {"lines_done", lines_done},
                    {"lines", r.lines},
                    {"reason", r.reason},
                    {"lines_file", "partial_lines.jsonl"}};
  return Text(inc, 1);
}

}  // namespace afm::jobs
